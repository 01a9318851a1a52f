"""The emulated vehicle on its virtual clock: physics, timing, faults, referee, reproducibility."""

import io
import json
import math

import pytest

import protocol as p
from firmware_sim import Emulator, EmulatorConfig
from tests.emulator_helpers import VirtualStation

IDEAL = {"lag_s": 0.0, "delay_s": 0.0, "pendulum_tau_s": 0.0}


def test_yaw_rate_follows_the_calibration() -> None:
    # (s_a - s_b) / (2 * 163) rad/s: opposed commands of +82/-81 on the yaw pair give 0.5 rad/s;
    # ±163 per prop (1.00 rad/s) is beyond what an i8 command can carry.
    st = VirtualStation(**IDEAL)
    st.arm()
    yaw0 = st.emu.body.yaw()
    st.stream((0, 0, 0, 0, 82, -81), 1.0)
    assert st.emu.body.yaw() - yaw0 == pytest.approx(0.5, abs=1e-9)
    st.stream((0, 0, 0, 0, 127, -127), 1.0)
    assert st.emu.body.yaw() - yaw0 == pytest.approx(0.5 + 254 / 326, abs=1e-9)


def test_163_units_each_way_on_the_yaw_pair_give_1_rad_s_once_settled() -> None:
    """The issue's check, read with SPEC's mixing: a differential command of 163 units on the
    yaw pair (+163 and -163, s_a - s_b = 326) gives 1.00 rad/s once the props have settled
    through the default delay and lag. An i8 MOTOR_CMD cannot carry 163, so the command is
    put in the firmware's own register; HEARTBEAT keeps the watchdog fed."""
    st = VirtualStation(pendulum_tau_s=0.0)  # default lag 0.3 s and delay 0.1 s
    st.arm()
    st.emu.commands = (0, 0, 0, 0, 163, -163)

    def hold(seconds: float) -> None:
        for _ in range(round(seconds * 50)):
            st.send(p.Heartbeat())
            st.emu.run_until(st.emu.time_s + 0.02)

    hold(0.1 + 8 * 0.3)  # the delay, then eight lag time constants
    yaw0 = st.emu.body.yaw()
    hold(0.5)
    assert st.emu.mode is p.Mode.ARMED
    assert (st.emu.body.yaw() - yaw0) / 0.5 == pytest.approx(1.00, abs=1e-3)


def test_surge_follows_the_calibration_and_stays_on_the_group() -> None:
    st = VirtualStation(**IDEAL)
    st.arm()
    st.stream((0, 0, 100, 100, 0, 0), 2.0)  # pair 2 together: along b1 at 100/500 m/s
    assert st.emu.body.position == pytest.approx((0.4, 0.0, 0.0), abs=1e-12)
    st.stream((30, -30, 40, 40, -50, 60), 20.0)
    q = st.emu.body.attitude
    assert sum(c * c for c in q) == pytest.approx(1.0, abs=1e-14)


def _step_response(lag: float, delay: float) -> list[float]:
    st = VirtualStation(lag_s=lag, delay_s=delay, pendulum_tau_s=0.0)
    st.arm()
    speeds = []
    for _ in range(100):
        st.send(p.MotorCmd((100, 0, 0, 0, 0, 0)))
        st.emu.run_until(st.emu.time_s + 0.02)
        speeds.append(st.emu.props.speeds[0])
    return speeds


def test_step_response_shows_the_delay_and_the_lag() -> None:
    lag, delay = 0.3, 0.1
    speeds = _step_response(lag, delay)
    # tick k (0-based) ends at 0.02 (k+1); the command entered at tick 0 and waits 5 ticks
    assert speeds[4] == 0.0 and speeds[5] > 0.0
    for k in range(5, 100):
        t = 0.02 * (k + 1) - delay
        assert speeds[k] == pytest.approx(100 * (1 - math.exp(-t / lag)), rel=1e-9)
    ideal = _step_response(0.0, 0.0)
    assert ideal[0] == 100.0


