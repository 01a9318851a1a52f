"""Flying the vehicle back to where identify found it, for a vehicle without SIM_RESET (real
firmware in a tank, or `scamp-station identify --fly-back`): as an operator would, with all
six props, steering on POSE.

Identify's experiments run on a vehicle whose props are all healthy, so every direction of
se(3) is pushed directly and no motion script is needed: at each POSE the station commands
the body twist that would close a fraction of the way home in a second, u = k log(X^-1
X_home), through the pair mixing and each prop's curve as far as it has measured them (its
deadband, its gain each way). Once the vehicle is within half the tolerance it holds the
props at zero and lets them spin down; the pose after that is what is reported.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np

import protocol as p
from protocol.vehicle import N_PROPS, Calibration

from ..planning import se3
from ..planning.poses import errors, mean_pose, pose_matrix
from ..planning.prop_specs import PropSpec
from ..runtime.link import VehicleLink
from ..runtime.streamer import CommandStreamer

TOLERANCE_DEG = 1.0  # the "where it found it": within 1 degree and 5 mm
TOLERANCE_MM = 5.0
GAIN = 0.6  # 1/s: the share of the way home commanded per second (the props' lag and
# delay, 0.6 s and 0.2 s at most, leave this loop well damped)
# far from home the commanded twist is scaled to stay within these: a steady pace, not full
# thrust
MAX_RATE = 0.3  # rad/s
MAX_SPEED = 0.08  # m/s
COMMAND_LIMIT = 100  # of the 127 a prop takes: room for the curve's inverse
HOLD_S = 1.0  # inside half the tolerance this long: arrived
MAX_FLIGHT_S = 120.0
POSE_MS = 50
STATUS_MS = 200  # STATUS (25 bytes) and POSE (31) within 9600 baud
HOME_SAMPLES = 5  # POSEs averaged for the starting pose


@dataclass(frozen=True, slots=True)
class Homecoming:
    """Where a flight home ended: how far from home, in mm and degrees, after the props
    spun down, and the vehicle seconds it took."""

    position_mm: float
    attitude_deg: float
    flight_s: float

    @property
    def home(self) -> bool:
        return self.position_mm <= TOLERANCE_MM and self.attitude_deg <= TOLERANCE_DEG


def home_commands(
    here: np.ndarray,
    home: np.ndarray,
    calibration: Calibration,
    props: Sequence[PropSpec | None],
) -> tuple[int, ...]:
    """The six commands that steer from `here` toward `home` (4x4 world poses): a body twist
    proportional to the way home, scaled to a steady pace, mixed to the pairs and passed
    through each prop's inverse curve where it is known (None: taken as ideal)."""
    twist = GAIN * se3.log(np.linalg.inv(here) @ home)
    scale = max(
        float(np.abs(twist[:3]).max()) / MAX_RATE,
        float(np.abs(twist[3:]).max()) / MAX_SPEED,
        1.0,
    )
    speeds = np.asarray(calibration.speeds_from_twist(list(twist / scale)))
    commands = []
    for speed, spec in zip(speeds, props, strict=True):
        c = float(spec.command_for(np.array(speed))) if spec is not None else float(speed)
        commands.append(int(np.clip(round(c), -COMMAND_LIMIT, COMMAND_LIMIT)))
    return tuple(commands)


class Homing:
    """Measures the starting pose, and flies back to it through the command stream."""

    def __init__(self, link: VehicleLink, streamer: CommandStreamer) -> None:
        self.link = link
        self.streamer = streamer
        self.props: list[PropSpec | None] = [None] * N_PROPS  # filled in as identify measures
        self.home: np.ndarray | None = None
        self.flights: list[Homecoming] = []

    async def rates(self) -> None:
        await self.link.set_rates(STATUS_MS, POSE_MS)

    async def measure(self, samples: int = 1) -> np.ndarray:
        """The mean of the next `samples` POSEs stamped from now on (POSE must be on)."""
        poses = await self.link.next_poses(samples, timeout_s=2.0)
        return mean_pose(poses)

    async def note_home(self) -> None:
        """The pose to come back to: the mean of a few POSEs at rest."""
        await self.rates()
        self.home = await self.measure(HOME_SAMPLES)

    async def fly_home(self, settle_s: float) -> Homecoming:
        """Steer home on every POSE until within half the tolerance for HOLD_S, then hold the
        props at zero for `settle_s` (their delay and lag) and measure where it came to."""
        assert self.home is not None, "note_home first"
        home, link, clock = self.home, self.link, self.link.clock
        calibration = link.calibration
        start = clock.now()
        command: list[tuple[int, ...]] = [(0,) * N_PROPS]
        inside_since: list[float | None] = [None]

        def on_pose(msg: p.Message, vt: float) -> None:
            if not isinstance(msg, p.Pose):
                return
            here = pose_matrix(msg)
            mm, deg = errors(here, home)
            if mm <= TOLERANCE_MM / 2 and deg <= TOLERANCE_DEG / 2:
                command[0] = (0,) * N_PROPS
                if inside_since[0] is None:
                    inside_since[0] = msg.time_ms / 1000.0
            else:
                command[0] = home_commands(here, home, calibration, self.props)
                inside_since[0] = None

        await self.rates()
        link.add_listener(on_pose)
        try:
            with self.streamer.handed(lambda t: command[0], then=lambda t: (0,) * N_PROPS):
                while clock.now() - start < MAX_FLIGHT_S:
                    await clock.sleep(0.25)
                    if link.error is not None:
                        raise link.error
                    since = inside_since[0]
                    if since is not None and clock.now() - since >= HOLD_S:
                        break
            await clock.sleep(settle_s)
        finally:
            link.remove_listener(on_pose)
        mm, deg = errors(await self.measure(), home)
        flight = Homecoming(mm, deg, clock.now() - start)
        self.flights.append(flight)
        return flight
