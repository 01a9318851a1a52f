"""Planning errors: one clear sentence each, for the CLI to print as one line."""

from protocol import ScampError


class PlanningError(ScampError, ValueError):
    """A request the planner cannot meet: bad input, uncontrollable authority, saturation."""


class TooFarForOneScript(PlanningError):
    """A paper script asked for more than its eps reaches in one go (plan through
    intermediate target points)."""