def test_watchdog_fires_within_one_tick() -> None:
    st = VirtualStation(**IDEAL)
    st.send(p.Arm(True))
    st.run(0.02)  # the ARM is read in this tick: the watchdog starts at t = 0
    armed_at = 0.0
    for _ in range(100):
        st.run(0.02)
        if st.emu.mode is p.Mode.FAILSAFE:
            break
    tripped_at = st.emu.time_s - 0.02  # the tick that tripped
    assert st.emu.mode is p.Mode.FAILSAFE
    assert abs((tripped_at - armed_at) - 0.5) <= 0.02 + 1e-9
    assert st.emu.commands == (0,) * 6
    status = st.emu.status(st.emu.time_s)
    assert status.watchdog_tripped
    st.arm()
    assert st.emu.mode is p.Mode.ARMED and not st.emu.status(st.emu.time_s).watchdog_tripped


def test_heartbeat_feeds_the_watchdog() -> None:
    st = VirtualStation(**IDEAL)
    st.arm()
    for _ in range(20):
        st.send(p.Heartbeat())
        st.run(0.2)
    assert st.emu.mode is p.Mode.ARMED


def test_dead_and_stuck_change_health_and_motion() -> None:
    st = VirtualStation(**IDEAL)
    st.arm()
    st.send(p.SimFault(5, p.FaultKind.DEAD, 0))
    st.stream((0, 0, 0, 0, 100, -100), 1.0)
    status = st.emu.status(st.emu.time_s)
    assert status.prop_ok == 0b101111
    # only prop 6 (b, at -100) pushes: yaw +100/326 rad/s and sway -100/1000 m/s, for 1 s
    # less the one tick the UART needs to carry SIM_FAULT and the first MOTOR_CMD (23 bytes)
    rate = 100 / 326
    assert st.emu.body.yaw() == pytest.approx(rate * 0.98, abs=1e-9)
    assert st.emu.body.position[1] < 0
    st.send(p.SimFault(5, p.FaultKind.RECOVER, 0))
    st.send(p.SimFault(1, p.FaultKind.STUCK, 40))
    st.stream((0,) * 6, 0.5)
    status = st.emu.status(st.emu.time_s)
    assert status.prop_ok == 0b111110
    assert status.prop_speeds[0] == 40
    st.send(p.SimFault(2, p.FaultKind.WEAK, 50))
    st.stream((0, 80, 0, 0, 0, 0), 0.5)
    status = st.emu.status(st.emu.time_s)
    assert status.prop_ok == 0b111110  # WEAK is silent
    assert status.prop_speeds[1] == 40


def test_pendulum_rights_a_20_degree_roll() -> None:
    tau = 2.0
    st = VirtualStation(lag_s=0.0, delay_s=0.0, pendulum_tau_s=0.0)
    st.arm()
    # roll to 20 degrees with the roll pair: 0.5 rad/s for the right time
    rate = 163 / 326
    st.stream((82, -81, 0, 0, 0, 0), math.radians(20) / rate)
    st.send(p.Arm(False))
    st.run(0.02)

    def roll() -> float:
        g = st.emu.body.world_up_in_body()
        return math.degrees(math.acos(max(-1.0, min(1.0, g[2]))))

    assert roll() == pytest.approx(20.0, abs=0.6)
    emu = Emulator(EmulatorConfig(lag_s=0, delay_s=0, pendulum_tau_s=tau))
    emu.body.attitude = st.emu.body.attitude
    st.emu = emu
    start = roll()
    emu.run_until(tau)
    # tilt decays like tan(theta/2) e^{-t/tau}: after one tau, about 37% of the start
    expected = 2 * math.degrees(math.atan(math.tan(math.radians(start) / 2) * math.exp(-1)))
    assert roll() == pytest.approx(expected, rel=0.02)
    emu.run_until(10 * tau)
    assert roll() < 0.01


