"""The sender's side of SEQ: +1 mod 256 for every frame, each direction on its own."""

from __future__ import annotations

from .framing import encode
from .messages import Message


class SeqCounter:
    """Numbers outgoing frames. `frame(msg)` returns the bytes and advances SEQ."""

    __slots__ = ("next_seq",)

    def __init__(self, start: int = 0) -> None:
        self.next_seq = start & 0xFF

    def take(self) -> int:
        seq = self.next_seq
        self.next_seq = (seq + 1) & 0xFF
        return seq

    def frame(self, message: Message) -> tuple[int, bytes]:
        """(seq, wire bytes) of the next frame carrying `message`."""
        seq = self.take()
        return seq, message.to_frame(seq)

    def raw(self, type_: int, payload: bytes) -> tuple[int, bytes]:
        """(seq, wire bytes) of a frame with any TYPE and payload, e.g. to test a peer."""
        seq = self.take()
        return seq, encode(seq, type_, payload)
