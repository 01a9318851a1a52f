"""The session's own error: it cannot go on."""

from __future__ import annotations

import protocol as p


class SessionAbort(p.ScampError):
    """The session cannot go on (uncontrollable after a failure, link lost): motors zeroed."""
