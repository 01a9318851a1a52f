"""Lockstep's frames on the wire (docs/protocol.md): typed and validated like every message,
out of band (no SEQ number, left out of the loss count), and lifted out of a byte stream
whole, however it is cut up and whatever the line did to the in-band frames around them."""

import pytest
from hypothesis import given
from hypothesis import strategies as st

import protocol as p
from protocol.out_of_band import OutOfBandSplitter


def test_lockstep_messages_round_trip_and_validate() -> None:
    for message in (p.SimLockstep(True), p.SimStep(2**40 + 7), p.SimClock(123, p.Result.DENIED)):
        (frame,) = p.Decoder().feed(message.to_frame(0))
        assert p.decode(frame) == message
    with pytest.raises(p.FieldValueError, match="until_us"):
        p.SimStep(-1)
    with pytest.raises(p.FieldValueError, match="engage"):
        p.SimLockstep(2)  # type: ignore[arg-type]
    assert p.Direction.of_type(p.MsgType.SIM_CLOCK) is p.Direction.VEHICLE_TO_STATION
    assert p.Direction.of_type(p.MsgType.SIM_STEP) is p.Direction.STATION_TO_VEHICLE


def test_hello_ack_offers_lockstep_only_as_a_simulator() -> None:
    both = p.HELLO_ACK_FLAG_SIMULATOR | p.HELLO_ACK_FLAG_LOCKSTEP
    assert p.HelloAck(flags=both).lockstep
    assert not p.HelloAck(flags=p.HELLO_ACK_FLAG_SIMULATOR).lockstep
    assert not p.HelloAck(flags=p.HELLO_ACK_FLAG_LOCKSTEP).lockstep


def test_out_of_band_frames_are_left_out_of_the_loss_count() -> None:
    # the vehicle's in-band SEQ runs 7, 8 with a SIM_CLOCK (SEQ 0) between: nothing lost
    wire = p.Status().to_frame(7) + p.SimClock(5).to_frame(0) + p.Status().to_frame(8)
    decoder = p.Decoder()
    assert len(decoder.feed(wire)) == 3
    assert decoder.lost == 0


def _stream(data: bytes, sizes: list[int]) -> list[bytes]:
    pieces, at = [], 0
    for size in sizes:
        pieces.append(data[at : at + size])
        at += size
    pieces.append(data[at:])
    return pieces


def _split(chunks: list[bytes]) -> tuple[bytes, list[p.Message]]:
    splitter = OutOfBandSplitter()
    in_band, frames = b"", []
    for chunk in chunks:
        for piece in splitter.feed(chunk):
            if isinstance(piece, bytes):
                in_band += piece
            else:
                frames.append(p.decode(piece))
    return in_band, frames


IN_BAND = [p.MotorCmd((1, -2, 3, -4, 5, -6)), p.Heartbeat(), p.Status(time_ms=40), p.Hello()]
OUT_OF_BAND = [p.SimStep(20_000), p.SimClock(20_000), p.SimLockstep(True)]


@given(
    order=st.lists(st.sampled_from(range(len(IN_BAND) + len(OUT_OF_BAND))), max_size=12),
    cuts=st.lists(st.integers(0, 20), max_size=30),
    garbage=st.binary(max_size=8),
)
def test_the_splitter_hands_on_every_in_band_byte_in_order_however_the_stream_is_cut(
    order: list[int], cuts: list[int], garbage: bytes
) -> None:
    messages = [(IN_BAND + OUT_OF_BAND)[i] for i in order]
    in_band = garbage + b"".join(m.to_frame(3) for m in messages if m in IN_BAND)
    wire = garbage + b"".join(m.to_frame(3 if m in IN_BAND else 0) for m in messages)
    got_bytes, got_frames = _split(_stream(wire, cuts))
    assert got_bytes == in_band
    assert got_frames == [m for m in messages if m in OUT_OF_BAND]
    assert (got_bytes, got_frames) == _split([wire[i : i + 1] for i in range(len(wire))])


def test_a_damaged_in_band_frame_does_not_swallow_the_answer_after_it() -> None:
    # the line turned a STATUS's LEN into 40: an in-band receiver waits for 47 bytes, which
    # would hold the SIM_CLOCK behind it; the splitter finds it all the same
    status = bytearray(p.Status().to_frame(1))
    status[2] = 40
    in_band, frames = _split([bytes(status) + p.SimClock(60_000).to_frame(0)])
    assert in_band == bytes(status)
    assert frames == [p.SimClock(60_000)]
