"""The emulated vehicle: docs/protocol.md's firmware loop on vehicle time, with no IO of its own.

Feed it the bytes the station sends (`receive`), advance it (`run_until` / `tick`), and
collect what it sends back (`take_output`). The pty server does exactly that in real time;
tests do it on a virtual clock.
"""

from __future__ import annotations

import math
import random
from collections import deque
from collections.abc import Callable
from dataclasses import dataclass, field
from typing import ClassVar, TextIO

import protocol as p
from protocol.vehicle import (
    DEFAULT_BAUD,
    DEFAULT_ROT_UNITS_PER_RAD_S,
    DEFAULT_TICK_HZ,
    DEFAULT_TRANS_UNITS_PER_M_S,
    DEFAULT_WATCHDOG_MS,
    N_PROPS,
    Calibration,
)

from .body import BodyModel, WaterBody
from .kinematics import RigidBody, pendulum_rate
from .line_noise import LineNoise
from .prop_profile import PropProfile
from .props import PropBank
from .referee import Referee
from .signed_session import Session, VehicleSigning
from .tracking import TrackingNoise
from .truth_log import TruthLog
from .uart import Uart

FIRMWARE_ID = "SCAMPSIM"
DEFAULT_STATUS_PERIOD_MS = 100
MAX_SECONDS = 3600.0  # the most a prop lag, delay or pendulum time constant may be


@dataclass(frozen=True, slots=True)
class EmulatorConfig:
    """Everything that makes one emulated vehicle; defaults look like the tank vehicle."""

    tick_hz: int = DEFAULT_TICK_HZ
    baud: int = DEFAULT_BAUD
    time_scale: int = 1
    watchdog_ms: int = DEFAULT_WATCHDOG_MS
    rot_units_per_rad_s: int = DEFAULT_ROT_UNITS_PER_RAD_S
    trans_units_per_m_s: int = DEFAULT_TRANS_UNITS_PER_M_S
    lag_s: float = 0.3
    delay_s: float = 0.1
    pendulum_tau_s: float = 4.0
    ber: float = 0.0
    drop: float = 0.0
    seed: int = 0
    # the tank's tracking system: each POSE off the truth by a normal error of this standard
    # deviation, per axis (0: exact)
    pose_noise_mm: float = 0.0
    pose_noise_deg: float = 0.0
    simulator: bool = True  # False: answer SIM_* with DENIED, like the real firmware
    lockstep: bool = False  # offer lockstep (docs/protocol.md): its pty server takes the grants
    # each prop as it responds (--prop-profile, --prop); None: every prop ideal, lag_s and
    # delay_s
    props: PropProfile | None = None
    # the vehicle as a body in water (--body; firmware_sim.body): its own dynamics, pendulum
    # and thrust instead of the paper's kinematics, pendulum_tau_s and calibration; None: the
    # kinematics, as the emulator always was
    body: BodyModel | None = None
    # signed sessions (--key, --key-id, --require-signed; docs/protocol.md): the key is never
    # shown (repr) nor written (the truth log's header leaves it out)
    key: bytes | None = field(default=None, repr=False)
    key_id: int = 1
    require_signed: bool = False

    def __post_init__(self) -> None:
        checks = [
            ("tick_hz", 1 <= self.tick_hz <= 1000, "1..1000"),
            ("baud", self.baud > 0, "positive"),
            ("time_scale", 1 <= self.time_scale <= 255, "1..255 (a u8 in HELLO_ACK)"),
            ("watchdog_ms", 1 <= self.watchdog_ms <= 0xFFFF, "1..65535"),
            ("lag_s", 0 <= self.lag_s <= MAX_SECONDS, f"0..{MAX_SECONDS:g} s"),
            ("delay_s", 0 <= self.delay_s <= MAX_SECONDS, f"0..{MAX_SECONDS:g} s"),
            (
                "pendulum_tau_s",
                0 <= self.pendulum_tau_s <= MAX_SECONDS,
                f"0 (off)..{MAX_SECONDS:g} s",
            ),
            ("ber", 0 <= self.ber < 1, "0 <= ber < 1"),
            ("drop", 0 <= self.drop < 1, "0 <= drop < 1"),
            ("pose_noise_mm", 0 <= self.pose_noise_mm < math.inf, "0 (exact) or more"),
            ("pose_noise_deg", 0 <= self.pose_noise_deg < math.inf, "0 (exact) or more"),
            ("lockstep", self.simulator or not self.lockstep, "off for a non-simulator"),
            (
                "lockstep",
                not (self.lockstep and self.require_signed),
                "off for a vehicle that requires signing (out-of-band frames are never "
                "signed: docs/protocol.md)",
            ),
            ("require_signed", self.key is not None or not self.require_signed, "with a key"),
            ("key", self.key is None or len(self.key) == p.KEY_BYTES, f"{p.KEY_BYTES} bytes"),
            ("key_id", 0 <= self.key_id <= 255, "0..255"),
        ]
        for name, ok, allowed in checks:
            if not ok:
                shown = "(a key)" if name == "key" else repr(getattr(self, name))
                raise ValueError(f"{name} = {shown}: must be {allowed}")

    def prop_profile(self) -> PropProfile:
        return self.props or PropProfile.uniform(self.lag_s, self.delay_s)

    @property
    def tick_s(self) -> float:
        return 1.0 / self.tick_hz

    def hello_ack(self) -> p.HelloAck:
        return p.HelloAck(
            tick_hz=self.tick_hz,
            rot_units_per_rad_s=self.rot_units_per_rad_s,
            trans_units_per_m_s=self.trans_units_per_m_s,
            watchdog_ms=self.watchdog_ms,
            time_scale=self.time_scale,
            flags=(p.HELLO_ACK_FLAG_SIMULATOR if self.simulator else 0)
            | (p.HELLO_ACK_FLAG_LOCKSTEP if self.lockstep else 0),
            firmware_id=FIRMWARE_ID,
        )


