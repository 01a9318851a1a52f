"""Signed sessions (docs/protocol.md, "Signed sessions"): the session key, each frame's tag,
and the two ends of a signed direction, with no IO.

A `SignedSender` turns a version-1 frame into a signed one (its payload followed by a 4-byte
tag, LEN counting the tag); a `SignedReceiver` takes each good-CRC frame a `Decoder` found and
returns it as version 1 would have carried it, or None for an authentication failure, which
it counts and which never moves its counter. The tag is keyed BLAKE2s (RFC 7693, hashlib's).
"""

from __future__ import annotations

import hashlib
import hmac
import secrets
import struct
from collections.abc import Callable
from dataclasses import dataclass

from .errors import FieldValueError, ProtocolError
from .framing import MAX_PAYLOAD, Direction, Frame, encode
from .messages import (
    MESSAGE_CLASSES,
    NONCE_BYTES,
    PROTOCOL_VERSION,
    HelloAckSigned,
    HelloSigned,
    MsgType,
)

KEY_BYTES = 32
TAG_BYTES = 4
CANDIDATES = 4  # counters tried per frame: up to 1,023 frames lost in a row are survived
SESSION_LABEL = b"SCAMP-S1"
MAX_SIGNED_PAYLOAD = MAX_PAYLOAD - TAG_BYTES

#: the direction byte D of the tag: "S" on frames to the vehicle, "V" on frames to the station
DIRECTION_BYTE = {Direction.STATION_TO_VEHICLE: 0x53, Direction.VEHICLE_TO_STATION: 0x56}
_COUNTER = struct.Struct(">I")


class SigningError(ProtocolError, ValueError):
    """A key or a nonce of the wrong size."""


def check_key(key: bytes) -> bytes:
    if len(key) != KEY_BYTES:
        raise SigningError(f"a key is {KEY_BYTES} bytes, got {len(key)}")
    return bytes(key)


def session_key(key: bytes, station_nonce: bytes, vehicle_nonce: bytes) -> bytes:
    """S = keyed BLAKE2s-256, key K, of "SCAMP-S1" || station nonce || vehicle nonce."""
    check_key(key)
    for name, nonce in (("station", station_nonce), ("vehicle", vehicle_nonce)):
        if len(nonce) != NONCE_BYTES:
            raise SigningError(f"a {name} nonce is {NONCE_BYTES} bytes, got {len(nonce)}")
    message = SESSION_LABEL + station_nonce + vehicle_nonce
    return hashlib.blake2s(message, key=key, digest_size=32).digest()


def frame_tag(
    session: bytes, direction: Direction, counter: int, length: int, type_: int, payload: bytes
) -> bytes:
    """The first 4 bytes of keyed BLAKE2s-256, key S, of D || C (u32) || LEN || TYPE || payload
    (LEN the signed frame's, tag included)."""
    data = (
        bytes((DIRECTION_BYTE[direction],))
        + _COUNTER.pack(counter & 0xFFFFFFFF)
        + bytes((length, type_))
        + payload
    )
    return hashlib.blake2s(data, key=session, digest_size=32).digest()[:TAG_BYTES]


def signed_frame(
    session: bytes, direction: Direction, counter: int, type_: int, payload: bytes
) -> bytes:
    """The wire bytes of one signed frame; its SEQ is the counter's low byte."""
    if len(payload) > MAX_SIGNED_PAYLOAD:
        raise FieldValueError("Frame", "payload", len(payload), f"0..{MAX_SIGNED_PAYLOAD} bytes")
    length = len(payload) + TAG_BYTES
    tag = frame_tag(session, direction, counter, length, type_, payload)
    return encode(counter & 0xFF, type_, payload + tag)


def next_counter(last: int | None, seq: int) -> int:
    """The smallest counter above `last` whose low byte is `seq` (`seq` itself when nothing
    came before): where a sender's counter goes next, and a receiver's first candidate."""
    return seq if last is None else last + 1 + ((seq - last - 1) & 0xFF)


class SignedSender:
    """One sender's half of a signed session: its counter C starts at the SEQ of its first
    frame of the session and counts every frame the sender sends from then on (signed under
    this session or not: a vehicle's HELLO_ACK_SIGNED for a new handshake is under another),
    so C mod 256 is always the frame's SEQ: `sign` takes the SEQ its SeqCounter gives and
    finds C from it, the smallest counter above the last with that low byte."""

    __slots__ = ("_last", "_taken_back", "direction", "session")

    def __init__(self, session: bytes, direction: Direction) -> None:
        self.session = session
        self.direction = direction
        self._last: int | None = None  # the counter of the last frame signed
        self._taken_back: int | None = None

    def counter_for(self, seq: int) -> int:
        if not 0 <= seq <= 0xFF:
            raise FieldValueError("Frame", "seq", seq, "0..255")
        return next_counter(self._last, seq)

    def sign(self, seq: int, type_: int, payload: bytes) -> bytes:
        counter = self.counter_for(seq)
        self._taken_back, self._last = self._last, counter
        return signed_frame(self.session, self.direction, counter, type_, payload)

    def take_back(self) -> None:
        """The frame just signed never went out (a full queue refused it, and its SEQ was not
        taken): the next one gets its counter."""
        self._last = self._taken_back


