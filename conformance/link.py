"""A blocking link to a vehicle for the conformance suite (pyserial: any port URL it takes)."""

from __future__ import annotations

import time
from collections.abc import Callable
from dataclasses import dataclass

import serial

from protocol.errors import LinkError, ProtocolError
from protocol.framing import Decoder, Frame
from protocol.messages import Ack, Hello, HelloAck, Message, Pose, Status, decode
from protocol.sequence import SeqCounter
from protocol.signing import StationSide
from protocol.vehicle import DEFAULT_BAUD, line_rate_bytes_per_s
from scamp_cli.ports import open_error_reason


@dataclass(frozen=True, slots=True)
class Received:
    message: Message
    frame: Frame
    wall_time: float


class ConformanceLink:
    """Sends frames with our own SEQ and keeps everything the vehicle sent, in order."""

    def __init__(
        self, port: str, baud: int = DEFAULT_BAUD, signing: StationSide | None = None
    ) -> None:
        try:
            self._serial = serial.serial_for_url(port, baudrate=baud, timeout=0)
        except (serial.SerialException, OSError, ValueError) as err:
            raise LinkError(f"cannot open {port}: {open_error_reason(err)}") from err
        self.baud = baud
        self.line_rate = line_rate_bytes_per_s(baud)
        self.decoder = Decoder()
        self.seq = SeqCounter()
        self.inbox: list[Received] = []
        self.undecodable: list[tuple[Frame, ProtocolError]] = []
        self.time_scale = 1
        # a signed session (scamp-conformance --key): frames signed out, verified in; what
        # does not verify is kept apart in `refused`
        self.signing = signing
        self.refused: list[Frame] = []
        self._serial.reset_input_buffer()

    def close(self) -> None:
        self._serial.close()

    # sending -----------------------------------------------------------------
    def send(self, message: Message) -> int:
        return self.send_raw(int(message.TYPE), message.pack())

    def send_raw(self, type_: int, payload: bytes) -> int:
        signing = self.signing
        if signing is not None and signing.sender is not None:  # hello() ends the session
            seq = self.seq.take()
            self.write(signing.sender.sign(seq, type_, payload))
            return seq
        seq, wire = self.seq.raw(type_, payload)
        self.write(wire)
        return seq

    def write(self, data: bytes) -> None:
        try:
            self._serial.write(data)
            self._serial.flush()
        except (serial.SerialException, OSError) as err:
            raise LinkError(f"write failed: {err}") from err

    # receiving -----------------------------------------------------------------
    def poll(self, seconds: float) -> list[Received]:
        """Read for `seconds` of wall time; return what arrived in that time."""
        end = time.monotonic() + seconds
        start = len(self.inbox)
        while True:
            self._read_available()
            left = end - time.monotonic()
            if left <= 0:
                break
            time.sleep(min(left, 0.002))
        return self.inbox[start:]

    def _read_available(self) -> None:
        try:
            n = self._serial.in_waiting
            data = self._serial.read(n) if n else b""
        except (serial.SerialException, OSError) as err:
            raise LinkError(f"read failed: {err}") from err
        if not data:
            return
        now = time.monotonic()
        for received in self.decoder.feed(data):
            frame = received
            if self.signing is not None:
                taken = self.signing.incoming(received)
                if taken is None:
                    self.refused.append(received)
                    continue
                frame = taken
            try:
                self.inbox.append(Received(decode(frame), frame, now))
            except ProtocolError as err:
                self.undecodable.append((frame, err))

    def wait_for(
        self,
        wanted: type[Message],
        seconds: float,
        since: int | None = None,
        predicate: object = None,
    ) -> Received | None:
        """The first message of a type (optionally matching predicate) arriving within seconds."""
        index = len(self.inbox) if since is None else since
        end = time.monotonic() + seconds
        while True:
            while index < len(self.inbox):
                r = self.inbox[index]
                index += 1
                if isinstance(r.message, wanted) and (
                    predicate is None or predicate(r.message)  # type: ignore[operator]
                ):
                    return r
            if time.monotonic() >= end:
                return None
            self.poll(0.002)

    def wait_status(
        self,
        seconds: float,
        since: int | None = None,
        predicate: Callable[[Status], bool] | None = None,
    ) -> Status | None:
        r = self.wait_for(Status, seconds, since, predicate)
        return None if r is None else r.message  # type: ignore[return-value]

    def ack_for(self, seq: int, type_: int, seconds: float, since: int) -> Ack | None:
        r = self.wait_for(Ack, seconds, since, lambda a: a.seq == seq and a.type == type_)
        return None if r is None else r.message  # type: ignore[return-value]

    def statuses(self, since: int = 0) -> list[Status]:
        return [r.message for r in self.inbox[since:] if isinstance(r.message, Status)]

    def poses(self, since: int = 0) -> list[Pose]:
        return [r.message for r in self.inbox[since:] if isinstance(r.message, Pose)]

    def hello(self, seconds: float) -> HelloAck | None:
        mark = len(self.inbox)
        self.send(Hello())
        r = self.wait_for(HelloAck, seconds, mark)
        return None if r is None else r.message  # type: ignore[return-value]
