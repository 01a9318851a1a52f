"""Control authority and the Lie algebra rank condition (equations 6 and 7).

An authority is a set of se(3) directions the vehicle can push independently: standard
basis elements (A1..A6), combinations (the paper's B1 = A1 + A2), or what the healthy props
give under docs/protocol.md's geometry (a lone prop of a pair pushes rotation and translation
at once).
"""

from __future__ import annotations

import re
from collections.abc import Iterable
from dataclasses import dataclass, field

import numpy as np

from protocol.vehicle import N_PAIRS, N_PROPS, ROTATION_AXIS, TRANSLATION_AXIS, Calibration

from .errors import PlanningError
from .se3 import Array, bracket

RANK_TOL = 1e-9
MAX_DEPTH = 6
NAMED = {
    "a": "A1,A2,A3,A4",
    "b": "A1,A2,A4",
    "c": "B1=A1+A2,B2=A2+A5",
    "full": "A1,A2,A3,A4,A5,A6",
}


@dataclass(frozen=True)
class Authority:
    """m independent directions (rows of `directions`, twist coordinates) and their names.

    `prop_speeds[j]` is the command-unit speed of each prop per unit of control j, so that a
    script maps to 8-bit prop commands; None means "through the pair mixing" (all props).
    """

    directions: Array
    names: tuple[str, ...]
    prop_speeds: Array | None = None

    @classmethod
    def parse(cls, text: str) -> Authority:
        """'A1,A2,A4', 'B1=A1+A2,B2=A2+A5', or a named one: a, b, c, full."""
        spec = NAMED.get(text.strip().lower(), text)
        names, rows = [], []
        for item in filter(None, (s.strip() for s in spec.split(","))):
            name, _, expr = item.partition("=")
            expr = expr or name
            row = np.zeros(6)
            for sign, coef, index in re.findall(r"([+-]?)\s*([0-9.]*)\s*\*?\s*A([1-6])", expr):
                row[int(index) - 1] += (-1 if sign == "-" else 1) * (float(coef) if coef else 1.0)
            if not re.fullmatch(r"\s*[+-]?\s*([0-9.]*\s*\*?\s*A[1-6]\s*[+-]?\s*)+", expr) or (
                not row.any()
            ):
                raise PlanningError(
                    f"authority: cannot read {item!r}; write directions like A1,A2,A4 or "
                    "B1=A1+A2 (or a, b, c, full)"
                )
            names.append(name.strip())
            rows.append(row)
        if not rows:
            raise PlanningError("authority: no directions given")
        return cls(np.array(rows), tuple(names))

    @classmethod
    def from_healthy_props(
        cls, healthy: Iterable[int], calibration: Calibration | None = None
    ) -> Authority:
        """What the healthy props can push: a whole pair gives its rotation and its
        translation; a lone prop gives the screw its own thrust makes."""
        cal = calibration or Calibration()
        ok = set(healthy)
        names, rows, speeds = [], [], []
        for k in range(N_PAIRS):
            a, b = 2 * k + 1, 2 * k + 2
            if a in ok and b in ok:
                rot, trans = ROTATION_AXIS[k], 3 + TRANSLATION_AXIS[k]
                for axis, pattern in ((rot, (1.0, -1.0)), (trans, (1.0, 1.0))):
                    units = cal.rot_units_per_rad_s if axis < 3 else cal.trans_units_per_m_s
                    names.append(f"A{axis + 1}")
                    rows.append(np.eye(6)[axis])
                    s = np.zeros(N_PROPS)
                    s[a - 1], s[b - 1] = pattern[0] * units, pattern[1] * units
                    speeds.append(s)
            else:
                for prop in (a, b):
                    if prop in ok:
                        s = np.zeros(N_PROPS)
                        s[prop - 1] = cal.rot_units_per_rad_s  # per unit: 1/2 rad/s of rotation
                        names.append(f"P{prop}")
                        rows.append(np.array(cal.twist_from_speeds(s.tolist())))
                        speeds.append(s)
        order = sorted(range(len(names)), key=lambda i: _sort_key(names[i]))
        if not rows:
            return cls(np.zeros((0, 6)), (), np.zeros((0, N_PROPS)))
        return cls(np.array(rows)[order], tuple(names[i] for i in order), np.array(speeds)[order])

    @property
    def m(self) -> int:
        return len(self.names)

    def speeds_per_unit(self, calibration: Calibration | None = None) -> Array:
        """(m, 6) prop speeds per unit of each control."""
        if self.prop_speeds is not None:
            return self.prop_speeds
        cal = calibration or Calibration()
        return np.array([cal.speeds_from_twist(d) for d in self.directions])

    def __str__(self) -> str:
        return "{" + ", ".join(self.names) + "}"


