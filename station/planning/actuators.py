"""The station's model of the vehicle's props: transport delay and first-order lag.

Two uses: pre-compensating a script's commands so that the prop speeds follow the script
(c(t) = s(t) + tau s'(t), the inverse of the lag; the delay only shifts the whole motion
later, which leaves the end pose as it is, so the station just waits it out), and predicting
the motion that uncompensated commands give (to check a run against what the planner
expects). Written from docs/protocol.md's description; it does not borrow the emulator's code.
"""

from __future__ import annotations

import math
from collections.abc import Callable
from dataclasses import dataclass

import numpy as np

from protocol.vehicle import COMMAND_MAX, COMMAND_MIN, N_PROPS, Calibration

from . import se3
from .authority import Authority
from .body_response import BodyResponse, attitudes_up
from .commands import held_speeds_gamma, prop_speeds, stretch, to_commands
from .errors import PlanningError
from .lag_filter import first_order_lag
from .prop_specs import PropSpec, VehicleProfile
from .script import MotionScript
from .se3 import Array

#: the most a body's leg is stretched to fit 8 bits: past it the commands are clipped
#: (the forecast says what that costs) rather than a leg flown for many minutes
MAX_BODY_STRETCH = 12.0
#: the share of the 8 bits a body's inverse may ask of a prop: the rest is left for the
#: impulses kept at a script's ends and at each thrust's cusp through zero
BODY_HEADROOM = 0.8
BODY_SUBSTEPS = 4  # a body's forecast: 5 ms steps at 50 Hz (its fastest mode is ~1 s)


def mixing_matrix(calibration: Calibration | None = None) -> Array:
    """(6, 6): prop speeds (rows) to the steady twist they hold, the pair mixing."""
    cal = calibration or Calibration()
    return np.array([cal.twist_from_speeds(row.tolist()) for row in np.eye(6)])


#: how the props are steered to keep a body's impulse: the prop speed sent toward what is
#: wanted with this time constant (a tenth of a second: fast beside the body, gentle on
#: the props, which a one-interval inverse of their lag would drive from end to end), and
#: what is owed paid back over this many seconds
IMPULSE_TRACK_S = 0.1
IMPULSE_PAYBACK_S = 0.2


def _impulse_kept(
    speeds: Array,
    lags_s: Array,
    rate_hz: float,
    substeps: int,
    kicks: dict[int, Array] | None = None,
) -> Array:
    """Whole commands, each held for 1/rate_hz, under which each lagged prop's thrust (n|n|)
    keeps the impulse of the thrust of `speeds` (rows in time): chosen interval by interval
    from the speed the prop has reached and the impulse owed so far. On a body in water an
    impulse lost is a speed kept for good: a thrust through zero asks a prop's speed for a
    cusp (n ~ sqrt|thrust|) that no lag can follow, and the 8 bits' rounding adds a bias of
    its own (thrust is a square); both are owed, and paid back, so the body's momentum
    follows the plan's. `lags_s`: each prop's lag; `kicks`: impulses (thrust x intervals,
    per prop) owed from the interval they are keyed by. Limited to +-127 of the 8 bits: the
    stretch before it (`fit_and_predict`) keeps the speeds inside them, and what still
    clips the forecast counts."""
    lags = np.asarray(lags_s, dtype=float)
    decay = np.where(lags > 0, np.exp(-1.0 / (rate_hz * np.maximum(lags, 1e-9))), 0.0)
    gain = np.maximum(1.0, lags / IMPULSE_TRACK_S)
    payback = 1.0 / max(1.0, IMPULSE_PAYBACK_S * rate_hz)
    # each prop's speed at the end of each of the forecast's substeps, per unit of (c - n0)
    fractions = 1.0 - decay[None, :] ** ((np.arange(substeps)[:, None] + 1.0) / substeps)
    # symmetric: an opposed pair at -128 and +127 would push the body with the thrust of
    # 128^2 - 127^2, and against quadratic drag that is a drift of 16 units (3 cm/s)
    low, high = -float(COMMAND_MAX), float(COMMAND_MAX)
    want = speeds * np.abs(speeds)
    out = np.empty_like(speeds)
    n = np.zeros(speeds.shape[1])
    owed = np.zeros(speeds.shape[1])  # thrust x intervals
    for k in range(len(speeds)):
        if kicks and k in kicks:
            owed += kicks[k]
        thrust = want[k] + owed * payback
        goal = np.sign(thrust) * np.sqrt(np.abs(thrust))
        c = np.clip(np.rint(n + gain * (goal - n)), low, high)
        out[k] = c
        path = n + fractions * (c - n)  # (substeps, props)
        owed += want[k] - np.mean(path * np.abs(path), axis=0)
        n = path[-1]
    return out


