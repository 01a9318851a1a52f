"""The vehicle as a body in water: Fossen's 6-DOF equations, integrated on the group.

    M nu_dot + C_RB(nu) nu + C_A(nu_r) nu_r + D(nu_r) nu_r + g(eta) = tau

nu = (u, v, w, p, q, r) is the body velocity (Fossen's order: b1, b2, b3 translations, then
the rotation rates about them), nu_r = nu - nu_c its velocity through the water (the current
nu_c, world-fixed, seen in body axes), M = M_RB + M_A the rigid body's mass with the centre of
gravity `cg_below_cb_m` below the centre (the pendulum) plus the water's added mass, C the
Coriolis and centripetal terms of each (Fossen's `m2c`), D linear plus quadratic damping,
g(eta) the weight at the centre of gravity against the buoyancy at the centre, and tau what
the six props push: each prop's thrust k n|n| along its axis at its position, and its
reaction torque about that axis. Prop speeds n come from the PropBank as before (delay, lag,
deadband, curve), each held at its mean over the tick.

The step is a fourth-order Runge-Kutta-Munthe-Kaas step on SE(3) x R^6 (Iserles, Munthe-Kaas,
Norsett and Zanna, "Lie-group methods", Acta Numerica 2000, the order-4 scheme with two
commutators), so the pose stays on the group to rounding; pure floats, as kinematics.py, since
numpy's cost per call would dominate at this size. The body file's format is documented in
docs/emulator.md; the bundled bodies are in firmware_sim/bodies/.
"""

from __future__ import annotations

import math
import tomllib
from collections.abc import Mapping, Sequence
from dataclasses import dataclass, replace
from importlib import resources
from pathlib import Path
from typing import Any

from protocol.vehicle import (
    DEFAULT_TRANS_UNITS_PER_M_S,
    N_PROPS,
    ROTATION_AXIS,
    TRANSLATION_AXIS,
)

from .kinematics import RigidBody, Vec3, rotate_inverse

GRAVITY_M_S2 = 9.81
Vec6 = tuple[float, float, float, float, float, float]


#: what a body's change can name (`BodyModel.changed`, scamp-sim --body-change): factors on
#: the file's added mass, its damping (linear and quadratic) and the pendulum's arm
#: (cg_below_cb_m); and misalign_deg.N, prop N's thrust line tilted that far (degrees)
#: further towards its pair's rotation axis
BODY_CHANGES = ("added_mass", "drag", "pendulum", "misalign_deg")


class BodyError(ValueError):
    """A body file that cannot be read, names a key it does not know, or a value out of range."""


@dataclass(frozen=True, slots=True)
class PropMount:
    """One prop on the body: where it is, which way it pushes, and how hard.

    thrust (N) = k n|n| with k = `thrust_forward` for n >= 0 and `thrust_reverse` below, n in
    command units; reaction torque (N m) = `reaction` n|n| about the axis."""

    position_m: Vec3
    axis: Vec3  # unit
    thrust_forward: float
    thrust_reverse: float
    reaction: float

    def wrench(self, forward: bool) -> Vec6:
        """(force, moment about the centre) per unit of n|n|, in body axes (Fossen's order)."""
        k = self.thrust_forward if forward else self.thrust_reverse
        (x, y, z), (ax, ay, az) = self.position_m, self.axis
        fx, fy, fz = k * ax, k * ay, k * az
        c = self.reaction
        return (
            fx,
            fy,
            fz,
            y * fz - z * fy + c * ax,
            z * fx - x * fz + c * ay,
            x * fy - y * fx + c * az,
        )


