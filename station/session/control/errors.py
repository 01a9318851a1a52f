"""The session's own error: it cannot go on."""

from __future__ import annotations

import protocol as p
from scamp_cli.json_documents import JsonObject


class SessionAbort(p.ScampError):
    """The session cannot go on (uncontrollable after a failure, link lost): motors zeroed."""


class Infeasible(SessionAbort):
    """Physics forbids the rest of the run (planning.feasibility): the props left cannot
    hold the vehicle against what pushes it. Not a failure of the station's."""

    def __init__(self, reason: str, verdict: JsonObject) -> None:
        super().__init__(reason)
        self.verdict = verdict

    def __reduce__(self) -> tuple[type[Infeasible], tuple[str, JsonObject]]:
        # whole across a process (a campaign's worker): by default only its args are kept
        return (Infeasible, (str(self), self.verdict))
