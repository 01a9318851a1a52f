"""Signed sessions in the codec (docs/protocol.md, "Signed sessions"): the session key, tags
and counters against signed-vectors.jsonl, fed whole and byte by byte, and no mutation of a
signed frame ever verifying."""

from __future__ import annotations

import json
from pathlib import Path

import pytest
from hypothesis import given
from hypothesis import strategies as st

import protocol as p
from protocol.framing import Direction

VECTORS = [
    json.loads(line)
    for line in (Path(__file__).parent / "signed-vectors.jsonl").read_text().splitlines()
]
SESSION = VECTORS[0]
KEY = bytes.fromhex(SESSION["key"])
STATION_NONCE = bytes.fromhex(SESSION["station_nonce"])
VEHICLE_NONCE = bytes.fromhex(SESSION["vehicle_nonce"])
TO = {"to_vehicle": Direction.STATION_TO_VEHICLE, "to_station": Direction.VEHICLE_TO_STATION}


def test_the_session_key_is_the_vectors() -> None:
    key = p.session_key(KEY, STATION_NONCE, VEHICLE_NONCE)
    assert key.hex() == SESSION["session_key"]


def _frames(wire: bytes, byte_by_byte: bool) -> list[p.Frame]:
    decoder = p.Decoder()
    if not byte_by_byte:
        return decoder.feed(wire)
    return [f for i in range(len(wire)) for f in decoder.feed(wire[i : i + 1])]


@pytest.mark.parametrize("byte_by_byte", [False, True], ids=["whole", "byte-by-byte"])
def test_a_receiver_takes_and_refuses_what_the_vectors_say(byte_by_byte: bool) -> None:
    """Each direction's receiver carries its state from one vector to the next: what is
    accepted is delivered as version 1 carries it, at the vector's counter; what is refused
    is counted and moves nothing."""
    session = p.session_key(KEY, STATION_NONCE, VEHICLE_NONCE)
    receivers = {d: p.SignedReceiver(session, d) for d in TO.values()}
    refused = {d: 0 for d in TO.values()}
    for vector in VECTORS[1:]:
        (frame,) = _frames(bytes.fromhex(vector["wire"]), byte_by_byte)
        assert frame.type == vector["type"], vector["name"]
        if not vector.get("signed", True):
            hello = p.decode(frame)
            assert hello == p.HelloSigned(1, SESSION["key_id"], STATION_NONCE)
            continue
        direction = TO[vector["direction"]]
        receiver = receivers[direction]
        before = receiver.last
        verified = receiver.accept(frame)
        if vector["accepted"]:
            assert verified is not None, vector["name"]
            assert verified.frame.payload.hex() == vector["payload"]
            assert verified.counter == vector["counter"] == receiver.last
        else:
            refused[direction] += 1
            assert verified is None and receiver.last == before, vector["name"]
        assert receiver.auth_failures == refused[direction]
    ack = p.decode(p.Frame(0, p.MsgType.HELLO_ACK_SIGNED, bytes.fromhex(VECTORS[2]["payload"])))
    assert isinstance(ack, p.HelloAckSigned) and ack.nonce == VEHICLE_NONCE
    assert ack.hello_ack.firmware_id == "SCAMPSIM"


def test_a_sender_makes_the_vectors_bytes() -> None:
    """The vehicle's first two signed frames and the station's, from SignedSender's counter
    (the SEQ of its first frame, then one a frame), byte for byte; and every accepted vector
    from its counter."""
    session = p.session_key(KEY, STATION_NONCE, VEHICLE_NONCE)
    by_name = {v["name"]: v for v in VECTORS}
    vehicle = p.SignedSender(session, Direction.VEHICLE_TO_STATION)
    ack = vehicle.sign(
        0, p.MsgType.HELLO_ACK_SIGNED, bytes.fromhex(by_name["hello_ack_signed"]["payload"])
    )
    status = vehicle.sign(1, p.MsgType.STATUS, bytes.fromhex(by_name["status"]["payload"]))
    assert (ack.hex(), status.hex()) == (
        by_name["hello_ack_signed"]["wire"],
        by_name["status"]["wire"],
    )
    station = p.SignedSender(session, Direction.STATION_TO_VEHICLE)
    assert station.sign(1, p.MsgType.ARM, b"\x01").hex() == by_name["arm"]["wire"]
    # frames sent outside the session (SEQ 2 to 6) count too: SEQ 7 is counter 7, and after
    # SEQ 255 the counter goes on past 255
    assert station.counter_for(7) == 7
    station.sign(255, p.MsgType.HEARTBEAT, b"")
    assert station.counter_for(0) == 256
    for v in VECTORS[1:]:
        if v.get("accepted"):
            wire = p.signed_frame(
                session, TO[v["direction"]], v["counter"], v["type"], bytes.fromhex(v["payload"])
            )
            assert wire.hex() == v["wire"], v["name"]