@dataclass(frozen=True, slots=True)
class BodyModel:
    """What a body file says, checked: the rigid body, the water's share, and the props."""

    name: str
    mass_kg: float
    inertia_kg_m2: Vec3  # about the centre, body axes
    added_mass: Vec6  # kg x3, kg m^2 x3
    linear_damping: Vec6  # N s/m x3, N m s/rad x3
    quadratic_damping: Vec6  # N s^2/m^2 x3, N m s^2/rad^2 x3
    cg_below_cb_m: float
    net_buoyancy_n: float  # buoyancy minus weight: 0 neutrally trimmed, > 0 it rises
    props: tuple[PropMount, ...]

    @property
    def weight_n(self) -> float:
        return self.mass_kg * GRAVITY_M_S2

    def mass_matrix(self) -> list[list[float]]:
        """M = M_RB + M_A (Fossen's order), the centre of gravity at (0, 0, -cg_below_cb_m)."""
        m, zg = self.mass_kg, -self.cg_below_cb_m
        out = [[0.0] * 6 for _ in range(6)]
        for i in range(3):
            out[i][i] = m + self.added_mass[i]
            out[3 + i][3 + i] = self.inertia_kg_m2[i] + self.added_mass[3 + i]
        # m S(r_g) and its transpose, r_g = (0, 0, zg): the pendulum couples surge with pitch
        # and sway with roll
        out[0][4] = out[4][0] = m * zg
        out[1][3] = out[3][1] = -m * zg
        return out

    def changed(self, key: str, value: float) -> BodyModel:
        """This body with one coefficient changed (`BODY_CHANGES`), as a campaign draws a
        body its file knows only roughly. The thrust stays the file's (calibrated or not):
        the props are the same props in other water, so their steady speeds move with the
        drag."""
        name, _, prop = key.partition(".")
        if name not in BODY_CHANGES or bool(prop) != (name == "misalign_deg"):
            raise BodyError(
                f"{key}: not a body change (added_mass, drag, pendulum: factors; "
                "misalign_deg.N: prop N's thrust line tilted, degrees)"
            )
        if not math.isfinite(value):
            raise BodyError(f"{key}: must be a number, got {value!r}")
        if name == "misalign_deg":
            n = _prop_number(prop, f"{name}.") - 1
            if abs(value) > 90:
                raise BodyError(f"{key}: must be -90..90 degrees, got {value!r}")
            props = list(self.props)
            props[n] = replace(props[n], axis=_tilted(props[n], value))
            return replace(self, props=tuple(props))
        if value < 0:
            raise BodyError(f"{key}: a factor must be 0 or more, got {value!r}")
        if name == "added_mass":
            return replace(self, added_mass=_vec6([c * value for c in self.added_mass]))
        if name == "drag":
            return replace(
                self,
                linear_damping=_vec6([c * value for c in self.linear_damping]),
                quadratic_damping=_vec6([c * value for c in self.quadratic_damping]),
            )
        return replace(self, cg_below_cb_m=self.cg_below_cb_m * value)  # the pendulum

    # ------------------------------------------------------------------ reading
    @classmethod
    def load(cls, name_or_path: str) -> BodyModel:
        """A bundled body by name (`scamp`) or a body file."""
        path = Path(name_or_path)
        bundled = resources.files("firmware_sim") / "bodies" / f"{name_or_path}.toml"
        if not path.suffix and bundled.is_file():
            text, where = bundled.read_text(encoding="utf-8"), name_or_path
        else:
            try:
                text, where = path.read_text(encoding="utf-8"), str(path)
            except FileNotFoundError:
                raise BodyError(
                    f"{name_or_path}: no such body file, and no bundled body of that name "
                    f"(bundled: {', '.join(bundled_bodies())})"
                ) from None
            except OSError as err:
                raise BodyError(f"cannot read {path}: {err.strerror}") from None
            except UnicodeDecodeError:
                raise BodyError(f"{path}: is not a text file (a body is TOML)") from None
        try:
            data = tomllib.loads(text)
        except tomllib.TOMLDecodeError as err:
            raise BodyError(f"{where}: not TOML ({err})") from None
        try:
            return cls.from_tables(data, path.stem if path.suffix else name_or_path)
        except BodyError as err:
            raise BodyError(f"{where}: {err}") from None

    @classmethod
    def from_tables(cls, data: Mapping[str, Any], name: str) -> BodyModel:
        reader = _Reader(data)
        mass = reader.number("mass_kg", low=0.0, strict=True)
        inertia = reader.vector("inertia_kg_m2", 3, low=0.0, strict=True)
        added = reader.vector("added_mass", 6, low=0.0)
        linear = reader.vector("linear_damping", 6, low=0.0)
        quadratic = reader.vector("quadratic_damping", 6, low=0.0)
        cg_below = reader.number("cg_below_cb_m", low=0.0)
        buoyancy = reader.number("net_buoyancy_n", default=0.0)
        arm = reader.number("prop_arm_m", low=0.0, strict=True)
        reaction = reader.number("reaction_torque", default=0.0)
        thrust = reader.get("thrust_coefficient", "calibrated")
        if thrust == "calibrated":
            per_axis = [_calibrated_thrust(quadratic[TRANSLATION_AXIS[k]]) for k in range(3)]
        elif isinstance(thrust, int | float) and not isinstance(thrust, bool) and thrust > 0:
            per_axis = [float(thrust)] * 3
        else:
            raise BodyError(
                f'thrust_coefficient: must be "calibrated" or a number above 0, got {thrust!r}'
            )
        props = [_spec_mount(n, arm, per_axis, reaction) for n in range(1, N_PROPS + 1)]
        for key, table in reader.tables("prop").items():
            n = _prop_number(key)
            props[n - 1] = _mount_from(table, props[n - 1], f"prop.{key}.")
        reader.done()
        body = cls(
            name,
            mass,
            (inertia[0], inertia[1], inertia[2]),
            _vec6(added),
            _vec6(linear),
            _vec6(quadratic),
            cg_below,
            buoyancy,
            tuple(props),
        )
        if any(body.mass_matrix()[i][i] <= 0 for i in range(6)):
            raise BodyError("the mass and inertia must leave every axis some mass")
        return body


