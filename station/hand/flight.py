"""The hand flight: stick states and the vehicle's health and pose in, one prop command per
stream deadline out. No IO here (the session feeds it), so that it is the same in real time,
in lockstep and under test.

Each axis the healthy props push is flown directly: the stick's fraction of its top rate,
rate-limited on the way up and ended at once on the way down (a stick let go stops within
one stream period). Each axis they do not is flown by its bracket cycle
(`planning.bracket_cycles`), one whole cycle at a time; the rotation axes a cycle borrows
are held where they were when it began (each cycle's start sees how far they drifted and
takes it back over the cycle), and brought back there when the assist ends.
"""

from __future__ import annotations

import math
from collections import deque
from collections.abc import Mapping
from dataclasses import dataclass

import numpy as np

import protocol as p
from protocol.vehicle import Calibration

from ..planning import se3
from ..planning.axes import AXES, ROTATION_AXES
from ..planning.bracket_cycles import BracketCycle, Loop, bracket_cycles, direct_axes
from ..planning.se3 import Array
from .mixer import Mixer
from .sticks import CENTRED, Sticks

SLEW_PER_S = 2.0  # of an axis's top rate a direct demand may grow by each second
LEVEL_INTEGRAL = 1.0  # of the borrowed axes' summed drift taken back at each cycle's start
LEVEL_S = 1.0  # seconds the levelling takes to bring a borrowed axis back, as a time constant
LEVEL_SHARE = 0.25  # of an axis's top rate the levelling may use
LEVEL_DONE_RAD = math.radians(0.2)  # borrowed axes this close to where they were: level
LEVEL_GIVE_UP_S = 10.0  # vehicle seconds the levelling tries before it says it could not
RATE_WINDOW_S = 0.5  # vehicle seconds of POSE a measured rate is taken over
DEFAULT_PERIOD_S = 4.0  # one bracket cycle


def euler(x: Array) -> Array:
    """Roll, pitch and heading of a pose (R = Rz Ry Rx), the angles the levelling holds."""
    r = x[:3, :3]
    return np.array(
        [
            math.atan2(r[2, 1], r[2, 2]),
            -math.asin(max(-1.0, min(1.0, r[2, 0]))),
            math.atan2(r[1, 0], r[0, 0]),
        ]
    )


def _wrap(angle: float) -> float:
    return (angle + math.pi) % (2 * math.pi) - math.pi


class CycleBook:
    """The bracket cycles for every health the vehicle may report, each worked out once
    (a cycle's exact flow takes a fraction of a second: done before the flight, not in
    the middle of a stream period)."""

    def __init__(self, calibration: Calibration, period_s: float, lag_s: float) -> None:
        self.calibration = calibration
        self.period_s = period_s
        self.lag_s = lag_s
        self._known: dict[tuple[str, str, str], BracketCycle] = {}

    def cycles(self, prop_ok: int) -> dict[str, BracketCycle]:
        found = bracket_cycles(prop_ok, self.calibration, self.period_s, self.lag_s)
        return {
            axis: self._known.setdefault((c.axis, c.first, c.second), c)
            for axis, c in found.items()
        }

    def prepare(self) -> None:
        """Work out the cycles of each pair lost alone (they are also those of two lost)."""
        for pair in range(3):
            ok = p.ALL_PROPS_OK & ~(0b11 << (2 * pair))
            for cycle in self.cycles(ok).values():
                _ = cycle.top


@dataclass(frozen=True)
class CycleRun:
    """One cycle under way: from `t0`, with the levelling's rates added over it."""

    cycle: BracketCycle
    loop: Loop
    t0: float
    level: Array


@dataclass(frozen=True)
class Assisted:
    """A direction flown by brackets, as the screen and the log say it."""

    axis: str
    first: str
    second: str
    top: float  # rad/s or m/s

    def line(self) -> str:
        unit, top = (
            ("deg/s", math.degrees(self.top))
            if self.axis in ROTATION_AXES
            else (
                "mm/s",
                1000 * self.top,
            )
        )
        return f"{self.axis} by brackets of {self.first} and {self.second}, up to {top:.2f} {unit}"


