"""The conformance checks: each drives the vehicle through one rule of docs/protocol.md and
says what it saw.

They rely on the spec alone (no knowledge of our emulator). Durations are measured on the
vehicle's own clock (STATUS and POSE time_ms); wall-clock waits only bound how long we
listen, and are divided by the vehicle's time_scale.
"""

from __future__ import annotations

import itertools
import statistics
from collections.abc import Callable
from dataclasses import dataclass

from protocol.framing import OVERHEAD, encode
from protocol.messages import (
    HELLO_ACK_FLAG_SIMULATOR,
    PROTOCOL_VERSION,
    Ack,
    Arm,
    FaultKind,
    Heartbeat,
    HelloAck,
    Message,
    Mode,
    MotorCmd,
    MsgType,
    Pose,
    Result,
    SetRate,
    SimCurrent,
    SimFault,
    SimReset,
    Status,
)
from protocol.vehicle import DEFAULT_BAUD, N_PROPS

from .link import ConformanceLink

DEFAULT_STATUS_PERIOD_MS = 100
STATUS_FRAME = OVERHEAD + 18
POSE_FRAME = OVERHEAD + 24
WALL_SLACK_S = 0.3  # operating-system latency we allow on top of the line's own timing


@dataclass(frozen=True, slots=True)
class CheckResult:
    name: str
    passed: bool
    observed: str
    expected: str = ""

    def line(self) -> str:
        verdict = "PASS" if self.passed else "FAIL"
        tail = f" (expected {self.expected})" if self.expected and not self.passed else ""
        return f"{verdict} {self.name}: {self.observed}{tail}"


class Suite:
    """Shared state of one conformance run against one vehicle."""

    def __init__(self, link: ConformanceLink) -> None:
        self.link = link
        self.info: HelloAck | None = None
        self.results: list[CheckResult] = []

    # timing -------------------------------------------------------------------
    @property
    def scale(self) -> int:
        return self.info.time_scale if self.info else 1

    @property
    def tick_ms(self) -> float:
        return 1000.0 / self.info.tick_hz if self.info and self.info.tick_hz else 20.0

    def line_ms(self, n_bytes: int) -> float:
        """Vehicle milliseconds the line takes to carry n_bytes."""
        return 1000.0 * n_bytes / self.link.line_rate

    def wall(self, vehicle_ms: float) -> float:
        """Wall seconds to listen for something that takes vehicle_ms on the vehicle."""
        return vehicle_ms / 1000.0 / self.scale + WALL_SLACK_S

    @property
    def answer_ms(self) -> float:
        """Vehicle time within which an answer must come: frames each way, queued streams, ticks."""
        return self.line_ms(2 * POSE_FRAME + 2 * STATUS_FRAME) + 3 * self.tick_ms

    # helpers --------------------------------------------------------------------
    def add(self, name: str, passed: bool, observed: str, expected: str = "") -> bool:
        self.results.append(CheckResult(name, passed, observed, expected))
        return passed

    def request(self, message: Message | tuple[int, bytes]) -> tuple[int, Ack | None]:
        """Send a frame that must be answered by ACK; return its SEQ and the ACK (or None)."""
        mark = len(self.link.inbox)
        if isinstance(message, tuple):
            seq = self.link.send_raw(*message)
            type_ = message[0]
        else:
            seq = self.link.send(message)
            type_ = int(message.TYPE)
        return seq, self.link.ack_for(seq, type_, self.wall(self.answer_ms), mark)

    def expect_result(self, name: str, message: Message | tuple[int, bytes], want: Result) -> bool:
        seq, ack = self.request(message)
        if ack is None:
            return self.add(name, False, f"no ACK for SEQ {seq}", f"ACK {want.name}")
        return self.add(
            name, ack.result is want, f"ACK {ack.result.name} for SEQ {seq}", f"ACK {want.name}"
        )

    def next_status(self, wait_ms: float | None = None) -> Status | None:
        """The first STATUS the vehicle sends after now (so it reflects what we did before)."""
        mark = len(self.link.inbox)
        ms = wait_ms if wait_ms is not None else 3 * DEFAULT_STATUS_PERIOD_MS + self.answer_ms
        r = self.link.wait_for(Status, self.wall(ms), mark)
        return None if r is None else r.message  # type: ignore[return-value]

    def wait_cmd_seq(self, seq: int, since: int) -> Status | None:
        """The first STATUS since `since` whose last_cmd_seq shows MOTOR_CMD `seq` applied."""
        return self.link.wait_status(
            self.wall(3 * DEFAULT_STATUS_PERIOD_MS + self.answer_ms),
            since,
            lambda st: st.last_cmd_seq == seq,
        )

    def status_after(self, message: Message) -> tuple[Ack | None, Status | None]:
        """Send, wait for its ACK, then the first STATUS after the ACK."""
        _, ack = self.request(message)
        if ack is None:
            return None, None
        return ack, self.next_status()

    def keep_alive(self, vehicle_ms: float, period_ms: float | None = None) -> None:
        """Send HEARTBEAT every quarter watchdog for vehicle_ms."""
        assert self.info is not None
        period = period_ms or self.info.watchdog_ms / 4
        elapsed = 0.0
        while elapsed < vehicle_ms:
            self.link.send(Heartbeat())
            self.link.poll(period / 1000.0 / self.scale)
            elapsed += period

    def disarm(self) -> None:
        self.request(Arm(False))