def test_a_session_survives_1023_frames_lost_and_no_more() -> None:
    session = p.session_key(KEY, STATION_NONCE, VEHICLE_NONCE)
    for lost, taken in ((0, True), (255, True), (1023, True), (1024, False)):
        receiver = p.SignedReceiver(session, Direction.STATION_TO_VEHICLE)
        assert receiver.accept(
            _decoded(p.signed_frame(session, Direction.STATION_TO_VEHICLE, 9, 0x11, b""))
        )
        counter = 9 + 1 + lost
        frame = _decoded(p.signed_frame(session, Direction.STATION_TO_VEHICLE, counter, 0x11, b""))
        verified = receiver.accept(frame)
        assert (verified is not None) is taken, lost
        if verified is not None:
            assert verified.lost == lost == receiver.lost


def _decoded(wire: bytes) -> p.Frame:
    (frame,) = p.Decoder().feed(wire)
    return frame


def _crc_fixed(body: bytes) -> bytes:
    return p.SYNC + body + p.crc16(body).to_bytes(2, "big")


@given(
    vector=st.sampled_from([v for v in VECTORS if v.get("accepted")]),
    data=st.data(),
)
def test_no_mutation_of_a_signed_frame_ever_verifies(vector: dict, data: st.DataObject) -> None:
    """Any change to LEN, SEQ, TYPE, payload or tag (one byte or several, bytes cut or added),
    its CRC recomputed so that the framing delivers it: the receiver, in the state that takes
    the frame as it is, refuses it and counts it."""
    session = p.session_key(KEY, STATION_NONCE, VEHICLE_NONCE)
    wire = bytes.fromhex(vector["wire"])
    body = bytearray(wire[2:-2])
    kind = data.draw(st.sampled_from(["flip", "bytes", "cut", "add"]))
    if kind == "flip":
        at = data.draw(st.integers(0, len(body) - 1))
        body[at] ^= 1 << data.draw(st.integers(0, 7))
    elif kind == "bytes":
        for at in data.draw(st.sets(st.integers(0, len(body) - 1), min_size=1)):
            body[at] = data.draw(st.integers(0, 255).filter(lambda b, at=at: b != body[at]))
    elif kind == "cut":
        del body[data.draw(st.integers(3, len(body) - 1))]
        body[0] = len(body) - 3
    else:
        body.insert(data.draw(st.integers(3, len(body))), data.draw(st.integers(0, 255)))
        body[0] = len(body) - 3
    frames = p.Decoder().feed(_crc_fixed(bytes(body)))
    direction = TO[vector["direction"]]
    receiver = p.SignedReceiver(session, direction)
    receiver.last = None if vector["counter"] in (0, 1) else vector["counter"] - 1
    for frame in frames:
        assert receiver.accept(frame) is None
    assert receiver.auth_failures == len(frames) and receiver.last in (None, vector["counter"] - 1)


@given(lost=st.integers(0, 1023), first=st.integers(0, 2**20))
def test_counters_recover_across_any_loss_up_to_1023_frames(lost: int, first: int) -> None:
    """Whatever the counter a session is at, after any run of 0 to 1,023 frames lost the
    next frame verifies at its own counter, and the loss is counted exactly."""
    session = p.session_key(KEY, STATION_NONCE, VEHICLE_NONCE)
    to_vehicle = Direction.STATION_TO_VEHICLE
    receiver = p.SignedReceiver(session, to_vehicle)
    receiver.last = first
    counter = first + 1 + lost
    verified = receiver.accept(_decoded(p.signed_frame(session, to_vehicle, counter, 0x11, b"")))
    assert verified is not None and verified.counter == counter and verified.lost == lost


def test_a_late_answer_to_an_earlier_hello_signed_opens_the_session() -> None:
    """The station tried twice (the first HELLO_SIGNED unanswered in time); the vehicle's
    answer to the first arrives after the second went out: it verifies under the first
    nonce, and the session is that one. An answer under no nonce of this handshake does not."""
    from protocol.signing import StationSide

    nonces = iter([bytes([1]) * 8, bytes([2]) * 8])
    station = StationSide(KEY, nonce=lambda n: next(nonces))
    first = station.hello()
    station.hello()
    vehicle_nonce = bytes(range(8))
    session = p.session_key(KEY, first.nonce, vehicle_nonce)
    answer = p.HelloAckSigned(p.HelloAck(firmware_id="X"), vehicle_nonce).pack()
    wire = p.signed_frame(
        session, Direction.VEHICLE_TO_STATION, 0, p.MsgType.HELLO_ACK_SIGNED, answer
    )
    assert station.incoming(_decoded(wire)) is not None and station.session == session
    stranger = StationSide(KEY, nonce=lambda n: bytes([9]) * 8)
    stranger.hello()
    assert stranger.incoming(_decoded(wire)) is None and stranger.bad_hello_ack