@dataclass(frozen=True, slots=True)
class Verified:
    """A signed frame that verified: the frame as version 1 carries it, and its counter."""

    frame: Frame
    counter: int
    lost: int  # frames of this sender skipped since the last one accepted


class SignedReceiver:
    """One receiver's half: each frame is tried under the four smallest counters above the
    last accepted with its SEQ as their low byte (s, s + 256, s + 512, s + 768 for the first
    frame of a session); the first whose tag verifies is taken and becomes the last accepted.
    Anything else (unsigned, replayed, forged, damaged, reflected, of the wrong LEN) is an
    authentication failure: counted, never delivered, and it never moves the counter."""

    __slots__ = ("auth_failures", "delivered", "direction", "last", "lost", "session")

    def __init__(self, session: bytes, direction: Direction) -> None:
        self.session = session
        self.direction = direction  # of the frames it receives
        self.last: int | None = None
        self.auth_failures = 0
        self.delivered = 0
        self.lost = 0

    def candidates(self, seq: int) -> list[int]:
        base = next_counter(self.last, seq)
        return [base + 256 * k for k in range(CANDIDATES)]

    def accept(self, frame: Frame) -> Verified | None:
        verified = self.verify(frame)
        if verified is None:
            self.auth_failures += 1
        return verified

    def verify(self, frame: Frame) -> Verified | None:
        """`accept` without counting a failure: for a receiver that tries two sessions (a
        vehicle during a new handshake) and counts one failure when both refuse."""
        cls = MESSAGE_CLASSES.get(frame.type)
        length = len(frame.payload)
        if cls is None or length != cls.STRUCT.size + TAG_BYTES:
            return None
        payload, tag = frame.payload[:-TAG_BYTES], frame.payload[-TAG_BYTES:]
        for counter in self.candidates(frame.seq):
            want = frame_tag(self.session, self.direction, counter, length, frame.type, payload)
            if hmac.compare_digest(want, tag):
                lost = 0 if self.last is None else counter - self.last - 1
                self.last = counter
                self.delivered += 1
                self.lost += lost
                return Verified(Frame(frame.seq, frame.type, payload), counter, lost)
        return None


class StationSide:
    """A station's signed session, IO-free: `hello()` starts a handshake with a fresh nonce
    (ending any running session), `incoming(frame)` takes each good-CRC frame the vehicle
    sent and returns it as version 1 carries it or None (an authentication failure, counted;
    a HELLO_ACK_SIGNED that does not verify also sets `bad_hello_ack`), and `sender` signs
    once HELLO_ACK_SIGNED verified. Used by the station and by the conformance suite."""

    def __init__(
        self, key: bytes, key_id: int = 1, nonce: Callable[[int], bytes] = secrets.token_bytes
    ) -> None:
        self._key = check_key(key)
        self.key_id = key_id
        self._nonce = nonce
        # a handshake under way: the nonce of each HELLO_SIGNED sent for it, newest first (an
        # answer to an earlier try may come late, and is as good)
        self._station_nonces: list[bytes] = []
        self.session: bytes | None = None
        self.sender: SignedSender | None = None
        self.receiver: SignedReceiver | None = None
        self.auth_failures = 0
        self.bad_hello_ack = False

    @property
    def in_session(self) -> bool:
        return self.sender is not None

    def hello(self) -> HelloSigned:
        nonce = self._nonce(NONCE_BYTES)
        if self.session is not None:  # a new handshake: the running session ends here
            self._station_nonces.clear()
        self._station_nonces.insert(0, nonce)
        self.session = self.sender = self.receiver = None
        self.bad_hello_ack = False
        return HelloSigned(PROTOCOL_VERSION, self.key_id, nonce)

    def incoming(self, frame: Frame) -> Frame | None:
        if frame.type == MsgType.HELLO_ACK_SIGNED and self._station_nonces:
            opened = self._open(frame)
            if opened is not None:
                return opened
        elif self.receiver is not None:
            verified = self.receiver.verify(frame)
            if verified is not None:
                return verified.frame
        else:
            return frame  # no session yet: the vehicle's answer to HELLO_SIGNED is unsigned
        self.auth_failures += 1
        return None

    def _open(self, frame: Frame) -> Frame | None:
        try:
            answer = HelloAckSigned.unpack(frame.payload[:-TAG_BYTES])
        except ProtocolError:
            self.bad_hello_ack = True
            return None
        for station_nonce in self._station_nonces:
            session = session_key(self._key, station_nonce, answer.nonce)
            receiver = SignedReceiver(session, Direction.VEHICLE_TO_STATION)
            verified = receiver.verify(frame)
            if verified is not None:
                self.session, self.receiver = session, receiver
                self.sender = SignedSender(session, Direction.STATION_TO_VEHICLE)
                self._station_nonces.clear()
                return verified.frame
        self.bad_hello_ack = True
        return None