def bundled_bodies() -> list[str]:
    folder = resources.files("firmware_sim") / "bodies"
    return sorted(
        p.name.removesuffix(".toml") for p in folder.iterdir() if p.name.endswith(".toml")
    )


def _calibrated_thrust(quadratic_damping: float) -> float:
    """k such that a pair run together at n reaches the spec's n / 500 m/s against quadratic
    drag alone: 2 k n^2 = d (n / 500)^2."""
    if quadratic_damping <= 0:
        raise BodyError(
            'thrust_coefficient = "calibrated" needs quadratic damping in each pair\'s '
            "translation (it balances the thrust at the spec's speeds)"
        )
    return quadratic_damping / (2.0 * DEFAULT_TRANS_UNITS_PER_M_S**2)


def _spec_mount(n: int, arm: float, thrust: list[float], reaction: float) -> PropMount:
    """The spec's geometry: pair k's props on opposite sides of the centre, `arm` from it, both
    pushing along the pair's translation axis, so that together they translate and opposed
    they turn about the pair's rotation axis; the pair's props spin opposite ways (their
    reaction torques cancel when they push together and add when they turn)."""
    k, first = (n - 1) // 2, n % 2 == 1
    t, r = TRANSLATION_AXIS[k], ROTATION_AXIS[k]
    o = 3 - t - r  # the third axis: o x t = r for the spec's pairs
    axis = [0.0, 0.0, 0.0]
    axis[t] = 1.0
    position = [0.0, 0.0, 0.0]
    position[o] = arm if first else -arm
    ratio = reaction if first else -reaction
    return PropMount(_vec3(position), _vec3(axis), thrust[k], thrust[k], ratio * thrust[k])


def _prop_number(key: str, where: str = "prop.") -> int:
    if key not in {str(n) for n in range(1, N_PROPS + 1)}:
        raise BodyError(f"{where}{key}: props are numbered 1..{N_PROPS}")
    return int(key)


def _mount_from(table: Any, base: PropMount, where: str) -> PropMount:
    """A prop's own keys over the spec's mount: position_m, axis (or misalign_deg, the thrust
    axis tilted that far towards the pair's rotation axis), thrust_forward, thrust_reverse,
    reaction (N m per unit^2)."""
    if not isinstance(table, Mapping):
        raise BodyError(f"{where.rstrip('.')}: must be a table")
    reader = _Reader(table, where)
    position = reader.vector("position_m", 3, default=base.position_m)
    axis = reader.vector("axis", 3, default=base.axis)
    tilt = reader.number("misalign_deg", default=None)
    if tilt is not None:
        if "axis" in table:
            raise BodyError(f"{where}misalign_deg: give axis or misalign_deg, not both")
        axis = _tilted(base, tilt)
    length = math.sqrt(sum(c * c for c in axis))
    if length < 1e-9:
        raise BodyError(f"{where}axis: must not be zero")
    forward = reader.number("thrust_forward", low=0.0, default=base.thrust_forward)
    reverse = reader.number("thrust_reverse", low=0.0, default=base.thrust_reverse)
    reaction = reader.number("reaction", default=base.reaction)
    reader.done()
    unit = tuple(c / length for c in axis)
    return PropMount(_vec3(position), _vec3(unit), forward, reverse, reaction)


