"""The phases of a session and the moves between them, as a table (h11's `_state.py` is the
model): the runner says where it goes, and a move the table does not allow is a bug."""

from __future__ import annotations

from enum import StrEnum


class Phase(StrEnum):
    STARTING = "starting"  # the folder, the embedded vehicle, the link
    MEETING = "meeting"  # the handshake, the clock, the rates, the water current
    ARMING = "arming"
    PLANNING = "planning"  # measuring the pose and planning the next flight
    FLYING = "flying"  # a plan's commands on the stream
    REARMING = "re-arming"  # the vehicle's watchdog tripped: ARM again, props settle
    SWITCHING = "switching"  # Level 2: a prop's health changed
    HOLDING = "holding"  # every maneuver flown: props at zero, the final pose
    FINISHING = "finishing"  # disarm, close the link, write the folder
    ENDED = "ended"


TRANSITIONS: dict[Phase, frozenset[Phase]] = {
    Phase.STARTING: frozenset({Phase.MEETING, Phase.FINISHING}),
    Phase.MEETING: frozenset({Phase.ARMING, Phase.FINISHING}),
    Phase.ARMING: frozenset({Phase.PLANNING, Phase.HOLDING, Phase.FINISHING}),
    Phase.PLANNING: frozenset(
        {Phase.FLYING, Phase.REARMING, Phase.SWITCHING, Phase.HOLDING, Phase.FINISHING}
    ),
    Phase.FLYING: frozenset({Phase.PLANNING, Phase.REARMING, Phase.SWITCHING, Phase.FINISHING}),
    Phase.REARMING: frozenset({Phase.PLANNING, Phase.FLYING, Phase.SWITCHING, Phase.FINISHING}),
    Phase.SWITCHING: frozenset({Phase.PLANNING, Phase.FINISHING}),
    Phase.HOLDING: frozenset({Phase.FINISHING}),
    Phase.FINISHING: frozenset({Phase.ENDED}),
    Phase.ENDED: frozenset(),
}


class PhaseError(RuntimeError):
    """A move between phases the table does not allow: a fault of the station's own."""


class Phases:
    """Where the session is. `history`: each phase entered, with its vehicle time."""

    def __init__(self) -> None:
        self.now = Phase.STARTING
        self.history: list[tuple[float, Phase]] = [(0.0, Phase.STARTING)]

    def go(self, to: Phase, t: float = 0.0) -> None:
        if to is self.now:
            return
        if to not in TRANSITIONS[self.now]:
            raise PhaseError(f"a session cannot go from {self.now} to {to}")
        self.now = to
        self.history.append((t, to))