# the checks -------------------------------------------------------------------


def check_hello(s: Suite) -> None:
    info = s.link.hello(s.wall(s.answer_ms + 1000))
    if info is None:
        s.add("hello", False, "no HELLO_ACK", "HELLO_ACK")
        return
    s.info = info
    s.link.time_scale = info.time_scale
    s.add("hello", True, f"HELLO_ACK from {info.firmware_id!r}")
    s.add(
        "hello.protocol_version",
        info.protocol_version == PROTOCOL_VERSION,
        str(info.protocol_version),
        str(PROTOCOL_VERSION),
    )
    s.add("hello.n_props", info.n_props == N_PROPS, str(info.n_props), str(N_PROPS))
    s.add("hello.tick_hz", info.tick_hz > 0, f"{info.tick_hz} Hz", "> 0")
    s.add(
        "hello.calibration",
        info.rot_units_per_rad_s > 0 and info.trans_units_per_m_s > 0,
        f"{info.rot_units_per_rad_s} units per rad/s, {info.trans_units_per_m_s} per m/s",
        "both > 0",
    )
    s.add("hello.watchdog_ms", info.watchdog_ms > 0, f"{info.watchdog_ms} ms", "> 0")
    s.add("hello.time_scale", info.time_scale >= 1, str(info.time_scale), ">= 1")
    s.add(
        "hello.firmware_id",
        info.firmware_id.isprintable(),
        repr(info.firmware_id),
        "printable ASCII, zero padded",
    )


def check_status_period(s: Suite) -> None:
    mark = len(s.link.inbox)
    s.link.poll(s.wall(12 * DEFAULT_STATUS_PERIOD_MS))
    _period_check(s, "status.default_period", s.link.statuses(mark), DEFAULT_STATUS_PERIOD_MS)


def _period_check(s: Suite, name: str, msgs: list[Status] | list[Pose], period_ms: float) -> None:
    times = [m.time_ms for m in msgs]
    if len(times) < 4:
        s.add(name, False, f"{len(times)} frames", f"a stream every {period_ms:g} ms")
        return
    deltas = [b - a for a, b in itertools.pairwise(times)]
    mean = statistics.fmean(deltas)
    tol = s.tick_ms
    ok = abs(mean - period_ms) <= tol / 2 and all(abs(d - period_ms) <= tol + 1 for d in deltas)
    s.add(
        name,
        ok,
        f"mean {mean:.1f} ms, range {min(deltas)}..{max(deltas)} ms over "
        f"{len(deltas)} intervals (vehicle time)",
        f"{period_ms:g} ms, each within one tick ({tol:g} ms)",
    )