def test_water_current_drifts_the_vehicle_in_the_world_frame() -> None:
    st = VirtualStation(**IDEAL)
    st.send(p.SimCurrent((20, -10, 0)))
    st.run(10.0)
    assert st.emu.body.position == pytest.approx((0.2, -0.1, 0.0), abs=1e-9)
    st.send(p.SimReset())
    st.run(0.02)
    assert st.emu.body.position == (0.0, 0.0, 0.0) and st.emu.current == (0.0, 0.0, 0.0)


def test_a_frame_reaches_the_firmware_once_it_has_crossed_the_line() -> None:
    # 13 bytes at 960 B/s take 13.5 ms: written 14 ms before a tick, a MOTOR_CMD is whole
    # in time for it; written 10 ms before, only for the next one
    for before_tick, ticks_later in ((0.014, 0), (0.010, 1)):
        st = VirtualStation(**IDEAL)
        st.arm()
        t0 = st.emu.time_s  # the next tick
        st.emu.receive(st.seq.frame(p.MotorCmd((50,) * 6))[1], at=t0 - before_tick)
        seen = []
        for _ in range(3):
            st.emu.tick()
            seen.append(st.emu.commands[0])
        assert seen.index(50) == ticks_later


def test_a_frame_the_vehicle_sends_is_whole_at_the_station_its_length_later() -> None:
    emu = Emulator(EmulatorConfig(**IDEAL))  # STATUS every 100 ms
    emu.run_until(0.1)
    emu.take_output()
    emu.tick()  # the tick at 0.1 s queues a STATUS: 25 bytes, 26 ms on the line
    due = emu.next_output_due()
    assert due == pytest.approx(0.1 + 25 / 960)
    part = emu.take_output(0.12)
    assert len(part) == 19  # what the line carried in 20 ms
    assert p.Decoder().feed(part) == []
    (frame,) = p.Decoder().feed(part + emu.take_output(due))
    assert isinstance(p.decode(frame), p.Status)


def test_uart_paces_output_and_counts_overruns() -> None:
    st = VirtualStation(**IDEAL)
    st.send(p.SetRate(p.MsgType.POSE, 20))
    st.send(p.SetRate(p.MsgType.STATUS, 20))
    st.run(0.1)
    st.emu.take_output()
    start = st.emu.time_s
    out = b""
    while st.emu.time_s - start < 10.0:
        st.emu.run_until(st.emu.time_s + 0.02)
        out += st.emu.take_output()
    # asked for (31 + 25) * 50 = 2800 B/s; the line carries 960
    assert len(out) == pytest.approx(9600, abs=40)
    assert st.emu.uart.tx_frames_dropped > 0
    st.emu.receive(bytes(1000))  # far more than the 256-byte receive queue
    assert st.emu.uart.overruns == 1000 - 256
    assert st.emu.referee.counts["uart_overrun"] == 1


def test_line_noise_is_counted_and_survived() -> None:
    st = VirtualStation(ber=1e-3, drop=1e-3, seed=7, **IDEAL)
    st.arm()
    for _ in range(500):
        st.send(p.Heartbeat())
        st.run(0.02)
    emu = st.emu
    assert emu.uplink_noise.events > 0 and emu.decoder.crc_errors > 0
    assert st.decoder.crc_errors + st.decoder.lost > 0  # the station side sees it too
    assert emu.referee.strict_failures == emu.referee.counts["watchdog_trip"] + (
        emu.referee.counts["bad_frame"] + emu.referee.counts["bad_value"]
    )


def _truth(seed: int, ber: float) -> str:
    out = io.StringIO()
    emu = Emulator(EmulatorConfig(seed=seed, ber=ber), truth_log=out)
    seq = p.SeqCounter()
    emu.receive(seq.frame(p.Arm(True))[1])
    for k in range(300):
        emu.receive(seq.frame(p.MotorCmd((k % 50, -20, 30, 30, 0, 5)))[1])
        emu.run_until(emu.time_s + 0.02)
        emu.take_output()
    return out.getvalue()


def test_same_seed_same_truth_log() -> None:
    a, b = _truth(3, 1e-3), _truth(3, 1e-3)
    assert a == b
    assert a != _truth(4, 1e-3)
    header = json.loads(a.splitlines()[0])
    assert header["config"]["seed"] == 3
    tick = json.loads(a.splitlines()[10])
    assert set(tick) >= {"t", "p", "q", "speeds", "cmd", "mode", "prop_ok", "faults"}


