"""The vehicle as a body in water, as the station models it: each body axis's speed answers
the props' thrust through inertia, drag and the pendulum, instead of following them at once.

The paper's kinematics take a prop speed to a body rate at once (after the props' own lag).
A body in water (docs/emulator.md) does not: thrust is k n|n| of each prop speed n, and the
body's speed along each axis obeys, in the units of the vehicle's steady response (the
calibration's command units per m/s and rad/s, so that at steady state nothing changes),

    L_j (dxi_j/dt + c_j) = q_j - xi_j |xi_j| - lam_j xi_j - rho_j(up)

- q_j, the *drive*: a pair's props a and b give (a|a| + b|b|) / (2 K_t^2) along its
  translation axis and (a|a| - b|b|) / (2 K_r^2) about its rotation axis, the square of the
  steady speed the props hold;
- L_j, the axis's *inertia length* (mass with the water it carries over its quadratic drag:
  metres in translation, radians in rotation): the distance the body runs to reach a steady
  speed, whatever the speed; at the millimetres a park moves, inertia is all there is;
- lam_j, linear drag over quadratic drag (m/s, rad/s);
- rho, the pendulum's righting over the rotation's quadratic drag ((rad/s)^2 per unit of
  sine of tilt), acting on roll and pitch;
- c_j, the Coriolis terms of a body of equal mass on each axis: omega x v in translation,
  omega x (L omega) / L_j in rotation;
- the pendulum's swing: with the centre of gravity below the centre, surge and pitch (and
  sway and roll) share inertia, m z_g over each row's quadratic drag: `swing` = (that over
  the rotation's drag, that over the translation's); L dxi_j/dt above is then that matrix
  times dxi/dt (an accelerating hull leaves its pendulum behind and tilts);
- kappa_k, pair k's reaction: its props spin opposite ways, so that when they turn the body
  about the pair's rotation axis their reaction torques add up to kappa_k times that turn's
  drive about the pair's translation axis (a prop's reaction torque over its thrust's arm).

Two uses, as for the props' lag (actuators.py): the inverse (`speeds_for`: the prop speeds
that make the body follow a planned twist, its pose's tilt included), and the forecast
(`twists`: what the body does under given prop speeds, from rest). The station plans with
the first and aims with the second, so an inverse that saturates or misses a start is
caught by the forecast. Written from the equations above; the emulator's code is not
borrowed (the station may not import it).
"""

from __future__ import annotations

import math
from collections.abc import Mapping, Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

from protocol.vehicle import N_PAIRS, ROTATION_AXIS, TRANSLATION_AXIS, Calibration
from scamp_cli.toml_files import read_toml

from .se3 import Array

Vec6 = tuple[float, float, float, float, float, float]

#: the keys of a response table (a vehicle profile's [response], or a response file)
KEYS = ("inertia_length", "linear", "righting", "swing", "reaction")


class BodyResponseError(ValueError):
    """A response table that cannot be read: one sentence naming the key."""