def _tilted(mount: PropMount, degrees: float) -> Vec3:
    """The prop's thrust axis tilted `degrees` towards the rotation axis of its pair
    (position x axis, normalised), a unit vector."""
    px, py, pz = mount.position_m
    ax, ay, az = mount.axis
    rot = (py * az - pz * ay, pz * ax - px * az, px * ay - py * ax)
    norm = math.sqrt(sum(c * c for c in rot)) or 1.0
    a = math.radians(degrees)
    return _vec3(
        [math.cos(a) * b + math.sin(a) * c / norm for b, c in zip(mount.axis, rot, strict=True)]
    )


def _vec3(v: Sequence[float]) -> Vec3:
    return (float(v[0]), float(v[1]), float(v[2]))


def _vec6(v: Sequence[float]) -> Vec6:
    return (float(v[0]), float(v[1]), float(v[2]), float(v[3]), float(v[4]), float(v[5]))


class _Reader:
    """Typed reads of a table, each key once; `done` refuses the keys nobody read."""

    def __init__(self, table: Mapping[str, Any], where: str = "") -> None:
        self.table = table
        self.where = where
        self.read: set[str] = set()

    def get(self, key: str, default: Any) -> Any:
        self.read.add(key)
        return self.table.get(key, default)

    def number(
        self,
        key: str,
        low: float | None = None,
        strict: bool = False,
        default: Any = ...,
    ) -> Any:
        value = self.get(key, default)
        if value is ...:
            raise BodyError(f"{self.where}{key}: missing (a number)")
        if value is None and default is None:
            return None
        if (
            not isinstance(value, int | float)
            or isinstance(value, bool)
            or not math.isfinite(value)
        ):
            raise BodyError(f"{self.where}{key}: must be a number, got {value!r}")
        if low is not None and (value < low or (strict and value == low)):
            raise BodyError(
                f"{self.where}{key}: must be {'above' if strict else 'at least'} {low:g}, "
                f"got {value!r}"
            )
        return float(value)

    def vector(
        self, key: str, n: int, low: float | None = None, strict: bool = False, default: Any = ...
    ) -> tuple[float, ...]:
        value = self.get(key, default)
        if value is ...:
            raise BodyError(f"{self.where}{key}: missing ({n} numbers)")
        if not isinstance(value, list | tuple) or len(value) != n:
            raise BodyError(f"{self.where}{key}: must be {n} numbers, got {value!r}")
        out = []
        for v in value:
            if not isinstance(v, int | float) or isinstance(v, bool) or not math.isfinite(v):
                raise BodyError(f"{self.where}{key}: must be {n} numbers, got {value!r}")
            if low is not None and (v < low or (strict and v == low)):
                bound = "above" if strict else "at least"
                raise BodyError(f"{self.where}{key}: each must be {bound} {low:g}, got {value!r}")
            out.append(float(v))
        return tuple(out)

    def tables(self, key: str) -> Mapping[str, Any]:
        value = self.get(key, {})
        if not isinstance(value, Mapping):
            raise BodyError(f"{self.where}{key}: must be tables ([{key}.N])")
        return value

    def done(self) -> None:
        unknown = sorted(set(self.table) - self.read - {"name", "description"})
        if unknown:
            raise BodyError(f"{self.where}{unknown[0]}: not a body key")