def test_referee_counts_station_violations() -> None:
    st = VirtualStation(**IDEAL)
    st.send(p.MotorCmd((1,) * 6))  # not armed
    st.seq.take()  # skip a SEQ
    st.send(p.Heartbeat())
    bad = bytearray(p.Heartbeat().to_frame(st.seq.take()))
    bad[-1] ^= 1
    st.emu.receive(bytes(bad))
    st.emu.receive(p.encode(st.seq.take(), 0x10, bytes(3)))  # wrong LEN
    st.run(0.2)
    counts = st.emu.referee.counts
    assert counts["motor_cmd_not_armed"] == 1
    assert counts["seq_gap"] >= 1
    assert counts["bad_crc"] == 1
    assert counts["bad_frame"] == 1
    assert st.emu.referee.strict_failures == sum(counts.values())


def test_no_sim_control_denies_sim_messages() -> None:
    st = VirtualStation(simulator=False, **IDEAL)
    st.send(p.SimReset())
    st.send(p.SimFault(1, p.FaultKind.DEAD, 0))
    acks = [m for m in st.run(0.1) if isinstance(m, p.Ack)]
    assert [a.result for a in acks] == [p.Result.DENIED, p.Result.DENIED]
    assert st.emu.props.health_bits == 0b111111


def test_bad_config_is_one_clear_error() -> None:
    with pytest.raises(ValueError, match="time_scale"):
        EmulatorConfig(time_scale=0)


def test_a_frame_the_full_uart_refuses_takes_no_seq_and_damage_is_counted_per_frame() -> None:
    emu = Emulator(EmulatorConfig(ber=2e-4, drop=2e-4, seed=3, lag_s=0, delay_s=0))
    seq = p.SeqCounter()
    receiver = p.Decoder()
    emu.receive(seq.frame(p.SetRate(p.MsgType.POSE, 40))[1])  # more than the line carries
    for _ in range(5000):
        emu.run_until(emu.time_s + 0.02)
        receiver.feed(emu.take_output())
    assert emu.uart.tx_frames_dropped > 0
    # every frame the receiver misses by SEQ is one the line damaged, and no other
    assert receiver.lost == len(emu.downlink_damaged) > 0


def _poses(**config: object) -> list[p.Pose]:
    st = VirtualStation(**config)
    st.send(p.SetRate(p.MsgType.POSE, 50))  # as often as the line carries it, with STATUS
    st.run(80.0)  # a still vehicle: 1,600 POSEs
    return [m for m in st.received if isinstance(m, p.Pose)]


def test_tracking_noise_has_the_asked_spread_and_repeats_with_the_seed() -> None:
    import numpy as np

    poses = _poses(pose_noise_mm=0.5, pose_noise_deg=0.05, seed=3)
    xyz = np.array([m.position_m for m in poses]) * 1000
    assert len(poses) >= 1590
    assert np.abs(xyz.mean(axis=0)).max() < 0.05  # mm: unbiased
    assert xyz.std(axis=0) == pytest.approx([0.5] * 3, rel=0.08)
    q = np.array([m.attitude for m in poses])
    tilt = np.degrees(2 * np.arcsin(np.clip(q[:, 1:], -1, 1)))  # per axis, small angles
    assert tilt.std(axis=0) == pytest.approx([0.05] * 3, rel=0.1)
    assert _poses(pose_noise_mm=0.5, pose_noise_deg=0.05, seed=3) == poses
    assert _poses(pose_noise_mm=0.5, pose_noise_deg=0.05, seed=4) != poses
    exact = _poses()
    assert {m.position_um for m in exact} == {(0, 0, 0)}


def test_negative_tracking_noise_is_refused_by_name() -> None:
    with pytest.raises(ValueError, match=r"pose_noise_deg = -0\.1: must be 0"):
        EmulatorConfig(pose_noise_deg=-0.1)