def check_time_monotonic(s: Suite) -> None:
    times = [m.time_ms for m in s.link.statuses()]
    ok = len(times) > 1 and all(b > a for a, b in itertools.pairwise(times))
    s.add(
        "status.time_ms_increases",
        ok,
        f"{len(times)} STATUS, first {times[:1]}, last {times[-1:]}",
        "strictly increasing",
    )


def check_motor_cmd_not_armed(s: Suite) -> None:
    s.disarm()
    s.expect_result("motor_cmd.not_armed", MotorCmd((0,) * N_PROPS), Result.NOT_ARMED)


def check_arm(s: Suite) -> None:
    ack, status = s.status_after(Arm(True))
    if ack is None or status is None:
        s.add("arm", False, "no ACK" if ack is None else "no STATUS after ACK", "ACK OK, ARMED")
        return
    s.add(
        "arm",
        ack.result is Result.OK and status.mode is Mode.ARMED,
        f"ACK {ack.result.name}, STATUS mode {status.mode.name}",
        "ACK OK, mode ARMED",
    )
    s.keep_alive(100)
    mark = len(s.link.inbox)
    seq = s.link.send(MotorCmd((0,) * N_PROPS))
    got = s.wait_cmd_seq(seq, mark)
    acks = [r for r in s.link.inbox[mark:] if isinstance(r.message, Ack) and r.message.seq == seq]
    s.add(
        "motor_cmd.armed",
        got is not None and not acks,
        f"STATUS last_cmd_seq {'= ' + str(seq) if got else 'never ' + str(seq)}, {len(acks)} ACK",
        f"last_cmd_seq {seq} and no answer",
    )
    # the last of several MOTOR_CMDs wins
    s.link.send(MotorCmd((0,) * N_PROPS))
    last = s.link.send(MotorCmd((0,) * N_PROPS))
    got = s.wait_cmd_seq(last, len(s.link.inbox))
    s.add(
        "motor_cmd.last_wins",
        got is not None,
        f"last_cmd_seq reached {last}" if got else f"last_cmd_seq never {last}",
        f"last_cmd_seq {last}",
    )
    s.disarm()  # not fed from here on: leave ARMED before the watchdog would trip


def check_bad_values(s: Suite) -> None:
    s.expect_result("arm.bad_value", (MsgType.ARM, b"\x02"), Result.BAD_VALUE)
    s.expect_result(
        "set_rate.bad_type", (MsgType.SET_RATE, bytes([0x81, 0, 100])), Result.BAD_VALUE
    )
    too_fast = int(s.tick_ms) - 1 if s.tick_ms >= 2 else 0
    if too_fast >= 1:
        s.expect_result(
            "set_rate.shorter_than_tick",
            (MsgType.SET_RATE, bytes([MsgType.POSE]) + too_fast.to_bytes(2, "big")),
            Result.BAD_VALUE,
        )
    else:
        s.add("set_rate.shorter_than_tick", True, "tick is 1 ms or less: no shorter period exists")


def check_bad_frames(s: Suite) -> None:
    before = s.next_status()
    s.expect_result("bad_length.motor_cmd", (MsgType.MOTOR_CMD, bytes(5)), Result.BAD_LENGTH)
    s.expect_result("bad_length.hello", (MsgType.HELLO, b""), Result.BAD_LENGTH)
    s.expect_result("unknown_type.0x7F", (0x7F, b""), Result.UNKNOWN_TYPE)
    s.expect_result("unknown_type.vehicle_type", (MsgType.STATUS, bytes(18)), Result.UNKNOWN_TYPE)
    after = s.next_status()
    if before is None or after is None:
        s.add("status.rx_bad_frames", False, "no STATUS", "+4")
        return
    delta = after.rx_bad_frames - before.rx_bad_frames
    s.add("status.rx_bad_frames", delta == 4, f"rose by {delta}", "+4")