@dataclass(frozen=True)
class BodyResponse:
    """Each body axis's response, in the station's twist order (about b1, b2, b3, then along
    b1, b2, b3): its inertia length L (> 0), its linear drag ratio lam, and the pendulum's
    righting rho on roll and pitch."""

    inertia_length: Vec6
    linear: Vec6 = (0.0, 0.0, 0.0, 0.0, 0.0, 0.0)
    righting: float = 0.0
    swing: tuple[float, float] = (0.0, 0.0)  # m z_g over the rotation's, the translation's drag
    reaction: tuple[float, float, float] = (0.0, 0.0, 0.0)  # kappa of each pair

    def __post_init__(self) -> None:
        if len(self.inertia_length) != 6 or len(self.linear) != 6:
            raise BodyResponseError("inertia_length and linear: six numbers each")
        if not all(math.isfinite(v) and 0 < v <= 1e3 for v in self.inertia_length):
            raise BodyResponseError(
                f"inertia_length: each must be above 0 (and at most 1000), got "
                f"{list(self.inertia_length)}"
            )
        if not all(math.isfinite(v) and 0 <= v <= 1e3 for v in self.linear):
            raise BodyResponseError(f"linear: each must be 0..1000, got {list(self.linear)}")
        if not (math.isfinite(self.righting) and 0 <= self.righting <= 1e3):
            raise BodyResponseError(f"righting: must be 0..1000, got {self.righting!r}")
        if len(self.swing) != 2 or not all(math.isfinite(v) and abs(v) <= 1e3 for v in self.swing):
            raise BodyResponseError(f"swing: two numbers, got {list(self.swing)}")
        if len(self.reaction) != N_PAIRS or not all(
            math.isfinite(v) and abs(v) <= 0.5 for v in self.reaction
        ):
            raise BodyResponseError(
                f"reaction: three numbers within -0.5..0.5, got {list(self.reaction)}"
            )

    # ------------------------------------------------------------------ reading
    @classmethod
    def from_table(cls, table: Mapping[str, Any], where: str = "response") -> BodyResponse:
        unknown = sorted(set(table) - set(KEYS))
        if unknown:
            raise BodyResponseError(
                f"{where}.{unknown[0]}: not a response key (known: {', '.join(KEYS)})"
            )
        if "inertia_length" not in table:
            raise BodyResponseError(f"{where}.inertia_length: missing (six numbers)")

        def six(key: str, default: Sequence[float]) -> Vec6:
            value = table.get(key, default)
            if (
                not isinstance(value, list | tuple)
                or len(value) != 6
                or not all(isinstance(v, int | float) and not isinstance(v, bool) for v in value)
            ):
                raise BodyResponseError(f"{where}.{key}: must be six numbers, got {value!r}")
            return (
                float(value[0]), float(value[1]), float(value[2]),
                float(value[3]), float(value[4]), float(value[5]),
            )  # fmt: skip

        righting = table.get("righting", 0.0)
        if not isinstance(righting, int | float) or isinstance(righting, bool):
            raise BodyResponseError(f"{where}.righting: must be a number, got {righting!r}")
        swing = table.get("swing", [0.0, 0.0])
        if (
            not isinstance(swing, list | tuple)
            or len(swing) != 2
            or not all(isinstance(v, int | float) and not isinstance(v, bool) for v in swing)
        ):
            raise BodyResponseError(f"{where}.swing: must be two numbers, got {swing!r}")
        reaction = table.get("reaction", [0.0, 0.0, 0.0])
        if (
            not isinstance(reaction, list | tuple)
            or len(reaction) != N_PAIRS
            or not all(isinstance(v, int | float) and not isinstance(v, bool) for v in reaction)
        ):
            raise BodyResponseError(f"{where}.reaction: must be three numbers, got {reaction!r}")
        try:
            return cls(
                six("inertia_length", ()),
                six("linear", (0.0,) * 6),
                float(righting),
                (float(swing[0]), float(swing[1])),
                (float(reaction[0]), float(reaction[1]), float(reaction[2])),
            )
        except BodyResponseError as err:
            raise BodyResponseError(f"{where}.{err}") from None

    @classmethod
    def load(cls, path: Path) -> BodyResponse:
        """A response file: TOML with the keys above at its top, or under [response]."""
        data = read_toml(path, "a response", BodyResponseError)
        table = data.get("response", data)
        if not isinstance(table, Mapping):
            raise BodyResponseError(f"{path}: response: must be a table")
        try:
            return cls.from_table(table)
        except BodyResponseError as err:
            raise BodyResponseError(f"{path}: {err}") from None

    def describe(self) -> str:
        """One line: the inertia lengths, and the drag and pendulum where there are any."""
        rot = ", ".join(f"{v:.3g}" for v in self.inertia_length[:3])
        trans = ", ".join(f"{v:.3g}" for v in self.inertia_length[3:])
        text = f"a body in water: inertia length {rot} rad about b1..b3, {trans} m along them"
        if any(self.linear):
            text += ", linear drag " + ", ".join(f"{v:.3g}" for v in self.linear)
        if self.righting:
            text += f", righting {self.righting:.3g}"
        return text

    # ------------------------------------------------------------------ the model
    #: vehicle seconds a forecast runs on after the props have spun down: the body's speed
    #: left over from a plan that ends at rest is a fraction of a mm/s, and against
    #: quadratic drag alone it never quite stops; Level 1 measures what it did
    TAIL_S = 2.0

    def inertia(self) -> Array:
        """(6, 6): the inertia lengths on the diagonal and the pendulum's swing off it, in
        the station's twist order (pitch with surge, roll with sway)."""
        out = np.diag(np.asarray(self.inertia_length, dtype=float))
        rot, trans = self.swing
        out[1, 3], out[3, 1] = rot, trans  # pitch row: surge; surge row: pitch
        out[0, 4], out[4, 0] = -rot, -trans  # roll row: sway; sway row: roll
        return out

    def _reaction_matrix(self) -> Array:
        """(3, 3): the rotation drives the pairs give (columns, by rotation axis) to the
        drives the body feels about each axis (rows), each pair's reaction included."""
        out = np.eye(3)
        for k in range(N_PAIRS):
            out[TRANSLATION_AXIS[k], ROTATION_AXIS[k]] += self.reaction[k]
        return out

    def drive(self, speeds: Array, calibration: Calibration | None = None) -> Array:
        """(n, 6) drives q from (n, 6) prop speeds: each pair's thrust as the square of the
        steady twist it would hold, and the pairs' reactions."""
        cal = calibration or Calibration()
        s = np.asarray(speeds, dtype=float)
        sq = s * np.abs(s)
        out: Array = np.zeros_like(sq)
        kr2, kt2 = 2.0 * cal.rot_units_per_rad_s**2, 2.0 * cal.trans_units_per_m_s**2
        for k in range(N_PAIRS):
            a, b = sq[..., 2 * k], sq[..., 2 * k + 1]
            out[..., ROTATION_AXIS[k]] = (a - b) / kr2
            out[..., 3 + TRANSLATION_AXIS[k]] = (a + b) / kt2
        if any(self.reaction):
            out[..., :3] = out[..., :3] @ self._reaction_matrix().T
        return out

    def thrust_of_drive(self, drive: Array, calibration: Calibration | None = None) -> Array:
        """The inverse of `drive`, in thrust: each prop's n|n| (command units squared) that
        gives each row of drives."""
        cal = calibration or Calibration()
        q = np.array(drive, dtype=float)
        if any(self.reaction):
            q[..., :3] = q[..., :3] @ np.linalg.inv(self._reaction_matrix()).T
        out: Array = np.zeros_like(q)
        kr2, kt2 = cal.rot_units_per_rad_s**2, cal.trans_units_per_m_s**2
        for k in range(N_PAIRS):
            rot, trans = q[..., ROTATION_AXIS[k]] * kr2, q[..., 3 + TRANSLATION_AXIS[k]] * kt2
            out[..., 2 * k] = trans + rot
            out[..., 2 * k + 1] = trans - rot
        return out

    def speeds_of_drive(self, drive: Array, calibration: Calibration | None = None) -> Array:
        """The inverse of `drive`: the prop speeds (command units, unrounded) whose thrust
        is each row of drives."""
        thrust = self.thrust_of_drive(drive, calibration)
        out: Array = np.sign(thrust) * np.sqrt(np.abs(thrust))
        return out

    def _resisting(self, xi: Array, up: Array) -> Array:
        """Drag and the pendulum's righting, in drive units, for (n, 6) twists and (n, 3)
        world-up directions in body axes."""
        lam = np.asarray(self.linear)
        out: Array = xi * np.abs(xi) + lam * xi
        out[..., 0] += self.righting * up[..., 1]
        out[..., 1] -= self.righting * up[..., 0]
        return out

    def _coriolis(self, xi: Array) -> Array:
        """c of the equation above, for (n, 6) twists."""
        length = np.asarray(self.inertia_length)
        w, v = xi[..., :3], xi[..., 3:]
        lw = w * length[:3]
        rot = np.cross(w, lw) / length[:3]
        return np.concatenate([rot, np.cross(w, v)], axis=-1)

    def speeds_for(
        self,
        twist: Array,
        twist_rate: Array,
        up: Array,
        calibration: Calibration | None = None,
    ) -> Array:
        """(n, 6) prop speeds that hold the body on (n, 6) twists changing at (n, 6) rates,
        tilted as (n, 3) world-up directions in body axes say: the drive the equation asks
        for, through the square root of each prop's thrust."""
        length = np.asarray(self.inertia_length)
        q = (
            twist_rate @ self.inertia().T
            + length * self._coriolis(twist)
            + self._resisting(twist, up)
        )
        return self.speeds_of_drive(q, calibration)

    def twists(
        self,
        speeds: Array,
        dt: float,
        calibration: Calibration | None = None,
        substeps: int = 1,
    ) -> Array:
        """(n, 6) body twists, each the mean over its step, under prop speeds held for dt
        each, `substeps` rows of them (n * substeps, 6) to a step (their thrusts averaged),
        from rest and upright: the equation integrated by Heun's method, world up carried
        by Rodrigues' formula on each step's mean rotation."""
        q = self.drive(speeds, calibration)
        if substeps > 1:
            q = q.reshape(-1, substeps, 6).mean(axis=1)
            dt *= substeps
        l0, l1, l2, l3, l4, l5 = self.inertia_length
        m0, m1, m2, m3, m4, m5 = self.linear
        rho = self.righting
        inv = np.linalg.inv(self.inertia())
        # the inverse's pattern: the diagonal, roll with sway, pitch with surge
        i00, i04, i11, i13, i22 = inv[0, 0], inv[0, 4], inv[1, 1], inv[1, 3], inv[2, 2]
        i31, i33, i40, i44, i55 = inv[3, 1], inv[3, 3], inv[4, 0], inv[4, 4], inv[5, 5]
        out = np.empty((len(q), 6))
        x0 = x1 = x2 = x3 = x4 = x5 = 0.0
        u0, u1, u2 = 0.0, 0.0, 1.0  # world up in body axes

        def rate(
            x0: float, x1: float, x2: float, x3: float, x4: float, x5: float,
            d: list[float],
        ) -> tuple[float, float, float, float, float, float]:  # fmt: skip
            lx, ly, lz = l0 * x0, l1 * x1, l2 * x2
            f0 = d[0] - x0 * abs(x0) - m0 * x0 - (x1 * lz - x2 * ly) - rho * u1
            f1 = d[1] - x1 * abs(x1) - m1 * x1 - (x2 * lx - x0 * lz) + rho * u0
            f2 = d[2] - x2 * abs(x2) - m2 * x2 - (x0 * ly - x1 * lx)
            f3 = d[3] - x3 * abs(x3) - m3 * x3 - l3 * (x1 * x5 - x2 * x4)
            f4 = d[4] - x4 * abs(x4) - m4 * x4 - l4 * (x2 * x3 - x0 * x5)
            f5 = d[5] - x5 * abs(x5) - m5 * x5 - l5 * (x0 * x4 - x1 * x3)
            return (
                i00 * f0 + i04 * f4,
                i11 * f1 + i13 * f3,
                i22 * f2,
                i31 * f1 + i33 * f3,
                i40 * f0 + i44 * f4,
                i55 * f5,
            )

        h = 0.5 * dt
        for i, d in enumerate(q.tolist()):
            a0, a1, a2, a3, a4, a5 = rate(x0, x1, x2, x3, x4, x5, d)
            b0, b1, b2, b3, b4, b5 = rate(
                x0 + dt * a0, x1 + dt * a1, x2 + dt * a2,
                x3 + dt * a3, x4 + dt * a4, x5 + dt * a5, d,
            )  # fmt: skip
            n0, n1, n2 = x0 + h * (a0 + b0), x1 + h * (a1 + b1), x2 + h * (a2 + b2)
            n3, n4, n5 = x3 + h * (a3 + b3), x4 + h * (a4 + b4), x5 + h * (a5 + b5)
            w0, w1, w2 = 0.5 * (x0 + n0), 0.5 * (x1 + n1), 0.5 * (x2 + n2)
            out[i] = (w0, w1, w2, 0.5 * (x3 + n3), 0.5 * (x4 + n4), 0.5 * (x5 + n5))
            x0, x1, x2, x3, x4, x5 = n0, n1, n2, n3, n4, n5
            u0, u1, u2 = _turned(u0, u1, u2, w0 * dt, w1 * dt, w2 * dt)
        return out


