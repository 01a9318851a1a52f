"""The experiments `scamp-station identify` flies, through the link and nothing else of the
vehicle's (docs/protocol.md's messages; SIM_RESET where the vehicle offers it, to put it back where
it started between experiments, as an operator in a tank would):

1. the six props at once, each read off its own STATUS prop speed: a step to +c, a
   reversal to -c, a step back to 0 (delay, lag and gain each way); then a staircase of
   small commands (the deadband);
2. the paper's Figure 11: each pair opposed (a rotation) and together (a translation) at
   a few commands each way, the rate each gives measured from POSE over a steady stretch.

Each is a schedule of commands on vehicle time; the command stream plays it.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass, field

import numpy as np

import protocol as p
from protocol.vehicle import N_PROPS, ROTATION_AXIS, TRANSLATION_AXIS

from ..planning import se3
from ..planning.poses import pose_matrix
from ..runtime.link import VehicleLink
from ..runtime.streamer import CommandStreamer
from .homing import Homing

STEP_COMMAND = 100
STEP_HOLD_S = 3.0  # each step held this long: five lags of 0.6 s
STAIRS = (1, 2, 3, 4, 5, 6, 7, 8, 10, 12)  # the deadband's staircase
STAIR_HOLD_S = 2.0
CALIBRATION_COMMANDS = (40, 80, 120)
SETTLE_S = 2.0  # from a new constant command to its steady rate: delay and 6 lags of 0.3 s
WINDOW_S = 1.0  # the steady stretch a rate is measured over
# STATUS (25 bytes) and POSE (31 bytes) within what 9600 baud carries (960 bytes/s), with
# room for the ACKs: 833 bytes/s for the props, 745 for the calibration
STATUS_MS_PROPS = 30
LINE_SHARE_STATUS = 0.9  # of the line the props experiment's STATUS stream may take


def props_status_ms(link: VehicleLink) -> int:
    """STATUS's period for the props experiment: STATUS_MS_PROPS, or as much longer as a
    signed session's 4 more bytes a frame need to leave a tenth of the line (34 ms at 9600
    baud), so that the vehicle's answers still get through."""
    tag = p.TAG_BYTES if link.signing is not None else 0
    frame = p.OVERHEAD + p.Status.STRUCT.size + tag
    shortest = math.ceil(1000 * frame / (LINE_SHARE_STATUS * link.line_rate))
    return max(STATUS_MS_PROPS, shortest)


STATUS_MS_CALIBRATION = 200
POSE_MS_CALIBRATION = 50


@dataclass
class Readings:
    """What the vehicle said during one experiment: STATUS speeds and POSEs, vehicle time."""

    status: list[tuple[float, tuple[int, ...]]] = field(default_factory=list)
    poses: list[tuple[float, np.ndarray]] = field(default_factory=list)

    def listener(self, msg: p.Message, vt: float) -> None:
        if isinstance(msg, p.Status):
            self.status.append((msg.time_ms / 1000.0, msg.prop_speeds))
        elif isinstance(msg, p.Pose):
            self.poses.append((msg.time_ms / 1000.0, pose_matrix(msg)))


Schedule = list[tuple[float, tuple[int, ...]]]  # (duration s, the six commands)


def props_schedule() -> Schedule:
    """The six props at once: rest, +c, -c, rest, then the staircase. STATUS reports each
    prop's own speed, and a prop's speed answers its own command alone, so that the six
    are measured in the vehicle time one of them takes. Each pair runs together, a
    translation out and back (a rotation, the pairs opposed, would tumble the vehicle
    about all three axes at once, and the pendulum would swing with it)."""

    def every(c: int) -> tuple[int, ...]:
        return (c,) * N_PROPS

    steps = [(1.0, every(0)), (STEP_HOLD_S, every(STEP_COMMAND))]
    steps += [(STEP_HOLD_S, every(-STEP_COMMAND)), (STEP_HOLD_S, every(0))]
    return steps + [(STAIR_HOLD_S, every(c)) for c in STAIRS] + [(1.0, every(0))]


def pair_commands(pair: int, command: int, rotation: bool) -> tuple[int, ...]:
    """Pair `pair` (0-based) opposed (rotation: +c, -c) or together (translation: +c, +c)."""
    out = [0] * N_PROPS
    out[2 * pair] = command
    out[2 * pair + 1] = -command if rotation else command
    return tuple(out)


def settle_time(delay_s: float, lag_s: float) -> float:
    """From a new constant command to its steady rate: the delay and six lags (the speed
    within 0.25% of its end), and never less than SETTLE_S."""
    return max(SETTLE_S, delay_s + 6 * lag_s)