def check_garbage_and_crc(s: Suite) -> None:
    before = s.next_status()
    mark = len(s.link.inbox)
    garbage = bytes((i * 37 + 11) & 0xFF for i in range(64)).replace(b"\xa5", b"\x00")
    s.link.write(garbage)
    bad = bytearray(encode(s.link.seq.take(), MsgType.HELLO, b"\x01"))
    bad[-1] ^= 0xFF
    s.link.write(bytes(bad))
    # the bytes take a while to cross the line and a STATUS may already be on its way:
    # wait for the counter to move (or the time it may take), then judge by how much
    wait = s.wall(3 * DEFAULT_STATUS_PERIOD_MS + s.answer_ms + s.line_ms(80))
    after = None
    if before is not None:
        base = before.rx_crc_errors
        after = s.link.wait_status(wait, mark, lambda st: st.rx_crc_errors != base)
        after = after or next(reversed(s.link.statuses(mark)), None)
    answers = [r.message for r in s.link.inbox[mark:] if not isinstance(r.message, (Status, Pose))]
    s.add(
        "garbage_and_bad_crc.no_answer",
        not answers,
        f"{len(answers)} answers" + (f": {answers[0]!r}" if answers else ""),
        "no answer",
    )
    if before is None or after is None:
        s.add("status.rx_crc_errors", False, "no STATUS", "+1")
        return
    delta = after.rx_crc_errors - before.rx_crc_errors
    s.add("status.rx_crc_errors", delta == 1, f"rose by {delta}", "+1 (the broken frame)")
    info = s.link.hello(s.wall(s.answer_ms))
    s.add(
        "survives_garbage",
        info is not None,
        "answers HELLO after" if info else "silent",
        "still answers",
    )


def check_rates(s: Suite) -> None:
    pose_ms = max(50, int(s.tick_ms + 0.999))
    s.expect_result("set_rate.pose_ok", SetRate(MsgType.POSE, pose_ms), Result.OK)
    mark = len(s.link.inbox)  # measure only what the vehicle sent after its ACK
    s.link.poll(s.wall(14 * pose_ms))
    poses = s.link.poses(mark)[1:]  # a vehicle may still send one on its old schedule
    _period_check(s, "pose.period", poses, pose_ms)
    norms = [sum((c / 16384) ** 2 for c in p.quaternion) ** 0.5 for p in poses]
    s.add(
        "pose.unit_quaternion",
        bool(norms) and all(abs(n - 1) < 1e-3 for n in norms),
        f"|q| in {min(norms, default=0):.5f}..{max(norms, default=0):.5f}",
        "1 within 1e-3",
    )
    s.expect_result("set_rate.pose_off", SetRate(MsgType.POSE, 0), Result.OK)
    s.link.poll(s.wall(s.answer_ms))
    mark = len(s.link.inbox)
    s.link.poll(s.wall(4 * pose_ms + 2 * DEFAULT_STATUS_PERIOD_MS))
    n = len(s.link.poses(mark))
    s.add("pose.off", n == 0, f"{n} POSE after period 0", "none")
    s.expect_result("set_rate.status_200", SetRate(MsgType.STATUS, 200), Result.OK)
    mark = len(s.link.inbox)
    s.link.poll(s.wall(10 * 200))
    _period_check(s, "status.period_200", s.link.statuses(mark)[1:], 200)
    s.expect_result(
        "set_rate.status_restore", SetRate(MsgType.STATUS, DEFAULT_STATUS_PERIOD_MS), Result.OK
    )