class WaterBody(RigidBody):
    """The vehicle's pose X = (R, p) and body velocity nu, moved by the props and the water.

    A RigidBody (its pose, world_up_in_body, yaw, and `step`, the exact group update it
    ends each tick with) plus `velocity` (nu, Fossen's order) and `step_props`, which takes
    one tick's mean prop speeds and the world current."""

    __slots__ = (
        "_damp_l",
        "_damp_q",
        "_forward",
        "_inertia",
        "_inv",
        "_ma",
        "_mass",
        "_mass_matrix",
        "_mzg",
        "_restoring",
        "_reverse",
        "_weight_zg",
        "model",
        "velocity",
    )

    def __init__(self, model: BodyModel) -> None:
        self.model = model
        self._forward = [m.wrench(True) for m in model.props]
        self._reverse = [m.wrench(False) for m in model.props]
        self._mass = model.mass_kg
        self._mzg = -model.mass_kg * model.cg_below_cb_m  # m * z_g
        self._inertia = model.inertia_kg_m2
        self._ma = model.added_mass
        self._damp_l = model.linear_damping
        self._damp_q = model.quadratic_damping
        self._restoring = model.net_buoyancy_n
        self._weight_zg = model.weight_n * model.cg_below_cb_m
        self._mass_matrix = model.mass_matrix()
        self._inv = _inverse(self._mass_matrix)
        super().__init__()

    def reset(self) -> None:
        super().reset()
        self.velocity: Vec6 = (0.0, 0.0, 0.0, 0.0, 0.0, 0.0)

    def thrust(self, speeds: Sequence[float]) -> tuple[float, ...]:
        """tau: the props' wrench at these speeds (command units), Fossen's order."""
        t0 = t1 = t2 = t3 = t4 = t5 = 0.0
        forward, reverse = self._forward, self._reverse
        for i, n in enumerate(speeds):
            if n > 0.0:
                w, s = forward[i], n * n
            elif n < 0.0:
                w, s = reverse[i], -n * n
            else:
                continue
            t0 += s * w[0]
            t1 += s * w[1]
            t2 += s * w[2]
            t3 += s * w[3]
            t4 += s * w[4]
            t5 += s * w[5]
        return (t0, t1, t2, t3, t4, t5)

    def energy(self) -> float:
        """Kinetic energy of the body and its added water, 1/2 nu^T M nu (J)."""
        nu, m = self.velocity, self._mass_matrix
        return 0.5 * sum(nu[i] * m[i][j] * nu[j] for i in range(6) for j in range(6))

    def step_props(self, speeds: Sequence[float], dt: float, current: Vec3) -> None:
        """One tick of dt with the props at `speeds` and the water moving at `current` (world
        frame, m/s): the order-4 RKMK step, written out (this runs at every tick)."""
        tau = self.thrust(speeds)
        up0 = self.world_up_in_body()
        c0 = rotate_inverse(self.attitude, current) if current != (0.0, 0.0, 0.0) else None
        accel = self._accel
        nu0 = self.velocity
        u0, v0, w0, p0, q0, r0 = nu0
        h = 0.5 * dt
        # stage 1, at X0; k1 = dt nu0 as a twist (rotation, translation)
        a1 = accel(nu0, up0, c0, tau)
        k1 = (dt * p0, dt * q0, dt * r0, dt * u0, dt * v0, dt * w0)
        # stage 2, at X0 exp(k1/2), nu0 + dt a1/2
        nu2 = (
            u0 + h * a1[0], v0 + h * a1[1], w0 + h * a1[2],
            p0 + h * a1[3], q0 + h * a1[4], r0 + h * a1[5],
        )  # fmt: skip
        up2, c2 = _seen(0.5 * k1[0], 0.5 * k1[1], 0.5 * k1[2], up0, c0)
        a2 = accel(nu2, up2, c2, tau)
        k2 = (dt * nu2[3], dt * nu2[4], dt * nu2[5], dt * nu2[0], dt * nu2[1], dt * nu2[2])
        # stage 3, at X0 exp(k2/2 + [k1, k2]/8): only the rotation part matters to the forces
        b12 = _bracket(k1, k2)
        nu3 = (
            u0 + h * a2[0], v0 + h * a2[1], w0 + h * a2[2],
            p0 + h * a2[3], q0 + h * a2[4], r0 + h * a2[5],
        )  # fmt: skip
        up3, c3 = _seen(
            0.5 * k2[0] + 0.125 * b12[0],
            0.5 * k2[1] + 0.125 * b12[1],
            0.5 * k2[2] + 0.125 * b12[2],
            up0,
            c0,
        )
        a3 = accel(nu3, up3, c3, tau)
        k3 = (dt * nu3[3], dt * nu3[4], dt * nu3[5], dt * nu3[0], dt * nu3[1], dt * nu3[2])
        # stage 4, at X0 exp(k3)
        nu4 = (
            u0 + dt * a3[0], v0 + dt * a3[1], w0 + dt * a3[2],
            p0 + dt * a3[3], q0 + dt * a3[4], r0 + dt * a3[5],
        )  # fmt: skip
        up4, c4 = _seen(k3[0], k3[1], k3[2], up0, c0)
        a4 = accel(nu4, up4, c4, tau)
        k4 = (dt * nu4[3], dt * nu4[4], dt * nu4[5], dt * nu4[0], dt * nu4[1], dt * nu4[2])
        # X1 = X0 exp((k1 + 2 k2 + 2 k3 + k4)/6 + [k1, k4]/12); nu by classical RK4
        b = _bracket(k1, k4)
        s6, t12 = 1.0 / 6.0, 1.0 / 12.0
        v = [(k1[i] + 2.0 * (k2[i] + k3[i]) + k4[i]) * s6 + b[i] * t12 for i in range(6)]
        d6 = dt / 6.0
        self.velocity = (
            u0 + d6 * (a1[0] + 2.0 * (a2[0] + a3[0]) + a4[0]),
            v0 + d6 * (a1[1] + 2.0 * (a2[1] + a3[1]) + a4[1]),
            w0 + d6 * (a1[2] + 2.0 * (a2[2] + a3[2]) + a4[2]),
            p0 + d6 * (a1[3] + 2.0 * (a2[3] + a3[3]) + a4[3]),
            q0 + d6 * (a1[4] + 2.0 * (a2[4] + a3[4]) + a4[4]),
            r0 + d6 * (a1[5] + 2.0 * (a2[5] + a3[5]) + a4[5]),
        )
        self.step((v[0], v[1], v[2]), (v[3], v[4], v[5]), 1.0)

    def _accel(
        self, nu: Sequence[float], up: Vec3, c: Vec3 | None, tau: Sequence[float]
    ) -> list[float]:
        """nu_dot = M^-1 (tau - C_RB(nu) nu - C_A(nu_r) nu_r - D(nu_r) nu_r - g - M_A c_dot)."""
        u, v, w, p, q, r = nu
        ur, vr, wr = (u, v, w) if c is None else (u - c[0], v - c[1], w - c[2])
        m, mzg = self._mass, self._mzg
        ix, iy, iz = self._inertia
        xa, ya, za, ka, ma, na = self._ma
        # Fossen's m2c for M_RB: d1 = m v - m S(r_g) w, d2 = m S(r_g) v + I w, r_g = (0, 0, zg)
        d1x, d1y, d1z = m * u + mzg * q, m * v - mzg * p, m * w
        d2x, d2y, d2z = -mzg * v + ix * p, mzg * u + iy * q, iz * r
        # ... and for M_A on the velocity through the water
        e1x, e1y, e1z = xa * ur, ya * vr, za * wr
        e2x, e2y, e2z = ka * p, ma * q, na * r
        # C nu = [w x d1 ; v x d1 + w x d2] for each (with the relative velocity for M_A)
        s1x, s1y, s1z = d1x + e1x, d1y + e1y, d1z + e1z
        cfx = q * s1z - r * s1y
        cfy = r * s1x - p * s1z
        cfz = p * s1y - q * s1x
        s2x, s2y, s2z = d2x + e2x, d2y + e2y, d2z + e2z
        cmx = (v * d1z - w * d1y) + (vr * e1z - wr * e1y) + (q * s2z - r * s2y)
        cmy = (w * d1x - u * d1z) + (wr * e1x - ur * e1z) + (r * s2x - p * s2z)
        cmz = (u * d1y - v * d1x) + (ur * e1y - vr * e1x) + (p * s2y - q * s2x)
        # the water's frame turns under the body: M_A d(nu_c)/dt, d(c)/dt = -w x c
        if c is not None:
            cx, cy, cz = c
            cfx += xa * (q * cz - r * cy)
            cfy += ya * (r * cx - p * cz)
            cfz += za * (p * cy - q * cx)
        dl, dq = self._damp_l, self._damp_q
        gx, gy, gz = up
        buoy, wzg = self._restoring, self._weight_zg
        # restoring: the net buoyancy along world up; the weight at r_g: -W (r_g x up)
        f0 = tau[0] - cfx - (dl[0] + dq[0] * abs(ur)) * ur + buoy * gx
        f1 = tau[1] - cfy - (dl[1] + dq[1] * abs(vr)) * vr + buoy * gy
        f2 = tau[2] - cfz - (dl[2] + dq[2] * abs(wr)) * wr + buoy * gz
        f3 = tau[3] - cmx - (dl[3] + dq[3] * abs(p)) * p - wzg * gy
        f4 = tau[4] - cmy - (dl[4] + dq[4] * abs(q)) * q + wzg * gx
        f5 = tau[5] - cmz - (dl[5] + dq[5] * abs(r)) * r
        inv = self._inv  # its pattern: (0, 4), (1, 3) and the diagonal
        return [
            inv[0] * f0 + inv[1] * f4,
            inv[2] * f1 + inv[3] * f3,
            inv[4] * f2,
            inv[5] * f1 + inv[6] * f3,
            inv[7] * f0 + inv[8] * f4,
            inv[9] * f5,
        ]