def calibration_schedule(pair: int, rotation: bool, settle_s: float = SETTLE_S) -> Schedule:
    """Each calibration command forward then reverse (the vehicle comes back), each held
    for its settling (`settle_s`, from the props as measured) and its measuring window."""
    steps: Schedule = [(1.0, (0,) * N_PROPS)]
    for c in CALIBRATION_COMMANDS:
        for sign in (1, -1):
            steps.append((settle_s + WINDOW_S, pair_commands(pair, sign * c, rotation)))
    return [*steps, (2.0, (0,) * N_PROPS)]


def change_times(start: float, schedule: Schedule) -> list[float]:
    """Vehicle times each entry of a schedule begins, and the time it ends, last."""
    times = [start]
    for duration, _ in schedule:
        times.append(times[-1] + duration)
    return times


def rate_over(
    poses: Sequence[tuple[float, np.ndarray]], t0: float, t1: float, pair: int, rotation: bool
) -> float:
    """The pair's body rate (rad/s about its rotation axis, or m/s along its translation
    axis) from the POSEs stamped in [t0, t1]: the motion between the first and the last,
    in the body frame of the first."""
    inside = [(t, x) for t, x in poses if t0 <= t <= t1]
    if len(inside) < 2:
        raise p.ScampError(
            f"too few POSEs between t={t0:.2f} s and t={t1:.2f} s to measure a rate "
            f"({len(inside)}): the vehicle's POSE stream stopped"
        )
    (ta, xa), (tb, xb) = inside[0], inside[-1]
    twist = se3.log(np.linalg.inv(xa) @ xb) / (tb - ta)  # (omega, v) in the body frame
    return float(twist[ROTATION_AXIS[pair]] if rotation else twist[3 + TRANSLATION_AXIS[pair]])


def tilt_over(poses: Sequence[tuple[float, np.ndarray]], t0: float, t1: float, pair: int) -> float:
    """The mean, over the POSEs stamped in [t0, t1] (trapezoids, the same stretch as
    `rate_over`), of the term a pendulum rights the pair's rotation by: the pendulum turns
    the body at (-g_y, g_x, 0)/tau with g world up in body axes, so about b1 (roll) -g_y,
    about b2 (pitch) g_x, and nothing about b3 (yaw)."""
    axis = ROTATION_AXIS[pair]
    inside = [(t, x) for t, x in poses if t0 <= t <= t1]
    if axis == 2 or len(inside) < 2:
        return 0.0
    times = np.array([t for t, _ in inside])
    ups = np.array([x[:3, :3].T @ np.array([0.0, 0.0, 1.0]) for _, x in inside])
    term = -ups[:, 1] if axis == 0 else ups[:, 0]
    return float(np.trapezoid(term, times) / (times[-1] - times[0]))


class Experimenter:
    """Plays schedules through the command stream on an armed vehicle and keeps what the
    vehicle says meanwhile. Between experiments it puts the vehicle back where it started:
    by SIM_RESET (`homing` None: a simulator that offers it), or by flying it there."""

    def __init__(self, link: VehicleLink, streamer: CommandStreamer, homing: Homing | None) -> None:
        self.link = link
        self.streamer = streamer
        self.homing = homing
        self.vehicle_s = 0.0  # vehicle seconds of experiments flown
        self._rates = (0, 0)  # STATUS and POSE periods the experiments asked for

    async def rates(self, status_ms: int, pose_ms: int) -> None:
        await self.link.set_rates(status_ms, pose_ms)
        self._rates = (status_ms, pose_ms)

    async def play(self, schedule: Schedule) -> tuple[Readings, list[float]]:
        """Fly the schedule from the next stream deadline; the readings and its change
        times (vehicle time)."""
        readings = Readings()
        self.link.add_listener(readings.listener)
        clock = self.link.clock
        start = self.streamer.start_after(clock.now())
        times = change_times(start, schedule)
        commands = [c for _, c in schedule]

        def source(t: float) -> tuple[int, ...] | None:
            k = int(np.searchsorted(times, t, side="right")) - 1
            return commands[k] if 0 <= k < len(commands) else (0,) * N_PROPS

        try:
            with self.streamer.handed(source, then=resting):
                await clock.sleep_until(times[-1] + 0.2)
        finally:
            self.link.remove_listener(readings.listener)
        self.vehicle_s += times[-1] - start
        if self.link.error is not None:
            raise self.link.error
        return readings, times

    async def put_back(self, settle_s: float = SETTLE_S) -> None:
        """Between experiments, the vehicle where it started: SIM_RESET and re-armed, or
        flown back (its props then given `settle_s` to spin down), the experiments' rates
        restored."""
        if self.homing is None:
            await self.link.expect_ok(p.SimReset())
            await self.link.arm()
            return
        await self.homing.fly_home(settle_s)
        await self.rates(*self._rates)


def resting(t: float) -> tuple[int, ...] | None:
    """Between experiments: nothing to command (the stream sends HEARTBEAT), so that a
    vehicle just reset and not yet armed again gets no MOTOR_CMD."""
    return None
