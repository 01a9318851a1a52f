"""The authority a session has with some props failed: what Level 2 switches to."""

from __future__ import annotations

import numpy as np

import protocol as p

from ...planning.authority import Authority

ALL_HEALTHY = p.ALL_PROPS_OK


def authority_left(session_authority: str, prop_ok: int = ALL_HEALTHY) -> Authority:
    """The session's authority (a name like `a`, a list like `A1,A2,A4`, or `props`: all
    the healthy props push) with the props of `prop_ok` (STATUS's bits) healthy. A direction
    stays if every axis it pushes is still pushed by a whole, healthy pair."""
    healthy = {i + 1 for i in range(6) if prop_ok >> i & 1}
    if session_authority == "props":
        return Authority.from_healthy_props(healthy)
    base = Authority.parse(session_authority)
    if prop_ok == ALL_HEALTHY:
        return base
    whole = Authority.from_healthy_props(healthy)
    provided = {k for k in range(6) if any(np.allclose(w, np.eye(6)[k]) for w in whole.directions)}
    rows = [i for i, d in enumerate(base.directions) if set(np.flatnonzero(d)) <= provided]
    return Authority(base.directions[rows], tuple(base.names[i] for i in rows))