def _sort_key(name: str) -> tuple[int, str]:
    return (int(name[1:]) if name[0] == "A" else 10 + int(name[1:]), name)


@dataclass(frozen=True)
class Controllability:
    """The outcome of the rank condition for one authority."""

    authority: Authority
    rank: int
    depth: int | None  # brackets needed to span se(3); None if it never does
    direction_depth: dict[str, int | None]  # for each of A1..A6, the depth that first reaches it
    unreachable: tuple[str, ...]  # directions outside the generated Lie algebra
    words: list[tuple[str, Array]] = field(default_factory=list)  # spanning brackets found

    @property
    def controllable(self) -> bool:
        return self.rank == 6

    @property
    def attitude_controllable(self) -> bool:
        """Every attitude is reachable: the Lie algebra holds all of so(3) (A1, A2, A3)."""
        return all(self.direction_depth[f"A{i}"] is not None for i in (1, 2, 3))

    @property
    def attitude_depth(self) -> int | None:
        """The brackets needed to reach every rotation; None if some never is."""
        depths = [self.direction_depth[f"A{i}"] for i in (1, 2, 3)]
        return None if None in depths else max(d for d in depths if d is not None)

    @property
    def kind(self) -> str:
        if not self.controllable:
            return f"not controllable: never reaches {', '.join(self.unreachable)}"
        names = {0: "fully actuated", 1: "single-bracket", 2: "double-bracket", 3: "triple-bracket"}
        return names.get(self.depth or 0, f"{self.depth}-bracket") + " system"


def _rank(rows: list[Array]) -> int:
    if not rows:
        return 0
    return int(np.linalg.matrix_rank(np.array(rows), tol=RANK_TOL))


def controllability(authority: Authority) -> Controllability:
    """Brackets [C_k, [C_{k-1}, ... [C_1, C_0]]] by depth (equation 6) until se(3) is spanned."""
    base = [(n, d) for n, d in zip(authority.names, authority.directions, strict=True)]
    span: list[Array] = []
    words: list[tuple[str, Array]] = []
    levels = [base]
    reach: dict[str, int | None] = {f"A{i + 1}": None for i in range(6)}
    depth = None
    for level_index in range(MAX_DEPTH + 1):
        level = levels[-1]
        for word, vec in level:
            if _rank([*span, vec]) > len(span):
                span.append(vec)
                words.append((word, vec))
        for i in range(6):
            name = f"A{i + 1}"
            if reach[name] is None and span and _rank([*span, np.eye(6)[i]]) == len(span):
                reach[name] = level_index
        if len(span) == 6:
            depth = level_index
            break
        nxt = [
            (f"[{bn}, {w}]", bracket(bv, wv))
            for bn, bv in base
            for w, wv in level
            if np.linalg.norm(bracket(bv, wv)) > RANK_TOL
        ]
        if not nxt:
            break
        levels.append(nxt)
    unreachable = tuple(n for n, d in reach.items() if d is None)
    return Controllability(authority, len(span), depth, reach, unreachable, words)


def rotations_only(authority: Authority) -> bool:
    """The authority pushes no translation: its flow keeps the vehicle where it is."""
    return not np.any(authority.directions[:, 3:])


def attitude_only(authority: Authority) -> bool:
    """Rotations only, but every attitude within reach (the tank experiment's roll and pitch
    pairs): on SO(3) it is controllable, so a target with no translation can be planned."""
    return rotations_only(authority) and controllability(authority).attitude_controllable


def require_controllable(authority: Authority, gamma_f: Array | None = None) -> Controllability:
    """The rank condition on se(3); or, for a target `gamma_f` that asks no translation, on
    so(3) for an authority of rotations only (attitude_only)."""
    c = controllability(authority)
    if not c.controllable:
        pure_rotation = gamma_f is not None and not np.any(np.abs(np.asarray(gamma_f)[3:]) > 1e-12)
        if pure_rotation and rotations_only(authority) and c.attitude_controllable:
            return c
        if rotations_only(authority) and c.attitude_controllable:
            raise PlanningError(
                f"authority {authority} pushes rotations only: it reaches every attitude but "
                "never a position, so only a target with no translation can be planned"
            )
        raise PlanningError(
            f"authority {authority} is not controllable: its Lie algebra has rank {c.rank}; "
            f"it can never reach {', '.join(c.unreachable) or 'a combination of directions'}"
        )
    return c
