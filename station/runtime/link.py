"""The station's link to the vehicle, on asyncio and pyserial-asyncio-fast.

Opens any pyserial port name (device, pty, spy://, socket://, rfc2217://: `ports.py`), says
HELLO and adopts what HELLO_ACK reports (version checked; tick rate, calibration, watchdog
and time scale adopted), arms and disarms with ACK and timeout, and runs a reader task that
feeds the protocol decoder and hands every typed message to its listeners. A vehicle that
stays silent too long, a port that closes, or a wrong protocol version is a LinkError;
closing commands the motors to zero while the link still allows it, and closes the frame
log cleanly.
"""

from __future__ import annotations

import asyncio
import contextlib
import errno
import time
from collections.abc import Callable
from dataclasses import dataclass, field

import serial

import protocol as p
from protocol.out_of_band import OutOfBandSplitter
from protocol.vehicle import DEFAULT_BAUD, Calibration, line_rate_bytes_per_s
from scamp_cli.keys import SigningKey
from scamp_cli.ports import open_error_reason

from .clock import LockstepClock, VehicleClock
from .frame_log import FrameLog
from .lockstep import LockstepStats, Stepper, running_lockstep_loop
from .ports import open_port
from .signing import StationSigning

Listener = Callable[[p.Message, float], None]
Received = p.Message | p.Undecodable  # what a waiter may be handed
#: what a wire listener is handed for each in-band frame, either way: direction ("tx" or
#: "rx"), SEQ, the message, vehicle time, the frame's bytes
WireListener = Callable[[str, int, Received, float, bytes], None]

DEFAULT_SILENCE_S = 1.5  # vehicle seconds without a frame before the link is declared lost
ANSWER_TIMEOUT_S = 1.0  # vehicle seconds to wait for an ACK
REQUEST_ATTEMPTS = 3
ENGAGE_TIMEOUT_S = 2.0  # wall seconds for a vehicle to answer SIM_LOCKSTEP
DEFAULT_PLAN_S = 0.5  # vehicle seconds a plan costs in lockstep, unless the session says
#: which clock a link runs on: lockstep wherever the vehicle offers it (the embedded
#: scamp-sim does), lockstep or nothing, or real time whatever the vehicle offers
CLOCK_CHOICES = ("auto", "lockstep", "real-time")


class NoAnswer(p.LinkTimeoutError):
    """One request went unanswered in time; the link itself may be fine, so it can be asked
    again. A link that failed (silence, a closed port) raises its own LinkError instead."""


@dataclass
class LinkStats:
    frames_sent: int = 0
    frames_received: int = 0
    undecodable: int = 0
    bytes_received: int = 0
    started: float = field(default_factory=time.monotonic)

    def as_dict(self, decoder: p.Decoder) -> dict[str, object]:
        elapsed = max(1e-9, time.monotonic() - self.started)
        return {
            "frames_sent": self.frames_sent,
            "frames_received": self.frames_received,
            "lost": decoder.lost,
            "crc_errors": decoder.crc_errors,
            "dropped_bytes": decoder.dropped,
            "undecodable": self.undecodable,
            "rx_frames_per_s_wall": round(self.frames_received / elapsed, 2),
        }


def _read_failure(err: Exception) -> str:
    """Why a read failed, in words: a pty whose other end closed reads as EIO, or as
    pyserial's "readiness to read but returned no data"."""
    text = str(err)
    eio = getattr(err, "errno", None) == errno.EIO or f"[Errno {errno.EIO}]" in text
    if "returned no data" in text or eio:  # pyserial words it either way
        return "the vehicle's side of the port closed (its process ended, or it was unplugged)"
    return str(err)


def _is_hello_ack(m: Received) -> bool:
    """A HELLO_ACK, or a frame of that type the decoder could not read."""
    return isinstance(m, p.HelloAck) or (
        isinstance(m, p.Undecodable) and m.frame.type == p.MsgType.HELLO_ACK
    )