def check_disarm(s: Suite) -> None:
    s.request(Arm(True))
    spin = (0, 0, 0, 0, 20, -20)  # a slow yaw in place
    seen_moving = False
    for _ in range(20):
        s.link.send(MotorCmd(spin))
        s.link.poll(s.wall(50) - WALL_SLACK_S)
        st = s.link.statuses()[-1:]
        if st and any(st[0].prop_speeds):
            seen_moving = True
            break
    ack, status = s.status_after(Arm(False))
    ok = (
        ack is not None
        and ack.result is Result.OK
        and status is not None
        and (status.mode is Mode.DISARMED)
    )
    s.add(
        "disarm",
        ok,
        f"ACK {ack.result.name if ack else None}, mode {status.mode.name if status else None}",
        "ACK OK, mode DISARMED",
    )
    # prop speeds follow the zeroed commands through the vehicle's lag: watch them reach zero
    mark = len(s.link.inbox)
    stopped = s.link.wait_for(Status, s.wall(5000), mark, lambda st: not any(st.prop_speeds))
    s.add(
        "disarm.zeroes_commands",
        seen_moving and stopped is not None,
        ("props spun, then reached zero" if stopped else "props never reached zero")
        if seen_moving
        else "props never spun while armed",
        "all prop speeds reach 0",
    )


def check_watchdog(s: Suite) -> None:
    assert s.info is not None
    w = s.info.watchdog_ms
    fast = max(50, int(s.tick_ms + 0.999))
    s.request(SetRate(MsgType.STATUS, fast))
    s.request(Arm(True))
    mark = len(s.link.inbox)
    s.keep_alive(2 * w)
    modes = {st.mode for st in s.link.statuses(mark)}
    s.add(
        "watchdog.heartbeat_feeds",
        modes == {Mode.ARMED},
        f"modes seen while fed: {sorted(m.name for m in modes)}",
        "ARMED only",
    )
    # the last feed: right after a STATUS stamped t0, so it reaches the vehicle just after t0
    st0 = s.next_status()
    s.link.send(Heartbeat())
    mark = len(s.link.inbox)
    fst = s.link.wait_status(s.wall(w + 1000), mark, lambda st: st.mode is Mode.FAILSAFE)
    if st0 is None or fst is None:
        s.add("watchdog.trips", False, "never FAILSAFE", f"FAILSAFE {w} ms after the last feed")
        s.request(SetRate(MsgType.STATUS, DEFAULT_STATUS_PERIOD_MS))
        return
    armed_times = [
        st.time_ms
        for st in s.link.statuses(mark)
        if st.mode is Mode.ARMED and st.time_ms < fst.time_ms
    ]
    t_fail = fst.time_ms - st0.time_ms
    t_armed = max(armed_times, default=st0.time_ms) - st0.time_ms
    transit = s.line_ms(STATUS_FRAME + OVERHEAD) + s.tick_ms + 1000 * WALL_SLACK_S * s.scale / 3
    ok = t_fail >= w - s.tick_ms and t_armed < w + transit + s.tick_ms
    s.add(
        "watchdog.trips",
        ok,
        f"tripped between {t_armed} and {t_fail} ms after the last feed (vehicle time)",
        f"{w} ms, tolerance -{s.tick_ms:g} ms / +{transit + s.tick_ms:.0f} ms "
        "(one tick; line transit of the last feed and OS latency)",
    )
    s.add(
        "watchdog.flag_and_zero",
        fst.watchdog_tripped,
        f"flags bit 0 {'set' if fst.watchdog_tripped else 'clear'}",
        "set in FAILSAFE",
    )
    s.expect_result("watchdog.motor_cmd_in_failsafe", MotorCmd((0,) * N_PROPS), Result.NOT_ARMED)
    s.link.poll(s.wall(2 * fast))
    still = s.next_status()
    s.add(
        "watchdog.stays_failsafe",
        still is not None and still.mode is Mode.FAILSAFE,
        f"mode {still.mode.name if still else None} after HEARTBEAT/MOTOR_CMD",
        "FAILSAFE",
    )
    ack, status = s.status_after(Arm(True))
    s.add(
        "watchdog.arm_recovers",
        ack is not None
        and status is not None
        and status.mode is Mode.ARMED
        and not status.watchdog_tripped,
        f"mode {status.mode.name if status else None}, flag "
        f"{status.watchdog_tripped if status else None}",
        "ARMED, flag clear",
    )
    s.disarm()
    s.request(SetRate(MsgType.STATUS, DEFAULT_STATUS_PERIOD_MS))


