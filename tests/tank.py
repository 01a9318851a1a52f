"""An in-process tank for Level 1 and Level 2: the emulator on a virtual clock, spoken to in
frames, with no link, no pty and no processes. `TankPilot` is Level 1's Pilot over it: it
measures from the POSE the vehicle sends, plans in this process, and flies a plan by
writing its MOTOR_CMD frames on their deadlines while the emulator's ticks run."""

from __future__ import annotations

from collections.abc import Callable

import numpy as np
from scipy.spatial.transform import Rotation

import protocol as p
from firmware_sim import Emulator, EmulatorConfig
from protocol.vehicle import Calibration
from station.planning.actuators import PropModel, VehiclePlan
from station.planning.authority import Authority, attitude_only
from station.planning.poses import mean_pose
from station.session.control.current import StillWaterCurrent
from station.session.control.health import HealthMonitor
from station.session.control.leg_planner import best_leg
from station.session.control.level1 import LegAsk

RATE_HZ = 50.0
ZERO = (0,) * 6


class Tank:
    """The vehicle, armed, streaming STATUS and POSE; `health` reads every STATUS. The
    station's side streams MOTOR_CMD at 50 Hz, as the station does, from `source` (the
    commands for a deadline); between flights, zeros (the watchdog is fed)."""

    def __init__(self, config: EmulatorConfig | None = None) -> None:
        self.emu = Emulator(config or EmulatorConfig(pendulum_tau_s=0.0))
        self.source: Callable[[float], tuple[int, ...]] = lambda t: ZERO
        self._deadline = 0.0
        self.decoder = p.MessageDecoder()
        self.seq = p.SeqCounter()
        self.health = HealthMonitor()
        self.poses: list[p.Pose] = []
        self.heard: list[p.Message] = []
        self.current: StillWaterCurrent | None = None  # fed every STATUS and POSE, if set
        self.send(p.SetRate(p.MsgType.STATUS, 50))
        self.send(p.SetRate(p.MsgType.POSE, 100))
        self.send(p.Arm(True))
        self.run_for(0.2)

    @property
    def now(self) -> float:
        return self.emu.time_s

    def next_deadline(self, after: float) -> float:
        return self._deadline + max(0, round((after - self._deadline) * RATE_HZ)) / RATE_HZ

    def send(self, message: p.Message) -> None:
        self.emu.receive(message.to_frame(self.seq.take()), at=self.now)

    def run_for(self, seconds: float) -> None:
        self.run_until(self.now + seconds)

    def run_until(self, t: float) -> None:
        """The vehicle's clock to t, a MOTOR_CMD written at each deadline on the way."""
        while self._deadline < t - 1e-9:
            self._step_to(self._deadline)
            self.send(p.MotorCmd(self.source(self._deadline)))
            self._deadline += 1 / RATE_HZ
        self._step_to(t)

    def _step_to(self, t: float) -> None:
        self.emu.run_until(t)
        for msg in self.decoder.feed(self.emu.take_output()):
            if isinstance(msg, p.Status):
                self.health.status(msg)
                if self.current is not None:
                    self.current.status(msg.time_ms / 1000.0, msg.prop_speeds)
            elif isinstance(msg, p.Pose):
                self.poses.append(msg)
                if self.current is not None:
                    self.current.pose(msg.time_ms / 1000.0, np.array(msg.position_m))
            if isinstance(msg, p.Message):
                self.heard.append(msg)

    def true_position(self) -> np.ndarray:
        return np.array(self.emu.body.position)

    def true_pose(self) -> np.ndarray:
        """The body's pose as a 4x4 world matrix, from the emulator's own state."""
        w, x, y, z = self.emu.body.attitude
        pose = np.eye(4)
        pose[:3, :3] = Rotation.from_quat([x, y, z, w]).as_matrix()
        pose[:3, 3] = self.emu.body.position
        return pose


class TankPilot:
    """Level 1's Pilot on a Tank: the station's side, with no link in between. The tank's
    STATUS and POSE feed `current` (the Aim's estimate), as the session's pilot feeds its
    own."""

    def __init__(
        self,
        tank: Tank,
        authority: Authority,
        props: PropModel,
        current: StillWaterCurrent | None = None,
    ) -> None:
        self.tank = tank
        tank.current = current
        self.authority = authority
        self.props = props
        self.said: list[str] = []
        self.targets: list[np.ndarray] = []
        self.legs: list[np.ndarray] = []  # each leg's goal
        self.flights: list[str] = []
        self.durations: list[float] = []  # each flight's t_f
        self.samples: list[int] = []  # POSEs averaged for each measurement

    def now(self) -> float:
        return self.tank.now

    def say(self, text: str, level: str = "info") -> None:
        self.said.append(text)

    def target(self, target: np.ndarray, intermediate: bool) -> None:
        self.targets.append(target)

    def leg_goal(self, goal: np.ndarray) -> None:
        self.legs.append(goal)

    def attitude_only(self) -> bool:
        return attitude_only(self.authority)

    async def measure(self, samples: int = 1) -> tuple[np.ndarray, float]:
        """The mean of the next `samples` POSEs, at their mean time (as LinkPilot's)."""
        seen = len(self.tank.poses)
        while len(self.tank.poses) < seen + samples:
            self.tank.run_for(0.01)
        poses = self.tank.poses[seen : seen + samples]
        self.samples.append(samples)
        return mean_pose(poses), sum(m.time_ms for m in poses) / 1000.0 / len(poses)

    async def plan(self, ask: LegAsk) -> VehiclePlan:
        return best_leg(ask.request(self.authority, self.props, RATE_HZ, Calibration(), True))

    async def hold_still(self, seconds: float) -> None:
        self.tank.run_for(seconds)

    async def fly(self, plan: VehiclePlan, what: str, start_at: float) -> bool:
        self.flights.append(what)
        self.durations.append(plan.script.t_f)
        tank, cmds = self.tank, plan.commands
        start = tank.next_deadline(max(start_at, tank.now + 2 / RATE_HZ))

        def source(t: float) -> tuple[int, ...]:
            k = round((t - start) * RATE_HZ)
            return tuple(int(v) for v in cmds[k]) if 0 <= k < len(cmds) else ZERO

        tank.source = source
        if tank.current is not None:
            tank.current.commanding(start, start + plan.script.t_f)
        tank.run_until(start + plan.script.t_f + self.props.settle_s + 2 / RATE_HZ)
        tank.source = lambda t: ZERO
        return True
