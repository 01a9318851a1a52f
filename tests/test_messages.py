"""Typed messages: round trips, range checks that name the field, decode of frames."""

import pytest
from hypothesis import given
from hypothesis import strategies as st

import protocol as p

i8 = st.integers(-128, 127)
u8 = st.integers(0, 255)
u16 = st.integers(0, 0xFFFF)
u32 = st.integers(0, 0xFFFFFFFF)
i16 = st.integers(-32768, 32767)
i32 = st.integers(-(2**31), 2**31 - 1)

MESSAGES = st.one_of(
    st.builds(p.Hello, u8),
    st.builds(p.Arm, st.booleans()),
    st.builds(p.MotorCmd, st.tuples(i8, i8, i8, i8, i8, i8)),
    st.just(p.Heartbeat()),
    st.builds(p.SetRate, st.sampled_from([0x82, 0x83]), u16),
    st.builds(p.Ack, u8, u8, st.sampled_from(list(p.Result))),
    st.builds(
        p.HelloAck,
        u8,
        u8,
        u16,
        u16,
        u16,
        u16,
        u8,
        u8,
        st.text(st.characters(min_codepoint=1, max_codepoint=127), max_size=8),
    ),
    st.builds(
        p.Status,
        u32,
        st.sampled_from(list(p.Mode)),
        u8,
        u8,
        st.tuples(i8, i8, i8, i8, i8, i8),
        u16,
        u16,
        u8,
    ),
    st.builds(p.Pose, u32, st.tuples(i32, i32, i32), st.tuples(i16, i16, i16, i16)),
    st.one_of(
        st.builds(p.SimFault, st.integers(1, 6), st.sampled_from([0, 1, 2]), i8),
        st.builds(p.SimFault, st.integers(1, 6), st.just(3), st.integers(0, 100)),
    ),
    st.just(p.SimReset()),
    st.builds(p.SimCurrent, st.tuples(i16, i16, i16)),
    st.builds(p.HelloSigned, u8, u8, st.binary(min_size=8, max_size=8)),
    st.builds(
        p.HelloAckSigned,
        st.builds(p.HelloAck, firmware_id=st.text("ABCXYZ019", max_size=8)),
        st.binary(min_size=8, max_size=8),
    ),
)


@given(MESSAGES, u8)
def test_round_trip_through_the_wire(message: p.Message, seq: int) -> None:
    frames = p.Decoder().feed(message.to_frame(seq))
    assert len(frames) == 1
    assert frames[0].seq == seq and frames[0].type == message.TYPE
    assert p.decode(frames[0]) == message


def test_payload_sizes_are_the_specs() -> None:
    sizes = {cls.TYPE.name: cls.STRUCT.size for cls in p.MESSAGE_CLASSES.values()}
    assert sizes == {
        "HELLO": 1,
        "ARM": 1,
        "MOTOR_CMD": 6,
        "HEARTBEAT": 0,
        "SET_RATE": 3,
        "ACK": 3,
        "HELLO_ACK": 20,
        "STATUS": 18,
        "POSE": 24,
        "SIM_FAULT": 3,
        "SIM_RESET": 0,
        "SIM_CURRENT": 6,
        # our lockstep extension (docs/protocol.md)
        "SIM_LOCKSTEP": 1,
        "SIM_STEP": 8,
        "SIM_CLOCK": 9,
        # signed sessions (docs/protocol.md, "Signed sessions"), before the 4-byte tag
        "HELLO_SIGNED": 10,
        "HELLO_ACK_SIGNED": 28,
    }


@pytest.mark.parametrize(
    ("build", "field"),
    [
        (lambda: p.MotorCmd((0, 0, 200, 0, 0, 0)), "commands[2]"),
        (lambda: p.MotorCmd((0, 0, 0)), "commands"),
        (lambda: p.Arm(2), "arm"),
        (lambda: p.SetRate(0x80, 100), "type"),
        (lambda: p.SetRate(0x83, 70000), "period_ms"),
        (lambda: p.SimFault(7, 1, 0), "prop"),
        (lambda: p.SimFault(1, 4, 0), "kind"),
        (lambda: p.SimFault(1, 3, 101), "value"),
        (lambda: p.Status(time_ms=-1), "time_ms"),
        (lambda: p.HelloAck(firmware_id="TOO-LONG-ID"), "firmware_id"),
        (lambda: p.Ack(1, 2, 9), "result"),
        (lambda: p.Pose(0, (0, 0, 2**31), (1, 0, 0, 0)), "position_um[2]"),
    ],
)
def test_out_of_range_names_the_field(build, field: str) -> None:
    with pytest.raises(p.FieldValueError) as err:
        build()
    assert err.value.field == field
    assert field in str(err.value)
    assert isinstance(err.value, p.ProtocolError)


@pytest.mark.parametrize(("type_", "payload"), [(0x10, bytes(5)), (0x82, bytes(19)), (0x11, b"x")])
def test_wrong_length_is_a_payload_length_error(type_: int, payload: bytes) -> None:
    with pytest.raises(p.PayloadLengthError) as err:
        p.decode(p.Frame(0, type_, payload))
    assert err.value.got == len(payload)


def test_bad_values_from_the_peer_raise_protocol_errors() -> None:
    with pytest.raises(p.FieldValueError, match=r"ARM\.arm"):
        p.decode(p.Frame(0, 0x02, b"\x02"))
    with pytest.raises(p.FieldValueError, match=r"STATUS\.mode"):
        p.decode(p.Frame(0, 0x82, bytes([0, 0, 0, 0, 9]) + bytes(13)))
    with pytest.raises(p.UnknownTypeError, match="0x7F"):
        p.decode(p.Frame(0, 0x7F, b""))


def test_exception_tree() -> None:
    assert issubclass(p.LinkTimeoutError, TimeoutError)
    assert issubclass(p.LinkTimeoutError, p.LinkError)
    for cls in (p.ProtocolError, p.LinkError):
        assert issubclass(cls, p.ScampError)


def test_pose_units() -> None:
    pose = p.Pose.from_pose(1500, (1.0, -0.25, 4.2e-5), (1.0, 0.0, 0.0, 0.0))
    assert pose.position_um == (1_000_000, -250_000, 42)
    assert pose.position_m == pytest.approx((1.0, -0.25, 4.2e-5))
    assert pose.attitude == (1.0, 0.0, 0.0, 0.0)


def test_status_helpers() -> None:
    status = p.Status(prop_ok=0b101111, flags=1)
    assert [status.prop_healthy(i) for i in range(1, 7)] == [True] * 4 + [False, True]
    assert status.watchdog_tripped


def test_frames_and_messages_are_frozen() -> None:
    msg = p.Hello()
    with pytest.raises(AttributeError):
        msg.protocol_version = 2  # type: ignore[misc]
    assert not hasattr(msg, "__dict__")