def _inverse(m: list[list[float]]) -> tuple[float, ...]:
    """M^-1 of the pattern mass_matrix makes (a 2 x 2 block for surge and pitch, one for sway
    and roll, heave and yaw alone), as the ten numbers _accel reads."""

    def block(a: float, b: float, c: float, d: float) -> tuple[float, float, float, float]:
        det = a * d - b * c
        return d / det, -b / det, -c / det, a / det

    s00, s04, s40, s44 = block(m[0][0], m[0][4], m[4][0], m[4][4])
    w11, w13, w31, w33 = block(m[1][1], m[1][3], m[3][1], m[3][3])
    return (s00, s04, w11, w13, 1.0 / m[2][2], w31, w33, s40, s44, 1.0 / m[5][5])


def _bracket(x: Vec6, y: Vec6) -> Vec6:
    """[x, y] in twist coordinates: (w1 x w2, w1 x v2 - w2 x v1)."""
    a, b, c, d, e, f = x
    g, h, i, j, k, l = y  # noqa: E741
    return (
        b * i - c * h,
        c * g - a * i,
        a * h - b * g,
        (b * l - c * k) - (h * f - i * e),
        (c * j - a * l) - (i * d - g * f),
        (a * k - b * j) - (g * e - h * d),
    )


def _seen(px: float, py: float, pz: float, up: Vec3, c: Vec3 | None) -> tuple[Vec3, Vec3 | None]:
    """World up and the current in the axes of X0 exp(phi): exp(phi)^T applied to each."""
    th2 = px * px + py * py + pz * pz
    if th2 < 2.5e-4:  # the series, exact to rounding below 0.016 rad (a tick at top rate)
        a = 1.0 - th2 / 6.0 * (1.0 - th2 / 20.0)
        b = 0.5 - th2 / 24.0 * (1.0 - th2 / 30.0)
    else:
        th = math.sqrt(th2)
        a, b = math.sin(th) / th, (1.0 - math.cos(th)) / th2
    vx, vy, vz = up  # R^T v = v - a (phi x v) + b phi x (phi x v)
    kx, ky, kz = py * vz - pz * vy, pz * vx - px * vz, px * vy - py * vx
    seen_up = (
        vx - a * kx + b * (py * kz - pz * ky),
        vy - a * ky + b * (pz * kx - px * kz),
        vz - a * kz + b * (px * ky - py * kx),
    )
    if c is None:
        return seen_up, None
    vx, vy, vz = c
    kx, ky, kz = py * vz - pz * vy, pz * vx - px * vz, px * vy - py * vx
    return seen_up, (
        vx - a * kx + b * (py * kz - pz * ky),
        vy - a * ky + b * (pz * kx - px * kz),
        vz - a * kz + b * (px * ky - py * kx),
    )