class HandFlight:
    def __init__(self, mixer: Mixer, book: CycleBook, prop_ok: int = p.ALL_PROPS_OK) -> None:
        self.mixer = mixer
        self.book = book
        self.sticks = CENTRED
        self.direct = np.zeros(6)  # the direct demand, rate-limited (rad/s, m/s)
        self.prop_ok = prop_ok
        self.cycles: Mapping[str, BracketCycle] = book.cycles(prop_ok)
        self.run: CycleRun | None = None
        self.last_cycled: str | None = None
        self.held: dict[str, float] = {}  # borrowed rotation axes -> the angle they hold
        self._drift: dict[str, float] = {}  # ... and the sum of their errors at cycle starts
        self.levelling_since: float | None = None
        self.attitude: Array | None = None  # roll, pitch, heading from the latest POSE
        self._poses: deque[tuple[float, Array]] = deque()
        self.measured = np.zeros(6)  # body rates over the last RATE_WINDOW_S of POSE
        self.command: tuple[float, ...] = (0.0,) * 6
        self.kept = 1.0  # share of the demand the 8 bits carried at the last command
        self._t_last: float | None = None
        self.level_failed: list[str] = []  # what the levelling could not bring back

    # ------------------------------------------------------------------ what comes in
    def set_sticks(self, sticks: Sticks) -> None:
        self.sticks = sticks

    def all_stop(self) -> None:
        """Every command to zero at once; a cycle is abandoned where it is."""
        self.sticks = CENTRED
        self.direct = np.zeros(6)
        self.run = None
        self._release()

    def set_health(self, prop_ok: int) -> list[str]:
        """A new health from STATUS: the authority switched live, a cycle whose axis is
        now pushed directly (or whose borrowed axes are lost) ended at once. The lines say
        what is flown how from now on."""
        if prop_ok == self.prop_ok:
            return []
        was = direct_axes(self.prop_ok)
        self.prop_ok = prop_ok
        self.cycles = self.book.cycles(prop_ok)
        direct = direct_axes(prop_ok)
        run = self.run
        if run is not None and (
            run.cycle.axis in direct or not {run.cycle.first, run.cycle.second} <= set(direct)
        ):
            self.run = None
        self.direct[[AXES.index(a) for a in AXES if a not in direct]] = 0.0
        return self.describe() if direct != was else []

    def describe(self) -> list[str]:
        """What the props left push directly, and what the assist flies (or cannot)."""
        direct = direct_axes(self.prop_ok)
        lines = [f"direct: {', '.join(direct) or 'nothing'}"]
        lines += [a.line() for a in self.assisted()]
        alone = [
            str(n)
            for n in range(1, 7)
            if self.prop_ok >> (n - 1) & 1 and not self.prop_ok >> ((n - 1) ^ 1) & 1
        ]
        if alone:
            lines.append(f"prop {', '.join(alone)} left at zero: its pair is not whole")
        lost = [a for a in AXES if a not in direct and a not in self.cycles]
        if lost:
            lines.append(f"not flown: {', '.join(lost)} (no single bracket of the props left)")
        return lines

    def assisted(self) -> list[Assisted]:
        return [Assisted(a, c.first, c.second, c.top) for a, c in self.cycles.items()]

    def pose(self, x: Array, t: float) -> None:
        """A POSE at vehicle time t: the attitude the levelling holds, and measured rates."""
        self.attitude = euler(x)
        self._poses.append((t, x))
        while len(self._poses) > 2 and self._poses[1][0] <= t - RATE_WINDOW_S:
            self._poses.popleft()
        t0, x0 = self._poses[0]
        if t > t0:
            self.measured = se3.log(np.linalg.inv(x0) @ x) / (t - t0)

    # ------------------------------------------------------------------ what goes out
    def top(self, axis: str) -> float:
        """Full stick on `axis`: 8 bits alone if pushed directly, else the cycle's top."""
        if axis in direct_axes(self.prop_ok):
            return self.mixer.top(axis in ROTATION_AXES)
        cycle = self.cycles.get(axis)
        return cycle.top if cycle is not None else 0.0

    def demanded(self) -> Array:
        """Each axis's demanded rate: the stick's fraction of its top."""
        f = self.sticks.fractions()
        return np.array([f[i] * self.top(a) for i, a in enumerate(AXES)])

    def next_command(self, t: float) -> tuple[float, ...]:
        """The command for the stream deadline at vehicle time t."""
        dt = 0.0 if self._t_last is None else max(0.0, t - self._t_last)
        self._t_last = t
        direct = direct_axes(self.prop_ok)
        target = self.demanded()
        for i, axis in enumerate(AXES):
            goal = target[i] if axis in direct else 0.0
            self.direct[i] = _slew(self.direct[i], goal, SLEW_PER_S * self.top(axis) * dt)
        self._follow_pilot(direct)
        self._cycle_at(t, target)
        twist = self.direct.copy()
        lag = np.zeros(6)
        run = self.run
        if run is not None:
            u, du = run.cycle.controls(t - run.t0, run.loop)  # its closing offsets in
            twist += u + run.level
            lag = run.cycle.lag_s * du
        elif self.levelling_since is not None:
            twist += self._levelling(t)
        speeds = self.mixer.speeds(twist) + self.mixer.speeds(lag)
        self.command, self.kept = self.mixer.commands(speeds, self.prop_ok)
        return self.command

    def _follow_pilot(self, direct: tuple[str, ...]) -> None:
        """A borrowed axis the pilot moves himself is his again: no longer held."""
        for axis in list(self.held):
            if axis in direct and getattr(self.sticks, axis) != 0.0:
                del self.held[axis]
                self._drift.pop(axis, None)

    def _cycle_at(self, t: float, target: Array) -> None:
        """End the cycle under way at its end; then start the next one the sticks ask
        (the assisted axes asked for take turns, a cycle each), or level."""
        run = self.run
        if run is not None and t < run.t0 + run.cycle.period_s - 1e-9:
            return
        self.run = None
        asked = [a for a in self.cycles if target[AXES.index(a)] != 0.0]
        if not asked:
            if self.held and self.levelling_since is None:
                self.levelling_since = t
            return
        if self.last_cycled in asked:
            asked = (
                asked[asked.index(self.last_cycled) + 1 :]
                + asked[: asked.index(self.last_cycled) + 1]
            )
        axis = asked[0]
        cycle = self.cycles[axis]
        self.last_cycled = axis
        self.levelling_since = None
        for borrowed in (cycle.first, cycle.second):
            if (
                borrowed in ROTATION_AXES
                and getattr(self.sticks, borrowed) == 0.0
                and borrowed not in self.held
                and self.attitude is not None
            ):
                self.held[borrowed] = float(self.attitude[ROTATION_AXES.index(borrowed)])
        level = np.zeros(6)
        for axis_held, err in self._held_errors().items():
            # what a cycle drifts by (the vehicle's own pendulum, a lag not quite the one
            # modelled) is learnt from the errors' sum: proportional and integral, per cycle
            total = self._drift.get(axis_held, 0.0) + err
            self._drift[axis_held] = total
            level[AXES.index(axis_held)] = -(err + LEVEL_INTEGRAL * total) / cycle.period_s
        loop = cycle.loop_for(float(target[AXES.index(axis)]))
        self.run = CycleRun(cycle, loop, t, level)

    def _held_errors(self) -> dict[str, float]:
        if self.attitude is None:
            return {}
        return {
            axis: _wrap(float(self.attitude[ROTATION_AXES.index(axis)]) - ref)
            for axis, ref in self.held.items()
        }

    def _levelling(self, t: float) -> Array:
        """After the assist: the borrowed axes brought back where they were."""
        assert self.levelling_since is not None
        errors = self._held_errors()
        if all(abs(e) < LEVEL_DONE_RAD for e in errors.values()):
            self._release()
            return np.zeros(6)
        if t - self.levelling_since > LEVEL_GIVE_UP_S:
            self.level_failed += [f"{a} {math.degrees(e):+.2f} deg" for a, e in errors.items()]
            self._release()
            return np.zeros(6)
        out = np.zeros(6)
        direct = direct_axes(self.prop_ok)
        for axis, err in errors.items():
            if axis in direct:
                most = LEVEL_SHARE * self.top(axis)
                out[AXES.index(axis)] = max(-most, min(most, -err / LEVEL_S))
        return out

    def _release(self) -> None:
        self.held.clear()
        self._drift.clear()
        self.levelling_since = None

    @property
    def flying_by_brackets(self) -> str | None:
        return self.run.cycle.axis if self.run is not None else None

    @property
    def levelling(self) -> bool:
        return self.levelling_since is not None


def _slew(now: float, goal: float, step: float) -> float:
    """Towards `goal` by at most `step` on the way up; at once on the way down (and
    through zero first when the stick crosses it)."""
    if goal == 0.0 or now * goal < 0.0:
        now = 0.0
    if abs(goal) <= abs(now):
        return goal
    return now + max(-step, min(step, goal - now))
