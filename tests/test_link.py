"""The station's link against a vehicle that misbehaves on purpose: each failure is one clear
LinkError that names it, a malformed frame is counted and survived, the motors are commanded
to zero while the port still takes it, and the frame log stays whole."""

import asyncio
import os
import socket

import pytest

import protocol as p
from station.runtime import frame_log
from station.runtime.frame_log import FrameLog
from station.runtime.link import VehicleLink
from station.session.runner import FINAL_HELLO_TIMEOUT_S
from tests.scripted_vehicle import ScriptedVehicle, scripted_vehicle

pytestmark = pytest.mark.asyncio

FAST = p.HelloAck(time_scale=4, firmware_id="SCRIPTED")  # timeouts a quarter as long


async def _open(port: str, log: FrameLog | None = None) -> VehicleLink:
    link = VehicleLink(port, 9600, log)
    await link.open()
    return link


async def _until(condition, wall_s: float = 5.0) -> None:
    for _ in range(int(wall_s / 0.01)):
        if condition():
            return
        await asyncio.sleep(0.01)
    raise AssertionError("condition not reached")


async def test_the_handshake_adopts_what_the_vehicle_reports() -> None:
    ack = p.HelloAck(
        tick_hz=25,
        rot_units_per_rad_s=150,
        trans_units_per_m_s=400,
        watchdog_ms=300,
        time_scale=3,
        firmware_id="SCRIPTED",
    )
    async with scripted_vehicle(hello_ack=ack) as (_vehicle, port):
        link = await _open(port)
        info = await link.handshake()
        assert info == ack
        assert link.clock.time_scale == 3.0
        assert (link.calibration.rot_units_per_rad_s, link.calibration.trans_units_per_m_s) == (
            150,
            400,
        )
        await link.close(zero_motors=False)


async def test_a_vehicle_of_another_protocol_version_is_refused_by_name() -> None:
    async with scripted_vehicle(hello_ack=p.HelloAck(protocol_version=2)) as (_vehicle, port):
        link = await _open(port)
        with pytest.raises(p.LinkError, match="protocol version 2, this station 1"):
            await link.handshake()
        await link.close(zero_motors=False)


async def test_a_vehicle_that_knows_no_signing_is_refused_in_one_line() -> None:
    """With a key, a vehicle that answers HELLO_SIGNED with UNKNOWN_TYPE (version 1 without
    signing) ends it before anything moves: SigningRefused, which the CLIs give exit 2."""
    from scamp_cli.keys import SigningKey
    from station.runtime.signing import SigningRefused

    async with scripted_vehicle() as (vehicle, port):
        link = VehicleLink(port, key=SigningKey(bytes(32), 1, "k"))
        await link.open()
        with pytest.raises(SigningRefused, match="does not know signed sessions"):
            await link.handshake()
        await link.close(zero_motors=False)
    assert not vehicle.heard_of(p.Arm) and not vehicle.heard_of(p.MotorCmd)


async def test_a_hello_ack_laid_out_otherwise_is_named_not_waited_out() -> None:
    async with scripted_vehicle(ignore_hellos=1) as (vehicle, port):
        link = await _open(port)
        task = asyncio.create_task(link.handshake(timeout_s=5.0))
        await _until(lambda: vehicle.heard_of(p.Hello))
        # a good CRC, but 22 payload bytes where version 1 has 20
        vehicle.send_raw(p.encode(0, int(p.MsgType.HELLO_ACK), bytes(22)))
        with pytest.raises(p.LinkError, match=r"HELLO_ACK cannot be read.*another protocol"):
            await asyncio.wait_for(task, 2.0)
        assert link.counters()["undecodable"] == 1
        await link.close(zero_motors=False)


async def test_a_hello_the_line_lost_is_sent_again() -> None:
    async with scripted_vehicle(ignore_hellos=1) as (vehicle, port):
        link = await _open(port)
        assert await link.handshake(timeout_s=0.3) == vehicle.hello_ack
        assert len(vehicle.heard_of(p.Hello)) == 2
        await link.close(zero_motors=False)


@pytest.mark.parametrize(
    ("timeout_s", "outlasts"), [(FINAL_HELLO_TIMEOUT_S, True), (2.0, False)], ids=["final", "2s"]
)
async def test_the_closing_handshake_retries_before_the_silence_watchdog_fires(
    timeout_s: float, outlasts: bool
) -> None:
    """At the end of a session the streams are off, so the vehicle is silent but for its
    answers: a closing HELLO the line damaged must be sent again before the link's silence
    limit (1.375 s of wall time at time scale 4). The session's closing try does; the
    handshake's 2 s default would not."""
    async with scripted_vehicle(hello_ack=FAST, ignore_hellos=1, ignore_hellos_after=1) as (
        _vehicle,
        port,
    ):
        link = await _open(port)
        await link.handshake()
        if outlasts:
            await link.handshake(timeout_s=timeout_s)
            assert link.error is None
        else:
            with pytest.raises(p.LinkTimeoutError, match="vehicle silent"):
                await link.handshake(timeout_s=timeout_s)
        await link.close(zero_motors=False)