class VehicleLink:
    """`lockstep`: the link may engage lockstep (docs/protocol.md) on a vehicle that offers
    it, and then reads lockstep's out-of-band frames; it is engaged by `engage()`.

    Why one class of some 30 methods: its jobs (meeting the vehicle, requests and their
    answers, dispatch to listeners, lockstep's grants, signing, the counters) all turn on the
    one port and the one decoder, in one order. A frame read is verified (signing), held
    until the vehicle's SIM_CLOCK says when it arrived (lockstep), stamped on the clock,
    counted, logged, handed to the request waiting for it and then to every listener; a frame
    written takes the next SEQ, is signed, logged, counted, and in lockstep goes out with the
    next grant. Split by job, each part would need the others' state (the waiters, the
    outbox, the stepper, the SEQ counter) at every step. What stands apart does: the clock
    (`clock.py`), lockstep's loop and stepper (`lockstep.py`), signing (`signing.py`), the
    frame log (`frame_log.py`), the ports (`ports.py`) and the stats (`LinkStats`)."""

    def __init__(
        self,
        port: str,
        baud: int = DEFAULT_BAUD,
        frame_log: FrameLog | None = None,
        silence_s: float = DEFAULT_SILENCE_S,
        lockstep: bool = False,
        key: SigningKey | None = None,
    ) -> None:
        self.port = port
        self.baud = baud
        self.line_rate = line_rate_bytes_per_s(baud)
        self.clock = VehicleClock()
        self.log = frame_log or FrameLog(None)
        self.silence_s = silence_s
        self.seq = p.SeqCounter()
        self.stream = p.MessageDecoder()
        # with a key, a signed session only (docs/protocol.md): every frame signed and verified
        self.signing = StationSigning(key) if key is not None else None
        self.stats = LinkStats()
        self.info: p.HelloAck | None = None
        self.calibration = Calibration()
        self.status: p.Status | None = None
        self.pose: p.Pose | None = None
        self.error: p.LinkError | None = None
        self._listeners: list[Listener] = []
        self._wire_listeners: list[WireListener] = []
        # a second framer over the same bytes from the start, for wire listeners: each
        # frame's own bytes, one for each message the stream decoder returns (same rules)
        self._tap = p.Decoder()
        self._waiters: list[tuple[Callable[[Received], bool], asyncio.Future[Received]]] = []
        self._reader: asyncio.StreamReader | None = None
        self._writer: asyncio.StreamWriter | None = None
        self._tasks: list[asyncio.Task[None]] = []
        self._last_rx = 0.0
        self.closed = asyncio.Event()  # closed by the station, or failed
        self._shut = False  # closed by the station
        self.splitter = OutOfBandSplitter() if lockstep else None
        self.stepper: Stepper | None = None  # while engaged in lockstep
        self._stepped: Stepper | None = None  # the one that was, once disengaged
        # in lockstep, frames written since the last grant: the vehicle's clock stands still
        # until the next one, which takes them in the same write (one pty write, not two)
        self._outbox: list[bytes] = []
        # in lockstep, what came in since the last grant, handed on when SIM_CLOCK says when:
        # each message, its wire bytes and (signed) its payload as version 1 carries it
        self._arrived: list[tuple[Received, bytes, bytes | None]] = []

    @property
    def engaged(self) -> bool:
        return self.stepper is not None

    # opening -------------------------------------------------------------------------
    async def open(self) -> None:
        try:
            self._reader, self._writer = await open_port(self.port, self.baud)
        except (serial.SerialException, OSError, ValueError) as err:
            raise p.LinkError(f"cannot open {self.port}: {open_error_reason(err)}") from err
        with contextlib.suppress(Exception):
            self._writer.transport.serial.reset_input_buffer()  # type: ignore[attr-defined]
        self._last_rx = asyncio.get_running_loop().time()
        self._tasks = [
            asyncio.create_task(self._read_loop(), name="scamp-reader"),
            asyncio.create_task(self._silence_watch(), name="scamp-silence"),
        ]

    async def handshake(self, timeout_s: float = 2.0) -> p.HelloAck:
        """HELLO (HELLO_SIGNED with a key); check the version; adopt tick rate, calibration,
        watchdog and time scale."""
        signing = self.signing
        for _attempt in range(3):
            try:
                if signing is not None:
                    msg = await self._signed_hello(signing, timeout_s)
                else:
                    msg = await self.send_and_wait(p.Hello(), _is_hello_ack, timeout_s, wall=True)
            except NoAnswer:
                continue
            if isinstance(msg, p.Undecodable):
                raise p.LinkError(
                    f"vehicle's HELLO_ACK cannot be read ({msg.error}): "
                    f"it may speak another protocol version than {p.PROTOCOL_VERSION}"
                )
            assert isinstance(msg, p.HelloAck)
            if msg.protocol_version != p.PROTOCOL_VERSION:
                raise p.LinkError(
                    f"vehicle speaks protocol version {msg.protocol_version}, "
                    f"this station {p.PROTOCOL_VERSION}"
                )
            self.info = msg
            self.clock.set_time_scale(msg.time_scale)
            self.calibration = Calibration(msg.rot_units_per_rad_s, msg.trans_units_per_m_s)
            return msg
        if signing is not None:
            raise signing.refused(self.port, None)
        heard = self.stats.bytes_received
        if heard and not self.stats.frames_received:
            raise p.LinkTimeoutError(
                f"no HELLO_ACK from {self.port} in 3 tries: it sent {heard:,} bytes, none of "
                f"them a SCAMP frame (not a SCAMP vehicle, or not at {self.baud} baud)"
            )
        raise p.LinkTimeoutError(f"no HELLO_ACK from {self.port} in 3 tries")

    async def _signed_hello(self, signing: StationSigning, timeout_s: float) -> Received:
        """HELLO_SIGNED, and the vehicle's HELLO_ACK inside its HELLO_ACK_SIGNED once its
        tag verifies; a refusal (ACK DENIED or UNKNOWN_TYPE, or a tag that does not verify)
        is SigningRefused: nothing moves."""

        def answer(m: Received) -> bool:
            if isinstance(m, p.HelloAckSigned):
                return True
            if isinstance(m, p.Ack):
                return m.type == p.MsgType.HELLO_SIGNED
            return isinstance(m, p.Undecodable) and m.frame.type == p.MsgType.HELLO_ACK_SIGNED

        msg = await self.send_and_wait(signing.hello(), answer, timeout_s, wall=True)
        if isinstance(msg, p.HelloAckSigned):
            return msg.hello_ack
        raise signing.refused(self.port, msg)

    async def meet(
        self, embedded: bool, clock: str = "auto", plan_s: float = DEFAULT_PLAN_S
    ) -> p.HelloAck:
        """HELLO, on the clock chosen (CLOCK_CHOICES): an `embedded` vehicle (a scamp-sim
        the station started to offer lockstep) engaged in lockstep at once; a vehicle on a
        port met in real time first, and engaged where its HELLO_ACK offers lockstep and the
        choice allows."""
        if embedded and clock != "real-time":
            await self.engage(plan_s)
        info = await self.handshake()
        if self.engaged and not info.lockstep:
            raise p.LinkError(
                f"{info.firmware_id!r} took SIM_LOCKSTEP but its HELLO_ACK does not offer "
                "lockstep (flags bit 1): it does not follow docs/protocol.md"
            )
        if not self.engaged and clock != "real-time":
            if info.lockstep:
                await self.engage(plan_s)
                info = await self.handshake()
            elif clock == "lockstep":
                raise p.LinkError(
                    f"vehicle {info.firmware_id!r} on {self.port} does not offer lockstep "
                    "(its HELLO_ACK flags bit 1 is clear): run it with --clock auto or "
                    "real-time"
                )
        return info

    async def engage(self, plan_s: float = DEFAULT_PLAN_S) -> None:
        """Engage lockstep: the vehicle restarts at time 0 and from then on runs only on the
        time this station's loop grants it (a LockstepLoop), which then runs on the
        vehicle's clock. A vehicle that does not offer it answers in band: a LinkError."""
        loop = running_lockstep_loop()
        if loop is None:
            raise p.LinkError("lockstep needs the station's LockstepLoop (see docs/station.md)")
        if self.splitter is None or self._writer is None:
            raise p.LinkError("this link was not opened for lockstep")
        # the vehicle answers SIM_CLOCK; one that does not offer lockstep answers in band
        answer = await self.send_and_wait(
            p.SimLockstep(True),
            lambda m: (
                isinstance(m, p.SimClock)
                or (isinstance(m, p.Ack) and m.type == p.MsgType.SIM_LOCKSTEP)
            ),
            ENGAGE_TIMEOUT_S,
            wall=True,
        )
        if not isinstance(answer, p.SimClock):
            result = answer.result.name if isinstance(answer, p.Ack) else "?"
            raise p.LinkError(
                f"vehicle on {self.port} does not offer lockstep: it answered SIM_LOCKSTEP "
                f"with {result}"
            )
        if self.error is not None:
            raise self.error
        # the vehicle restarted: its SEQ begins again, it sent what came before to nobody,
        # and a frame it had begun before (a STATUS cut by the restart) never ends
        self.stream.decoder.forget_seq(p.Direction.VEHICLE_TO_STATION)
        self.stream.decoder.forget_partial()
        self._tap.forget_partial()
        self.status = self.pose = None
        self.stepper = Stepper(loop, self._write_with_grant, self._fail)
        self.clock = LockstepClock(plan_s, loop)
        loop.engage(self.stepper, answer.time_s)
        self._last_rx = loop.time()
        # a watch started on the wall clock would wake at a time that depends on how long
        # the engaging took: it starts again on the vehicle's
        for task in self._tasks:
            if task.get_name() == "scamp-silence":
                task.cancel()
        self._tasks = [t for t in self._tasks if t.get_name() != "scamp-silence"]
        self._tasks.append(asyncio.create_task(self._silence_watch(), name="scamp-silence"))

    def _write_with_grant(self, grant: bytes) -> None:
        """A grant, after what was written since the last one. A port already closed
        fails the link at once: no answer can come."""
        if self._writer is None or self._writer.is_closing():
            self._fail(p.LinkError(f"{self.port} is closed"))
            return
        outbox = self._outbox
        self._writer.write(b"".join((*outbox, grant)) if outbox else grant)
        outbox.clear()

    def _disengage(self) -> None:
        if self.stepper is not None:
            loop = self.stepper.loop
            self._stepped, self.stepper = self.stepper, None
            self._stepped.let_go()
            loop.disengage()
        if self._outbox and self._writer is not None and not self._writer.is_closing():
            self._writer.write(b"".join(self._outbox))
        self._outbox.clear()

    def lockstep_stats(self) -> LockstepStats | None:
        """How the vehicle was granted its time, while this link was engaged (None: never)."""
        stepper = self.stepper or self._stepped
        return stepper.stats() if stepper is not None else None

    # sending ---------------------------------------------------------------------------
    def send(self, message: p.Message) -> int:
        if self.error is not None:
            raise self.error
        return self._write(message)

    def _write(self, message: p.Message) -> int:
        if self._writer is None or self._writer.is_closing():
            raise p.LinkError(f"{self.port} is closed")
        if p.is_out_of_band(message.TYPE):  # no SEQ number, not in the frame log
            self._writer.write(message.to_frame(0))
            return 0
        signing = self.signing
        if signing is not None and signing.in_session:
            assert signing.sender is not None
            seq = self.seq.take()
            payload = message.pack()
            wire = signing.sender.sign(seq, int(message.TYPE), payload)
        else:
            seq, wire = self.seq.frame(message)
            payload = None
        if self.stepper is not None:
            self._outbox.append(wire)
        else:
            self._writer.write(wire)
        self.stats.frames_sent += 1
        self._on_wire("tx", seq, message, self.clock.now(), wire, payload)
        return seq

    async def send_and_wait(
        self,
        message: p.Message,
        match: Callable[[Received], bool],
        timeout_s: float = ANSWER_TIMEOUT_S,
        wall: bool = False,
    ) -> Received:
        """Send, then wait for the first message `match` accepts (timeout in vehicle s; in
        loop seconds with `wall`)."""
        future: asyncio.Future[Received] = asyncio.get_running_loop().create_future()
        entry = (match, future)
        self._waiters.append(entry)
        try:
            self.send(message)
            delay = timeout_s if wall else self.clock.timeout(timeout_s)
            # asyncio.timeout, not wait_for: on Python 3.11 wait_for returns an answer that
            # came in the same turn as a Ctrl-C and loses the cancellation (CPython gh-86296)
            async with asyncio.timeout(delay):
                return await future
        except p.LinkError:  # the link failed (silence, port closed): that error, as it is
            raise
        except TimeoutError:
            raise NoAnswer(f"no answer to {message.TYPE.name} within {timeout_s:g} s") from None
        finally:
            if entry in self._waiters:
                self._waiters.remove(entry)

    async def next_poses(
        self, count: int, timeout_s: float, stamped_from: float | None = None
    ) -> list[p.Pose]:
        """The next `count` POSEs stamped from now on (the vehicle must be sending POSE), or
        from vehicle time `stamped_from` (of those still to come in), each within
        `timeout_s` of vehicle time; the HEARTBEAT that asks for each keeps the watchdog
        fed meanwhile."""
        after = self.clock.now() - 1e-3 if self.clock.synced else -1.0
        if stamped_from is not None and self.clock.synced:
            after = stamped_from
        poses: list[p.Pose] = []
        for _ in range(count):

            def stamped_after(m: Received, after: float = after) -> bool:
                return isinstance(m, p.Pose) and m.time_ms / 1000.0 >= after

            msg = await self.send_and_wait(p.Heartbeat(), stamped_after, timeout_s=timeout_s)
            assert isinstance(msg, p.Pose)
            poses.append(msg)
            after = msg.time_ms / 1000.0 + 1e-3
        return poses

    async def request(
        self,
        message: p.Message,
        timeout_s: float = ANSWER_TIMEOUT_S,
        attempts: int = REQUEST_ATTEMPTS,
    ) -> p.Ack:
        """Send a frame that is answered by ACK and return the ACK (any result). A lost frame
        or a lost ACK (a noisy line) is sent again, with a new SEQ: every request of
        docs/protocol.md can be repeated without harm."""
        type_ = int(message.TYPE)
        for attempt in range(1, attempts + 1):
            seq_next = self.seq.next_seq

            def answers(m: Received, seq: int = seq_next) -> bool:
                return isinstance(m, p.Ack) and m.seq == seq and m.type == type_

            try:
                ack = await self.send_and_wait(message, answers, timeout_s)
            except NoAnswer:
                if attempt == attempts:
                    raise
                continue
            assert isinstance(ack, p.Ack)
            return ack
        raise AssertionError("unreachable")

    async def expect_ok(self, message: p.Message) -> None:
        ack = await self.request(message)
        if ack.result is not p.Result.OK:
            raise p.LinkError(f"vehicle answered {message.TYPE.name} with {ack.result.name}")

    async def arm(self) -> None:
        await self.expect_ok(p.Arm(True))

    async def disarm(self) -> None:
        await self.expect_ok(p.Arm(False))

    async def set_rates(self, status_ms: int, pose_ms: int) -> None:
        """The vehicle's STATUS and POSE periods (SET_RATE, each ACKed; 0: off)."""
        await self.expect_ok(p.SetRate(p.MsgType.STATUS, status_ms))
        await self.expect_ok(p.SetRate(p.MsgType.POSE, pose_ms))

    # receiving -------------------------------------------------------------------------
    def add_listener(self, listener: Listener) -> None:
        self._listeners.append(listener)

    def remove_listener(self, listener: Listener) -> None:
        self._listeners.remove(listener)

    def add_wire_listener(self, listener: WireListener) -> None:
        """`listener` is handed every in-band frame sent or received, with its bytes, as the
        frame log records it (a recorder's raw wire channel)."""
        self._wire_listeners.append(listener)

    async def _read_loop(self) -> None:
        assert self._reader is not None
        loop = asyncio.get_running_loop()
        try:
            while True:
                data = await self._reader.read(4096)
                if not data:
                    self._fail(p.LinkError(f"{self.port} closed by the vehicle side"))
                    return
                self.stats.bytes_received += len(data)
                if self.splitter is None:
                    self._take_in(data, loop.time())
                    continue
                for piece in self.splitter.feed(data):
                    if isinstance(piece, bytes):
                        self._take_in(piece, loop.time())
                    else:
                        self._out_of_band(piece)
        except (serial.SerialException, OSError) as err:
            self._fail(p.LinkError(f"{self.port}: {_read_failure(err)}"))
        except Exception as err:  # the station's own fault: said as such, not as silence
            self._fail(p.LinkError(f"the station's reader failed ({type(err).__name__}: {err})"))

    def _take_in(self, data: bytes, now: float) -> None:
        """In-band bytes: in lockstep they came in while the vehicle ran a grant, and are
        handed on once its SIM_CLOCK says where its clock stands."""
        raw = self._tap.feed_raw(data)
        payloads: list[bytes | None]
        if self.signing is not None:
            messages, raw, payloads = self._verified(self.stream.decoder.feed(data), raw)
        else:
            messages = self.stream.feed(data)
            payloads = [None] * len(messages)
        if self.stepper is not None:
            self._arrived += zip(messages, raw, payloads, strict=True)
            return
        self._last_rx = now
        for msg, wire, payload in zip(messages, raw, payloads, strict=True):
            self._dispatch(msg, now, wire, payload)

    def _verified(
        self, frames: list[p.Frame], raw: list[bytes]
    ) -> tuple[list[Received], list[bytes], list[bytes | None]]:
        """A signed session's frames, each verified and decoded; one that fails goes to the
        frame log as such (nothing recorded is lost) and no further. A HELLO_ACK_SIGNED that
        fails wakes the handshake, which says so."""
        signing = self.signing
        assert signing is not None
        messages: list[Received] = []
        kept: list[bytes] = []
        payloads: list[bytes | None] = []
        for frame, wire in zip(frames, raw, strict=True):
            taken = signing.incoming(frame)
            if taken is None:
                failed = p.Undecodable(frame, p.ProtocolError("authentication failure"))
                self._on_wire("rx", frame.seq, failed, self.clock.now(), wire)
                if frame.type == p.MsgType.HELLO_ACK_SIGNED:
                    self._answer_waiters(failed)
                continue
            try:
                messages.append(p.decode(taken))
            except p.ProtocolError as err:
                messages.append(p.Undecodable(taken, err))
            kept.append(wire)
            payloads.append(taken.payload)
        return messages, kept, payloads

    def _out_of_band(self, frame: p.Frame) -> None:
        """A SIM_CLOCK: the vehicle's answer to SIM_LOCKSTEP or to a grant. Anything else
        out of band (a frame that cannot be read, or one that is the station's to send) is
        counted and survived, like any malformed frame; were it a grant's answer, the
        grant's watchdog names the silence."""
        try:
            msg = p.decode(frame)
        except p.ProtocolError as err:
            self._undecodable(p.Undecodable(frame, err))
            return
        if not isinstance(msg, p.SimClock):
            wrong = p.ProtocolError(f"{msg.TYPE.name} from the vehicle: it is the station's")
            self._undecodable(p.Undecodable(frame, wrong))
            return
        if self.stepper is None:  # engaging (or a grant's answer after the link failed)
            self._answer_waiters(msg)
            return
        self.stepper.reached(msg)
        now = self.stepper.loop.time() if self.stepper is not None else msg.time_s
        arrived, self._arrived = self._arrived, []
        if arrived:
            self._last_rx = now
        for m, wire, payload in arrived:
            self._dispatch(m, now, wire, payload)

    def _on_wire(
        self,
        direction: str,
        seq: int,
        msg: Received,
        vt: float,
        wire: bytes,
        payload: bytes | None = None,
    ) -> None:
        """An in-band frame sent or received: into the frame log and to each wire listener.
        `payload`: the message's as version 1 carries it, where `wire` is signed (else it is
        the wire frame's own)."""
        if payload is None:
            payload = wire[p.HEADER_SIZE : -p.CRC_SIZE]
        self.log.write(direction, seq, msg, vt, payload)
        for listener in self._wire_listeners:
            listener(direction, seq, msg, vt, wire)

    def _undecodable(self, msg: p.Undecodable) -> None:
        self.stats.undecodable += 1
        self._on_wire("rx", msg.frame.seq, msg, self.clock.now(), msg.frame.to_bytes())

    def _dispatch(
        self, msg: Received, received_at: float, wire: bytes, payload: bytes | None = None
    ) -> None:
        if isinstance(msg, p.Undecodable):  # counted and survived, never fatal
            self._undecodable(msg)
            self._answer_waiters(msg)  # the handshake names a HELLO_ACK it cannot read
            return
        self.stats.frames_received += 1
        if isinstance(msg, (p.Status, p.Pose)):
            # stamped when queued; it then took its own length on the line to arrive
            on_line_ms = 1000.0 * (p.OVERHEAD + msg.STRUCT.size) / self.line_rate
            self.clock.observe(round(msg.time_ms + on_line_ms), received_at)
            if isinstance(msg, p.Status):
                self.status = msg
            else:
                self.pose = msg
        vt = self.clock.now()
        self._on_wire("rx", wire[3], msg, vt, wire, payload)  # SYNC1 SYNC2 LEN SEQ
        self._answer_waiters(msg)
        for listener in self._listeners:
            listener(msg, vt)

    def _answer_waiters(self, msg: Received) -> None:
        for match, future in list(self._waiters):
            if not future.done() and match(msg):
                future.set_result(msg)

    async def _silence_watch(self) -> None:
        """The link is lost when the vehicle says nothing for silence_s of vehicle time (in
        real time with an allowance: a busy machine can hold a process back longer than
        that at a high time scale). In real time it looks every 50 ms (the time scale may be
        adopted meanwhile); in lockstep it wakes only when the silence could be over."""
        loop = asyncio.get_running_loop()
        while self.error is None:
            limit = self.clock.wall_delay(self.silence_s) + self.clock.stall_allowance_s
            left = self._last_rx + limit - loop.time()
            if left > 0:
                await asyncio.sleep(left if self.stepper is not None else 0.05)
                continue
            heard = self.stats.frames_received + self.stats.undecodable + self.stats.bytes_received
            self._fail(
                p.LinkTimeoutError(
                    f"vehicle silent for more than {self.silence_s:g} s (vehicle time)"
                    if heard
                    else f"nothing answered on {self.port}: no vehicle there, or not one that "
                    "speaks the SCAMP link"
                )
            )

    def _fail(self, error: p.LinkError) -> None:
        if self.error is None:
            self.error = error
            self._disengage()  # nothing to grant to: timers run on the wall clock again
            for _, future in self._waiters:
                if not future.done():
                    future.set_exception(error)
            self.closed.set()

    # closing -----------------------------------------------------------------------------
    def counters(self) -> dict[str, object]:
        counts = self.stats.as_dict(self.stream.decoder)
        signing = self.signing
        if signing is not None:  # loss counts delivered frames only (docs/protocol.md)
            counts["lost"] = signing.receiver.lost if signing.receiver is not None else 0
            counts["auth_failures"] = signing.auth_failures
        return counts

    async def close(self, zero_motors: bool = True, leave_lockstep: bool = True) -> None:
        """Zero the props and disarm while the link allows it, then close port and log. An
        engaged vehicle is let go back to real time (`leave_lockstep`), or left standing
        still where the session ended (the station's own embedded vehicle, which it stops
        next: its truth log then ends where the session did). Closing twice does nothing."""
        if self._shut:
            return
        self._shut = True
        if zero_motors:
            await self._zero_motors()
        if self.stepper is not None and self._writer is not None:
            if leave_lockstep:
                with contextlib.suppress(Exception):
                    self._write(p.SimLockstep(False))
            self._disengage()
        for task in self._tasks:
            task.cancel()
        for task in self._tasks:
            with contextlib.suppress(asyncio.CancelledError, Exception):
                await task
        if self._writer is not None:
            with contextlib.suppress(Exception):
                await self._writer.drain()
            self._writer.close()
            # the port closed before the link says it is: an in-process vehicle (sim://)
            # writes its summary as its port closes, and the session reads it next
            with contextlib.suppress(Exception):
                async with asyncio.timeout(2.0):
                    await self._writer.wait_closed()
        self.log.close()
        self.closed.set()

    async def _zero_motors(self) -> None:
        """MOTOR_CMD zero, then disarm, awaiting the ACK. A vehicle that fell silent (stalled,
        or a link that carries one way only) may still hear: then both are sent anyway, as
        long as the port takes them, without waiting for an answer that will not come."""
        if self._writer is None or self._writer.is_closing():
            return
        with contextlib.suppress(p.LinkError, OSError):
            if self.error is None:
                self.send(p.MotorCmd((0,) * 6))
                async with asyncio.timeout(self.clock.timeout(1) + 0.3):
                    await self.request(p.Arm(False))
                return
            self._write(p.MotorCmd((0,) * 6))
            self._write(p.Arm(False))
            async with asyncio.timeout(1.0):
                await self._writer.drain()