def _speed_change(
    script: MotionScript,
    authority: Authority,
    t: Array,
    rate_hz: float,
    calibration: Calibration | None,
) -> tuple[Array, float]:
    """The props' speeds' change across a quarter interval either side of each time t, and
    that span: their rate is the one over the other (a caller mixing the change into body
    axes first divides after)."""
    h = 0.25 / rate_hz
    change = prop_speeds(script, authority, t + h, calibration) - prop_speeds(
        script, authority, t - h, calibration
    )
    return change, 2 * h


@dataclass(frozen=True)
class PropModel:
    """The props as the station models them: every prop ideal with one lag and one delay,
    or (`props`) each its own delay, lag and gain each way, deadband and curve, as
    `scamp-station identify` measures them (`from_profile`)."""

    lag_s: float = 0.0
    delay_s: float = 0.0
    props: tuple[PropSpec, ...] | None = None
    #: the vehicle as a body in water (body_response.py): the props' thrust drives each
    #: axis's speed through inertia, drag and the pendulum; None, the paper's kinematics
    body: BodyResponse | None = None
    #: a constant body twist (rad/s, m/s) that moves the vehicle whatever the props are
    #: told: what a prop stuck spinning leaves once its partner is held against it
    #: (session/control/stuck.py); None, nothing
    push: tuple[float, ...] | None = None

    #: lag time constants the props take to spin down to nothing worth counting (e^-5)
    SETTLE_TAUS = 5.0

    @classmethod
    def from_profile(cls, profile: VehicleProfile) -> PropModel:
        """Each prop as measured; `lag_s` and `delay_s` the slowest of them."""
        return cls(profile.max_lag_s, profile.max_delay_s, profile.props, profile.response)

    @property
    def settle_s(self) -> float:
        """Vehicle seconds for the props to spin down once the commands stop (and, on a body
        in water, for it to coast to what is left of its speed)."""
        tail = self.body.TAIL_S if self.body is not None else 0.0
        return self.delay_s + self.SETTLE_TAUS * self.lag_s + tail

    @property
    def _uniform(self) -> bool:
        """Every prop ideal with the same lag and delay: the one-lag model's fast path."""
        return self.props is None or all(
            p.ideal and p.lag_forward_s == self.lag_s and p.delay_s == self.delay_s
            for p in self.props
        )

    def commands(
        self,
        script: MotionScript,
        authority: Authority,
        rate_hz: float,
        calibration: Calibration | None = None,
        compensate: bool = True,
    ) -> Array:
        """(n, 6) int commands at rate_hz over the script (each held for 1/rate_hz)."""
        return to_commands(self.raw_commands(script, authority, rate_hz, calibration, compensate))

    def raw_commands(
        self,
        script: MotionScript,
        authority: Authority,
        rate_hz: float,
        calibration: Calibration | None = None,
        compensate: bool = True,
    ) -> Array:
        """The commands before rounding and saturation."""
        n = max(1, round(script.t_f * rate_hz))
        mid: Array = (np.arange(n, dtype=float) + 0.5) / rate_hz
        if self.body is not None:
            return self._body_commands(script, authority, rate_hz, calibration, mid, compensate)
        if compensate and not self._uniform:
            return self._profile_commands(script, authority, rate_hz, calibration, n)
        speeds = prop_speeds(script, authority, mid, calibration)
        if compensate and self.lag_s > 0:
            change, span = _speed_change(script, authority, mid, rate_hz, calibration)
            speeds = speeds + self.lag_s * (change / span)
        return speeds

    def _body_path(
        self,
        script: MotionScript,
        authority: Authority,
        rate_hz: float,
        calibration: Calibration | None,
        mid: Array,
        tail: int = 0,
    ) -> Array:
        """The prop speeds a body's inertia, drag, pendulum and couplings ask for to follow
        the script's twist at each interval's middle, and `tail` intervals of rest after it
        (body_response.py)."""
        assert self.body is not None
        mixing = mixing_matrix(calibration)
        twist = prop_speeds(script, authority, mid, calibration) @ mixing
        change, span = _speed_change(script, authority, mid, rate_hz, calibration)
        rate = change @ mixing / span
        if tail:
            twist = np.vstack([twist, np.zeros((tail, 6))])
            rate = np.vstack([rate, np.zeros((tail, 6))])
        up = attitudes_up(twist, 1.0 / rate_hz)
        speeds: Array = self.body.speeds_for(twist, rate, up, calibration)
        return speeds

    @staticmethod
    def _used(
        authority: Authority, calibration: Calibration | None
    ) -> np.ndarray[tuple[int], np.dtype[np.bool_]]:
        """The props the authority flies (the others may have failed)."""
        used: np.ndarray[tuple[int], np.dtype[np.bool_]] = np.any(
            authority.speeds_per_unit(calibration) != 0, axis=0
        )
        return used

    def _body_commands(
        self,
        script: MotionScript,
        authority: Authority,
        rate_hz: float,
        calibration: Calibration | None,
        mid: Array,
        compensate: bool,
    ) -> Array:
        """The commands that hold a body in water on the script's twist: the prop speeds its
        inertia, drag, pendulum and couplings ask for (`_body_path`), then those whose
        lagged thrust keeps their impulse (`_impulse_kept`), running on after the script
        until the props have stopped the body. Uncompensated, the kinematic speeds."""
        assert self.body is not None
        if not compensate:
            return prop_speeds(script, authority, mid, calibration)
        mixing = mixing_matrix(calibration)
        # the body must be brought to rest after the script (while the props spin down),
        # and set going where the script starts under way: a speed the script starts or ends
        # with is an impulse at that end, owed from there and paid as the 8 bits allow
        ends = prop_speeds(script, authority, np.array([0.0, script.t_f]), calibration) @ mixing
        stop = round(self.SETTLE_TAUS * self.lag_s * rate_hz) + 1
        speeds = self._body_path(script, authority, rate_hz, calibration, mid, stop)
        inertia = self.body.inertia()
        steps = [(0, ends[0]), (len(mid), -ends[1])]
        # ... and a script of pieces may step its speeds where one piece meets the next
        for b in script.breaks[1:-1]:
            pair = prop_speeds(script, authority, np.array([b - 1e-9, b + 1e-9]), calibration)
            steps.append((min(len(mid) - 1, round(b * rate_hz)), (pair[1] - pair[0]) @ mixing))
        kicks: dict[int, Array] = {}
        for k, jump in steps:
            kick = self.body.thrust_of_drive(inertia @ jump, calibration) * rate_hz
            kicks[k] = kicks.get(k, 0.0) + kick
        # only the props the authority flies: the others may have failed (what they would
        # have cancelled of the body's couplings is left to the forecast and Level 1)
        used = self._used(authority, calibration)
        speeds[:, ~used] = 0.0
        for kick in kicks.values():
            kick[~used] = 0.0
        if self.props is None:
            return _impulse_kept(speeds, np.full(6, self.lag_s), rate_hz, BODY_SUBSTEPS, kicks)
        # each prop as measured: its own lag (the mean of its two), and those with less
        # delay than the slowest started later by the difference, so that every prop's
        # thrust comes in step (their curves' gains and deadbands are not inverted here)
        lags = np.array([0.5 * (p.lag_forward_s + p.lag_reverse_s) for p in self.props])
        out = _impulse_kept(speeds, lags, rate_hz, BODY_SUBSTEPS, kicks)
        shifts = [round((self.delay_s - p.delay_s) * rate_hz) for p in self.props]
        late = np.zeros((len(out) + max(shifts), 6))
        for i, shift in enumerate(shifts):
            late[shift : shift + len(out), i] = out[:, i]
        return late

    def body_demand(
        self,
        script: MotionScript,
        authority: Authority,
        rate_hz: float,
        calibration: Calibration | None = None,
    ) -> float:
        """The largest prop speed a body in water asks of the props along the script (its
        inverse alone, before the impulses kept at its ends and cusps): what decides how
        far a body's leg is stretched, with BODY_HEADROOM of the 8 bits left for those."""
        n = max(1, round(script.t_f * rate_hz))
        mid: Array = (np.arange(n, dtype=float) + 0.5) / rate_hz
        speeds = self._body_path(script, authority, rate_hz, calibration, mid)
        used = self._used(authority, calibration)
        return float(np.abs(speeds[:, used]).max()) if used.any() else 0.0

    def _profile_commands(
        self,
        script: MotionScript,
        authority: Authority,
        rate_hz: float,
        calibration: Calibration | None,
        n: int,
    ) -> Array:
        """Each prop's commands for the script's speeds: the lag compensated with the time
        constant of the way the prop is heading, the curve inverted, and the props with less
        delay than the slowest started later by the difference, so that every prop's speed
        follows the script in step (the paper counted on equal delays; these need not be)."""
        assert self.props is not None
        shifts = [round((self.delay_s - p.delay_s) * rate_hz) for p in self.props]
        rows = n + max(shifts)
        out = np.zeros((rows, N_PROPS))
        for shift in sorted(set(shifts)):
            t: Array = (np.arange(rows, dtype=float) - shift + 0.5) / rate_hz
            inside = (t >= 0) & (t <= script.t_f)
            s = prop_speeds(script, authority, t, calibration)
            change, span = _speed_change(script, authority, t, rate_hz, calibration)
            ds = change / span
            for i, spec in enumerate(self.props):
                if shifts[i] != shift:
                    continue
                ahead_f = s[:, i] + spec.lag_forward_s * ds[:, i]
                ahead_r = s[:, i] + spec.lag_reverse_s * ds[:, i]
                target = np.where(ahead_f > 0, ahead_f, np.where(ahead_r < 0, ahead_r, 0.0))
                out[:, i] = np.where(inside, spec.command_for(target), 0.0)
        return out

    def speeds(self, commands: Array, rate_hz: float, substeps: int = 8) -> tuple[Array, Array]:
        """Prop speeds on a grid of substeps per command: (times, speeds (n*substeps, 6))."""
        dt = 1.0 / (rate_hz * substeps)
        if not self._uniform:
            return self._profile_speeds(commands, rate_hz, substeps, dt)
        delay_n = round(self.delay_s * rate_hz)
        held = np.repeat(np.vstack([np.zeros((delay_n, 6)), commands]), substeps, axis=0)
        decay = math.exp(-dt / self.lag_s) if self.lag_s > 0 else 0.0
        # y[n] = decay * y[n-1] + (1 - decay) * c[n]: the exact lag over each substep
        out: Array = first_order_lag(held, decay)
        times: Array = (np.arange(len(held), dtype=float) + 1) * dt
        return times, out

    def _profile_speeds(
        self, commands: Array, rate_hz: float, substeps: int, dt: float
    ) -> tuple[Array, Array]:
        """Each prop through its own delay, curve and lag (the forward time constant while
        it heads for a forward speed, or coasts down from one; the reverse one otherwise)."""
        assert self.props is not None
        longest = round(self.delay_s * rate_hz)
        rows = len(commands) + longest
        held = np.zeros((rows, N_PROPS))
        for i, spec in enumerate(self.props):
            d = round(spec.delay_s * rate_hz)
            held[d : d + len(commands), i] = spec.speed_of(commands[:, i])
        target = np.repeat(held, substeps, axis=0)

        def decay(lag: float) -> float:
            return math.exp(-dt / lag) if lag > 0 else 0.0

        forward = np.array([decay(p.lag_forward_s) for p in self.props])
        reverse = np.array([decay(p.lag_reverse_s) for p in self.props])
        out = np.empty_like(target)
        y = np.zeros(N_PROPS)
        for k, goal in enumerate(target):
            heading_forward = (goal > 0) | ((goal == 0) & (y > 0))
            y = goal + (y - goal) * np.where(heading_forward, forward, reverse)
            out[k] = y
        times: Array = (np.arange(len(target), dtype=float) + 1) * dt
        return times, out

    def predicted_gamma(
        self,
        commands: Array,
        rate_hz: float,
        calibration: Calibration | None = None,
        settle_s: float = 0.0,
        substeps: int = 8,
    ) -> Array:
        """gamma of X at the end of the commands (plus settle_s of zeros), through the props."""
        extra = np.zeros((round(settle_s * rate_hz), 6), dtype=int)
        if self.body is not None:
            substeps = BODY_SUBSTEPS
        _, s = self.speeds(np.vstack([commands, extra]), rate_hz, substeps)
        dt = 1.0 / (rate_hz * substeps)
        if self.body is not None:
            twists = self.body.twists(s, dt, calibration, substeps)
            if self.push is not None:
                twists = twists + np.asarray(self.push)
            return se3.gamma(se3.product(se3.exp(dt * substeps * twists)))
        return held_speeds_gamma(s, dt, calibration, self.push)