def _turned(
    v0: float, v1: float, v2: float, a0: float, a1: float, a2: float
) -> tuple[float, float, float]:
    """exp(hat(a))^T v: a world-fixed direction v seen in body axes after the body turns by
    a (Rodrigues' formula on floats: a few of them, where numpy costs more)."""
    th2 = a0 * a0 + a1 * a1 + a2 * a2
    if th2 < 1e-8:
        s, c = 1.0 - th2 / 6.0, 0.5 - th2 / 24.0
    else:
        th = math.sqrt(th2)
        s, c = math.sin(th) / th, (1.0 - math.cos(th)) / th2
    k0, k1, k2 = a1 * v2 - a2 * v1, a2 * v0 - a0 * v2, a0 * v1 - a1 * v0  # a x v
    return (
        v0 - s * k0 + c * (a1 * k2 - a2 * k1),
        v1 - s * k1 + c * (a2 * k0 - a0 * k2),
        v2 - s * k2 + c * (a0 * k1 - a1 * k0),
    )


def attitudes_up(twist: Array, dt: float) -> Array:
    """(n, 3) world up in body axes at the middle of each step of (n, 6) twists each held for
    dt, from upright: what the pendulum's righting reads along a planned path."""
    out = np.empty((len(twist), 3))
    u0, u1, u2 = 0.0, 0.0, 1.0
    h = 0.5 * dt
    for i, row in enumerate(np.asarray(twist, dtype=float)[:, :3].tolist()):
        out[i] = _turned(u0, u1, u2, h * row[0], h * row[1], h * row[2])
        u0, u1, u2 = _turned(u0, u1, u2, dt * row[0], dt * row[1], dt * row[2])
    return out