def check_sim_control(s: Suite) -> None:
    assert s.info is not None
    if not s.info.flags & HELLO_ACK_FLAG_SIMULATOR:
        s.expect_result("sim.fault_denied", SimFault(5, FaultKind.DEAD, 0), Result.DENIED)
        s.expect_result("sim.reset_denied", SimReset(), Result.DENIED)
        s.expect_result("sim.current_denied", SimCurrent((0, 0, 0)), Result.DENIED)
        return
    s.expect_result("sim.fault_bad_prop", (MsgType.SIM_FAULT, bytes([7, 1, 0])), Result.BAD_VALUE)
    s.expect_result("sim.fault_bad_kind", (MsgType.SIM_FAULT, bytes([1, 4, 0])), Result.BAD_VALUE)
    s.expect_result(
        "sim.fault_weak_over_100", (MsgType.SIM_FAULT, bytes([1, 3, 101])), Result.BAD_VALUE
    )
    ack, status = s.status_after(SimFault(5, FaultKind.DEAD, 0))
    s.add(
        "sim.fault_dead_clears_health",
        ack is not None
        and ack.result is Result.OK
        and status is not None
        and not status.prop_ok & 0x10,
        f"prop_ok {status.prop_ok:06b}" if status else "no STATUS",
        "bit 4 (prop 5) clear",
    )
    ack, status = s.status_after(SimFault(5, FaultKind.RECOVER, 0))
    s.add(
        "sim.fault_recover",
        ack is not None and status is not None and bool(status.prop_ok & 0x10),
        f"prop_ok {status.prop_ok:06b}" if status else "no STATUS",
        "bit 4 set again",
    )
    s.expect_result("sim.current", SimCurrent((0, 0, 0)), Result.OK)
    s.request(Arm(True))
    ack, status = s.status_after(SimReset())
    s.add(
        "sim.reset",
        ack is not None
        and ack.result is Result.OK
        and status is not None
        and status.mode is Mode.DISARMED,
        f"ACK {ack.result.name if ack else None}, mode {status.mode.name if status else None}",
        "ACK OK, DISARMED",
    )


def check_vehicle_seq(s: Suite) -> None:
    lost = s.link.decoder.lost
    s.add(
        "vehicle.seq_advances_by_one",
        lost == 0 and not s.link.undecodable,
        f"{lost} frames missing by SEQ, {len(s.link.undecodable)} undecodable, "
        f"{s.link.decoder.crc_errors} CRC errors over {len(s.link.inbox)} frames",
        "0 missing on a clean link",
    )


CHECKS: list[Callable[[Suite], None]] = [
    check_hello,
    check_status_period,
    check_motor_cmd_not_armed,
    check_arm,
    check_bad_values,
    check_bad_frames,
    check_garbage_and_crc,
    check_rates,
    check_disarm,
    check_watchdog,
    check_sim_control,
    check_time_monotonic,
    check_vehicle_seq,
]


def run_suite(
    port: str, baud: int = DEFAULT_BAUD, report: Callable[[CheckResult], None] | None = None
) -> list[CheckResult]:
    """Run every check against the vehicle on `port`; `report` sees each result as it comes."""
    return run_checks(ConformanceLink(port, baud), CHECKS, report)


def run_checks(
    link: ConformanceLink,
    checks: list[Callable[[Suite], None]],
    report: Callable[[CheckResult], None] | None = None,
    may_disarm: Callable[[Suite], bool] = lambda s: s.info is not None,
) -> list[CheckResult]:
    """Each check in turn on `link`, each result to `report` as it comes; stop once there is
    no HELLO_ACK (nothing else can be judged); disarm at the end where `may_disarm`."""
    suite = Suite(link)
    reported = 0
    try:
        for check in checks:
            check(suite)
            if report is not None:
                for result in suite.results[reported:]:
                    report(result)
            reported = len(suite.results)
            if suite.info is None:
                break
    finally:
        try:
            if may_disarm(suite):
                suite.disarm()
        finally:
            link.close()
    return suite.results