@dataclass(frozen=True)
class VehiclePlan:
    """A script as the vehicle will get it: its commands and where they are predicted to go."""

    script: MotionScript
    commands: Array
    predicted_gamma: Array
    predicted_error: float  # |log(X_goal^-1 X_predicted)|
    iterations: int
    candidate: int = 0  # which of the (duration, target) pairs asked for it was planned for


def predicted_miss(goal: Array, predicted_gamma: Array, attitude_only: bool = False) -> float:
    """How far a predicted end point lands from the goal pose: |log(X_goal^-1 X_predicted)|;
    `attitude_only` (an authority of rotations only, which cannot undo a push): the angle
    between their attitudes alone."""
    miss = np.linalg.inv(goal) @ se3.from_gamma(predicted_gamma)
    if attitude_only:
        miss[:3, 3] = 0.0
    return float(np.linalg.norm(se3.log(miss)))


def fit_and_predict(
    make_script: Callable[[Array], tuple[MotionScript, Authority]],
    gamma_goal: Array,
    props: PropModel,
    rate_hz: float,
    calibration: Calibration | None = None,
    compensate: bool = True,
    iterations: int = 4,
    tol: float = 1e-5,
    attitude_only: bool = False,
) -> VehiclePlan:
    """Plan, map to 8-bit commands (stretched until the compensated commands fit), predict
    the end point through the props, and aim past the predicted miss (X_aim <- X_aim
    X_pred^-1 X_goal) for a few rounds: the 8 bits and the lag are then planned for, not
    left to Level 1. Keeps the round that is predicted to land closest (in attitude alone,
    `attitude_only`)."""
    goal = se3.from_gamma(gamma_goal)
    aim = np.asarray(gamma_goal, dtype=float)
    best: VehiclePlan | None = None
    settle = props.settle_s
    factor = 1.0
    last_aim: Array | None = None
    best_aim = aim
    for k in range(1, iterations + 1):
        try:
            script, authority = make_script(aim)
        except PlanningError:
            if best is None or props.body is None:
                raise
            if last_aim is None:
                break  # an aim past a large predicted miss may be beyond one script
            # a body's aim went too far: half the step, once per round
            aim, last_aim = 0.5 * (aim + last_aim), None
            continue
        last_aim = aim
        if props.body is not None and factor > 1.0:
            # a body's rounds keep the stretch the first needed, so that the aim compares
            # like with like (its misses do not change smoothly with the stretch)
            script = stretch(script, factor)
        # stretched until the commands fit; on a body in water they shrink as 1/stretch only
        # roughly, and not at all where they hold the vehicle against its pendulum: stretched
        # again while that still helps, the 8 bits left to clip the rest (the forecast says
        # what that costs)
        before, more = math.inf, 1.0
        for _ in range(6 if props.body is not None else 1):
            if props.body is not None and compensate:
                peak = props.body_demand(script, authority, rate_hz, calibration) / (
                    BODY_HEADROOM * COMMAND_MAX
                )
            else:
                raw = props.raw_commands(script, authority, rate_hz, calibration, compensate)
                peak = max(float(raw.max()) / COMMAND_MAX, float(raw.min()) / COMMAND_MIN)
            # stretched on while each stretch wins at least half the fall it asked for
            if peak <= 1.0 or peak > before / math.sqrt(more):
                break
            more = peak * 1.02
            if props.body is not None:
                more = min(more, MAX_BODY_STRETCH / factor)
                if more <= 1.0:
                    break
            script = stretch(script, more)
            factor *= more
            before = peak
        cmds = props.commands(script, authority, rate_hz, calibration, compensate)
        pred = props.predicted_gamma(cmds, rate_hz, calibration, settle_s=settle)
        miss = predicted_miss(goal, pred, attitude_only)
        if best is None or miss < best.predicted_error:
            best = VehiclePlan(script, cmds, pred, miss, k)
        if miss < tol:
            break
        if props.body is not None and miss > 2.0 * best.predicted_error and k > 1:
            # the aim overshot (a body's misses are not smooth in the aim): half way back
            # towards the best round's aim
            aim = 0.5 * (aim + best_aim)
            continue
        if miss <= best.predicted_error:
            best_aim = aim
        aim = se3.gamma_near(se3.from_gamma(aim) @ np.linalg.inv(se3.from_gamma(pred)) @ goal, aim)
    assert best is not None
    return best