async def test_an_arm_never_answered_is_asked_three_times_then_named() -> None:
    async with scripted_vehicle(hello_ack=FAST, answer_arm=False) as (vehicle, port):
        link = await _open(port)
        await link.handshake()
        task = asyncio.create_task(link.arm())
        # the silence watchdog must not be what ends it: the vehicle speaks meanwhile
        while not task.done():
            vehicle.send(p.Status(time_ms=0))
            await asyncio.sleep(0.1)
        with pytest.raises(p.LinkTimeoutError, match="no answer to ARM within 1 s"):
            await task
        assert len(vehicle.heard_of(p.Arm)) == 3
        await link.close(zero_motors=False)


async def test_garbage_and_damaged_frames_are_counted_and_survived() -> None:
    async with scripted_vehicle() as (vehicle, port):
        link = await _open(port)
        await link.handshake()
        damaged = bytearray(vehicle.seq.frame(p.Status(time_ms=100))[1])
        damaged[-1] ^= 0xFF  # its CRC
        vehicle.send_raw(b"\x00garbage\xa5" + bytes(damaged))
        vehicle.send_raw(p.encode(vehicle.seq.next_seq, int(p.MsgType.STATUS), bytes(3)))
        vehicle.seq.next_seq = (vehicle.seq.next_seq + 1) % 256
        vehicle.send(p.Status(time_ms=140, last_cmd_seq=7))
        await _until(lambda: link.status is not None)
        assert link.status == p.Status(time_ms=140, last_cmd_seq=7)
        counters = link.counters()
        assert counters["crc_errors"] == 1
        assert counters["undecodable"] == 1
        assert counters["dropped_bytes"] > 0
        assert link.error is None
        await link.close(zero_motors=False)


async def test_a_silent_vehicle_is_one_error_and_still_hears_the_motors_zeroed(tmp_path) -> None:
    log_path = tmp_path / "frames.bin"
    async with scripted_vehicle(hello_ack=FAST) as (vehicle, port):
        link = await _open(port, FrameLog(log_path))
        await link.handshake()
        await link.arm()
        link.send(p.MotorCmd((40, 40, 0, 0, -20, 20)))
        await link.closed.wait()  # nothing more comes from the vehicle
        assert isinstance(link.error, p.LinkTimeoutError)
        assert "vehicle silent for more than 1.5 s" in str(link.error)
        with pytest.raises(p.LinkTimeoutError):
            link.send(p.Heartbeat())  # the error, not a write into a dead link
        await link.close()
        await _until(lambda: len(vehicle.heard_of(p.Arm)) == 2)
        assert vehicle.heard_of(p.MotorCmd)[-1] == p.MotorCmd((0,) * 6)
        assert vehicle.heard_of(p.Arm)[-1] == p.Arm(False)
    records = list(frame_log.records(log_path))
    assert [r["msg"] for r in records if r["dir"] == "tx"][-2:] == ["MOTOR_CMD", "ARM"]


async def test_a_port_the_vehicle_closed_is_one_error() -> None:
    async with scripted_vehicle() as (vehicle, port):
        link = await _open(port)
        await link.handshake()
        os.close(vehicle.master)
        await asyncio.wait_for(link.closed.wait(), 3.0)
        assert isinstance(link.error, p.LinkError)
        assert port in str(link.error)
        await asyncio.wait_for(link.close(), 3.0)  # zeroing what cannot be written: no hang


async def test_the_link_opens_a_socket_url_as_it_opens_a_pty() -> None:
    """pyserial's socket:// (a vehicle behind a serial-to-TCP bridge): the same link."""
    server = socket.create_server(("127.0.0.1", 0))
    server.setblocking(False)
    link = VehicleLink(f"socket://127.0.0.1:{server.getsockname()[1]}", 9600)
    await link.open()  # the kernel completes the connection before it is accepted
    conn, _ = await asyncio.get_running_loop().sock_accept(server)
    conn.setblocking(False)
    vehicle = ScriptedVehicle(conn.fileno())
    serving = asyncio.create_task(vehicle.serve())
    try:
        info = await link.handshake()
        await link.arm()
        assert info.firmware_id == "SCRIPTED"
        assert vehicle.heard_of(p.Arm) == [p.Arm(True)]
    finally:
        await link.close()
        serving.cancel()
        conn.close()
        server.close()
    assert vehicle.heard_of(p.Arm)[-1] == p.Arm(False)


@pytest.mark.parametrize(
    ("port", "reason"),
    [
        ("/dev/does-not-exist", "No such file or directory"),
        ("bogus://x", "invalid URL, protocol 'bogus' not known"),
    ],
)
async def test_a_port_that_cannot_be_opened_is_named_with_the_reason_once(
    port: str, reason: str
) -> None:
    with pytest.raises(p.LinkError) as err:
        await VehicleLink(port, 9600).open()
    assert str(err.value) == f"cannot open {port}: {reason}"