@dataclass(slots=True)
class Stream:
    period_ms: int
    next_due_ms: float


@dataclass(slots=True)
class _Counters:
    rx_bad_frames: int = 0
    watchdog_trips: int = 0
    ticks: int = 0
    frames_sent: int = 0
    frames_received: int = 0


class Emulator:
    """One vehicle: firmware state, UART, props, rigid body, referee and truth log."""

    def __init__(self, config: EmulatorConfig | None = None, truth_log: TextIO | None = None):
        self.config = cfg = config or EmulatorConfig()
        self._hello_ack = cfg.hello_ack()
        self.calibration = Calibration(cfg.rot_units_per_rad_s, cfg.trans_units_per_m_s)
        seeder = random.Random(cfg.seed)
        self.uplink_noise = LineNoise(cfg.ber, cfg.drop, random.Random(seeder.getrandbits(64)))
        self.downlink_noise = LineNoise(cfg.ber, cfg.drop, random.Random(seeder.getrandbits(64)))
        self.tracking = TrackingNoise(
            cfg.pose_noise_mm, cfg.pose_noise_deg, random.Random(seeder.getrandbits(64))
        )
        self.uart = Uart(cfg.baud)
        self.decoder = p.Decoder()
        self.seq = p.SeqCounter()
        self.props = PropBank(cfg.tick_s, cfg.prop_profile())
        self.body = WaterBody(cfg.body) if cfg.body is not None else RigidBody()
        self.referee = Referee(line_noise=self.uplink_noise.active)
        self.counters = _Counters()
        self.truth = TruthLog(truth_log, cfg) if truth_log is not None else None
        self.signing = (
            VehicleSigning(cfg.key, cfg.key_id, cfg.require_signed) if cfg.key is not None else None
        )
        self.tick_index = 0
        self._reported_crc_errors = 0
        # what the downlink noise did, frame by frame: (first byte, last byte + 1, index)
        self._in_flight: deque[tuple[int, int, int]] = deque()
        self._queued_bytes = 0
        self._sent_bytes = 0
        self.downlink_damaged: list[int] = []  # indices (0 = first frame sent) of frames hit
        self.hello_ack_frames: list[int] = []
        self._reset_vehicle()
        self.streams: dict[int, Stream] = {
            p.MsgType.STATUS: Stream(DEFAULT_STATUS_PERIOD_MS, DEFAULT_STATUS_PERIOD_MS),
            p.MsgType.POSE: Stream(0, 0.0),
        }

    # state -----------------------------------------------------------------
    def _reset_vehicle(self) -> None:
        self.mode = p.Mode.DISARMED
        self.commands: tuple[int, ...] = (0,) * N_PROPS
        self.last_cmd_seq = 0
        self.watchdog_flag = False
        self._last_feed_s = 0.0
        self.current: tuple[float, float, float] = (0.0, 0.0, 0.0)
        self.props.reset()
        self.body.reset()

    @property
    def time_s(self) -> float:
        """Vehicle time: the start of the next tick."""
        return self.tick_index * self.config.tick_s

    # the line ----------------------------------------------------------------
    def receive(self, data: bytes, at: float | None = None) -> None:
        """Bytes the station wrote at vehicle time `at` (through the line's noise); they reach
        the firmware as they cross the line. By default they were written just after the
        last tick ran (a station on the virtual clock writes between ticks)."""
        if at is None:
            at = self.time_s - self.config.tick_s
        data = self.uplink_noise.apply(data)
        lost = self.uart.arrive(data, at)
        if lost:
            self.referee.record(
                self.time_s, "uart_overrun", f"{lost} bytes lost: the station outran the line"
            )

    def next_output_due(self) -> float | None:
        """Vehicle time the next frame the vehicle sends is whole on the line, if any."""
        return self.uart.next_frame_out()

    def take_output(self, until: float | None = None) -> bytes:
        """Bytes that had left the vehicle's port by vehicle time `until` (by default, the
        start of the next tick) and were not taken before, through the line's noise."""
        out = self.uart.transmit(self.time_s if until is None else until)
        if not out:
            return out
        noisy, damaged = self.downlink_noise.apply_tracked(out)
        base = self._sent_bytes
        self._sent_bytes += len(out)
        flight = self._in_flight
        for pos in damaged:
            at = base + pos
            while flight and flight[0][1] <= at:
                flight.popleft()
            if (
                flight
                and flight[0][0] <= at
                and (not self.downlink_damaged or self.downlink_damaged[-1] != flight[0][2])
            ):
                self.downlink_damaged.append(flight[0][2])
        while flight and flight[0][1] <= self._sent_bytes:
            flight.popleft()
        return noisy

    def _send(self, message: p.Message, session: Session | None = None) -> None:
        # SEQ counts frames sent: one the full UART queue refuses does not take a number.
        # In a signed session every frame is signed (under `session` for HELLO_ACK_SIGNED)
        seq = self.seq.next_seq
        if session is not None:
            sender: p.SignedSender | None = session.sender
        else:
            sender = self.signing.sender if self.signing is not None else None
        if sender is None:
            wire = message.to_frame(seq)
        else:
            wire = sender.sign(seq, int(message.TYPE), message.pack())
        if not self.uart.queue_frame(wire, self.time_s):
            if sender is not None:
                sender.take_back()
        else:
            self.seq.take()
            index = self.counters.frames_sent
            self.counters.frames_sent += 1
            if self.downlink_noise.active:
                self._in_flight.append((self._queued_bytes, self._queued_bytes + len(wire), index))
            self._queued_bytes += len(wire)
            if isinstance(message, p.HelloAck):
                self.hello_ack_frames.append(index)

    def _ack(self, frame: p.Frame, result: p.Result) -> None:
        self._send(p.Ack(frame.seq, frame.type, result))

    # the firmware tick -------------------------------------------------------
    def run_until(self, t: float) -> None:
        """Run every tick that starts before vehicle time t."""
        tick_s = self.config.tick_s
        while self.tick_index * tick_s < t - 1e-12:
            self.tick()

    def advance(self, now: float, until: float) -> float:
        """Lockstep: run from vehicle time `now` towards `until`, and stop early at the moment
        a frame the vehicle sends is whole on the line, where the station must see it.
        Returns the time reached (the ticks before it have run; one at that very time has
        not)."""
        tick_s = self.config.tick_s
        while True:
            due = self.uart.next_frame_out()
            horizon = until if due is None or due > until else max(due, now)
            if self.tick_index * tick_s < horizon - 1e-12:
                self.tick()
                continue
            return horizon

    def tick(self) -> None:
        """One firmware tick: read the port, handle frames, watchdog, props, motion, streams."""
        cfg = self.config
        dt = cfg.tick_s
        now = self.time_s
        data = self.uart.drain(now)
        if data:
            signing = self.signing
            for frame in self.decoder.feed(data):
                if signing is not None:
                    taken = signing.incoming(frame)
                    if taken is None:  # an authentication failure: no answer, no effect
                        self.counters.rx_bad_frames += 1
                        continue
                    frame = taken
                self._handle(frame, now)
            self._note_crc_errors(now)
        if (
            self.mode is p.Mode.ARMED
            and (now - self._last_feed_s) * 1000.0 >= cfg.watchdog_ms - 1e-6
        ):
            self._trip_watchdog(now)
        mean_speeds = self.props.advance(self.commands)
        self._move(mean_speeds, dt)
        self._streams(now)
        if self.truth is not None:
            self.truth.write(self, now)
        self.tick_index += 1
        self.counters.ticks += 1

    def _move(self, speeds: list[float], dt: float) -> None:
        body = self.body
        if isinstance(body, WaterBody):
            body.step_props(speeds, dt, self.current)
            return
        twist = self.calibration.twist_from_speeds(speeds)
        wx, wy, wz = twist[0], twist[1], twist[2]
        tau = self.config.pendulum_tau_s
        if tau > 0.0:
            px, py, _ = pendulum_rate(self.body.world_up_in_body(), tau)
            wx += px
            wy += py
        body.step((wx, wy, wz), (twist[3], twist[4], twist[5]), dt, self.current)

    def _trip_watchdog(self, now: float) -> None:
        self.mode = p.Mode.FAILSAFE
        self.commands = (0,) * N_PROPS
        self.watchdog_flag = True
        self.counters.watchdog_trips += 1
        self.referee.record(
            now,
            "watchdog_trip",
            f"no MOTOR_CMD or HEARTBEAT for {self.config.watchdog_ms} ms while armed",
        )

    def _note_crc_errors(self, now: float) -> None:
        new = self.decoder.crc_errors - self._reported_crc_errors
        if new:
            self._reported_crc_errors = self.decoder.crc_errors
            self.referee.record(now, "bad_crc", f"{new} frame(s) with a bad CRC")

    def _streams(self, now: float) -> None:
        now_ms = now * 1000.0
        for type_, stream in self.streams.items():
            if stream.period_ms and now_ms >= stream.next_due_ms - 1e-6:
                # keep the schedule on its own grid, so the mean period is exact
                while stream.next_due_ms <= now_ms + 1e-6:
                    stream.next_due_ms += stream.period_ms
                self._send(self.status(now) if type_ == p.MsgType.STATUS else self.pose(now))

    def status(self, now: float) -> p.Status:
        speeds = tuple(max(-128, min(127, round(s))) for s in self.props.speeds)
        return p.Status(
            time_ms=round(now * 1000.0) & 0xFFFFFFFF,
            mode=self.mode,
            prop_ok=self.props.health_bits,
            last_cmd_seq=self.last_cmd_seq,
            prop_speeds=speeds,
            rx_crc_errors=self.decoder.crc_errors & 0xFFFF,
            rx_bad_frames=self.counters.rx_bad_frames & 0xFFFF,
            flags=p.STATUS_FLAG_WATCHDOG_TRIPPED if self.watchdog_flag else 0,
        )

    def pose(self, now: float) -> p.Pose:
        """What the tank's tracking system measures: the truth, off by its noise."""
        position, attitude = self.tracking.measure(self.body.position, self.body.attitude)
        return p.Pose.from_pose(round(now * 1000.0) & 0xFFFFFFFF, position, attitude)

    # message handling ----------------------------------------------------------
    def _handle(self, frame: p.Frame, now: float) -> None:
        self.counters.frames_received += 1
        type_ = frame.type
        self.referee.frame_seq(now, frame.seq, type_ == p.MsgType.HELLO)
        cls = p.MESSAGE_CLASSES.get(type_)
        if cls is None or frame.direction is p.Direction.VEHICLE_TO_STATION:
            self._bad_frame(
                frame, now, p.Result.UNKNOWN_TYPE, f"TYPE 0x{type_:02X} is not for the vehicle"
            )
            return
        if type_ >= 0xF0 and not self.config.simulator:
            self._ack(frame, p.Result.DENIED)
            return
        try:
            message = cls.unpack(frame.payload)
        except p.PayloadLengthError as err:
            self._bad_frame(frame, now, p.Result.BAD_LENGTH, str(err))
            return
        except p.FieldValueError as err:
            self.referee.record(now, "bad_value", str(err))
            self._ack(frame, p.Result.BAD_VALUE)
            return
        handler = self._HANDLERS[type_]
        handler(self, frame, message, now)

    def _bad_frame(self, frame: p.Frame, now: float, result: p.Result, why: str) -> None:
        self.counters.rx_bad_frames += 1
        self.referee.record(now, "bad_frame", why)
        self._ack(frame, result)

    def _on_hello(self, frame: p.Frame, message: p.Message, now: float) -> None:
        signing = self.signing
        if signing is not None and signing.require_signed:
            self._ack(frame, p.Result.DENIED)  # only a signed session commands it
            return
        self._send(self._hello_ack)

    def _on_hello_signed(self, frame: p.Frame, message: p.Message, now: float) -> None:
        """A handshake: a vehicle that holds the key answers HELLO_ACK_SIGNED under the new
        session; one that does not, ACK DENIED."""
        assert isinstance(message, p.HelloSigned)
        signing = self.signing
        if message.protocol_version != p.PROTOCOL_VERSION:
            self._ack(frame, p.Result.BAD_VALUE)
            return
        if signing is None or not signing.holds(message.key_id):
            self._ack(frame, p.Result.DENIED)
            return
        session, nonce = signing.open(message.nonce)
        self._send(p.HelloAckSigned(self._hello_ack, nonce), session)

    def _on_arm(self, frame: p.Frame, message: p.Message, now: float) -> None:
        assert isinstance(message, p.Arm)
        if message.arm:
            self.mode = p.Mode.ARMED
            self.watchdog_flag = False
            self._last_feed_s = now
        else:
            self.mode = p.Mode.DISARMED
            self.commands = (0,) * N_PROPS
        self._ack(frame, p.Result.OK)

    def _on_motor_cmd(self, frame: p.Frame, message: p.Message, now: float) -> None:
        assert isinstance(message, p.MotorCmd)
        if self.mode is not p.Mode.ARMED:
            self.referee.record(now, "motor_cmd_not_armed", f"MOTOR_CMD in mode {self.mode.name}")
            self._ack(frame, p.Result.NOT_ARMED)
            return
        self.commands = message.commands
        self.last_cmd_seq = frame.seq
        self._last_feed_s = now

    def _on_heartbeat(self, frame: p.Frame, message: p.Message, now: float) -> None:
        if self.mode is p.Mode.ARMED:
            self._last_feed_s = now

    def _on_set_rate(self, frame: p.Frame, message: p.Message, now: float) -> None:
        assert isinstance(message, p.SetRate)
        period = message.period_ms
        if period and period < 1000.0 / self.config.tick_hz - 1e-9:
            self._ack(frame, p.Result.BAD_VALUE)
            return
        self.streams[message.stream] = Stream(period, now * 1000.0 + period)
        self._ack(frame, p.Result.OK)

    def _on_sim_fault(self, frame: p.Frame, message: p.Message, now: float) -> None:
        assert isinstance(message, p.SimFault)
        self.props.set_fault(message.prop, message.kind, message.value)
        self._ack(frame, p.Result.OK)

    def _on_sim_reset(self, frame: p.Frame, message: p.Message, now: float) -> None:
        self._reset_vehicle()
        self._ack(frame, p.Result.OK)

    def _on_out_of_band(self, frame: p.Frame, message: p.Message, now: float) -> None:
        # lockstep's frames are taken off the line by the pty server of a vehicle that offers
        # it; one that reaches the firmware was sent to a vehicle whose HELLO_ACK did not
        self.referee.record(
            now, "lockstep_not_offered", f"{p.MsgType(frame.type).name} to a vehicle without it"
        )
        self._ack(frame, p.Result.DENIED)

    def _on_sim_current(self, frame: p.Frame, message: p.Message, now: float) -> None:
        assert isinstance(message, p.SimCurrent)
        cx, cy, cz = message.current_mm_s
        self.current = (cx / 1000.0, cy / 1000.0, cz / 1000.0)
        self._ack(frame, p.Result.OK)

    _HANDLERS: ClassVar[dict[int, Callable[[Emulator, p.Frame, p.Message, float], None]]] = {
        p.MsgType.HELLO: _on_hello,
        p.MsgType.HELLO_SIGNED: _on_hello_signed,
        p.MsgType.ARM: _on_arm,
        p.MsgType.MOTOR_CMD: _on_motor_cmd,
        p.MsgType.HEARTBEAT: _on_heartbeat,
        p.MsgType.SET_RATE: _on_set_rate,
        p.MsgType.SIM_FAULT: _on_sim_fault,
        p.MsgType.SIM_RESET: _on_sim_reset,
        p.MsgType.SIM_CURRENT: _on_sim_current,
        p.MsgType.SIM_LOCKSTEP: _on_out_of_band,
        p.MsgType.SIM_STEP: _on_out_of_band,
    }

    # reporting -----------------------------------------------------------------
    def summary(self) -> dict[str, object]:
        return {
            "vehicle_time_s": round(self.time_s, 3),
            "ticks": self.counters.ticks,
            "frames_received": self.counters.frames_received,
            "frames_sent": self.counters.frames_sent,
            "rx_crc_errors": self.decoder.crc_errors,
            "rx_dropped_bytes": self.decoder.dropped,
            "rx_bad_frames": self.counters.rx_bad_frames,
            "rx_auth_failures": self.signing.auth_failures if self.signing else 0,
            "uart_overruns": self.uart.overruns,
            "tx_frames_dropped": self.uart.tx_frames_dropped,
            "watchdog_trips": self.counters.watchdog_trips,
            "uplink_noise": {
                "bits_flipped": self.uplink_noise.bits_flipped,
                "bytes_dropped": self.uplink_noise.bytes_dropped,
            },
            "downlink_noise": {
                "bits_flipped": self.downlink_noise.bits_flipped,
                "bytes_dropped": self.downlink_noise.bytes_dropped,
            },
            "downlink_frames_damaged": len(self.downlink_damaged),
            "downlink_damaged_frames": self.downlink_damaged[:100000],
            "hello_ack_frames": self.hello_ack_frames[:1000],
            "rx_lost_by_seq": self.decoder.lost,
            "violations": dict(self.referee.counts),
            "strict_failures": self.referee.strict_failures,
            "seed": self.config.seed,
        }
