"""The command stream: MOTOR_CMD at a fixed rate on absolute vehicle-time deadlines (no drift
over a long session), HEARTBEAT when there is nothing to command, and the jitter of every
frame sent. The rate is checked against what the link can carry."""

from __future__ import annotations

import asyncio
import contextlib
import math
from collections.abc import Callable, Iterator

import numpy as np

import protocol as p
from protocol.vehicle import clamp_command, line_rate_bytes_per_s

from .ledger import CommandLedger
from .link import VehicleLink

MOTOR_CMD_FRAME = p.OVERHEAD + 6
LINK_SHARE = 0.97  # of the line the stream may take: room for the occasional request
HEARTBEAT_HZ = 5.0
SPIN_S = 0.004  # wall seconds before a deadline spent polling instead of sleeping
ARRIVAL_MARGIN = 0.15  # of a tick: a command should reach the vehicle this long after a tick
CUTOFF_SHARE = 0.75  # of a tick: later than this after its deadline, a command misses its tick

#: the command for a deadline (unrounded values are rounded by the stream, which carries
#: what the rounding left into the next command), or None: nothing to command
CommandSource = Callable[[float], tuple[float, ...] | None]


def max_stream_rate(baud: int, tag_bytes: int = 0) -> float:
    """The highest MOTOR_CMD rate the line carries, with LINK_SHARE of it (`tag_bytes` more a
    frame in a signed session)."""
    return line_rate_bytes_per_s(baud) * LINK_SHARE / (MOTOR_CMD_FRAME + tag_bytes)


def rate_refusal(rate_hz: float, baud: int, tag_bytes: int = 0) -> str | None:
    """Why the line cannot carry a MOTOR_CMD stream at rate_hz, or None if it can: the
    stream refuses it, and a session file is refused for it before anything connects."""
    limit = max_stream_rate(baud, tag_bytes)
    if 0 < rate_hz <= limit:
        return None
    signed = " (signed: 4 bytes more a frame)" if tag_bytes else ""
    return (
        f"{rate_hz:g} Hz needs {rate_hz * (MOTOR_CMD_FRAME + tag_bytes):.0f} bytes/s{signed}; "
        f"at {baud} baud the line carries {line_rate_bytes_per_s(baud):.0f}: at most "
        f"{limit:.1f} Hz"
    )


class CommandStreamer:
    def __init__(self, link: VehicleLink, rate_hz: float = 50.0) -> None:
        tag = p.TAG_BYTES if link.signing is not None else 0
        refusal = rate_refusal(rate_hz, link.baud, tag)
        if refusal is not None:
            raise p.LinkError(f"stream rate {refusal}")
        self.link = link
        self.rate_hz = rate_hz
        self.period = 1.0 / rate_hz
        self._source: CommandSource = lambda t: None  # what to send, at each deadline
        self.last_command: tuple[int, ...] = (0,) * 6
        self.lateness: list[float] = []  # vehicle seconds each frame left after its deadline
        self.missed = 0  # deadlines skipped because the station woke more than a period late
        self.too_late = 0  # commands not sent because they would reach the vehicle after its tick
        self.sent = 0
        self._stop = asyncio.Event()
        self.t0 = 0.0
        # at time scale 1, poll the last few ms before each deadline instead of sleeping (a
        # sleeping process can wake tens of ms late; 30% of the period at most); on a faster
        # vehicle clock the vehicle, the planner (and other sessions) need the CPU more
        self.spin_s = min(SPIN_S, 0.3 * self.period) if link.clock.time_scale <= 1 else 0.0
        self._carry: list[float] = [0.0] * 6
        self.ledger: CommandLedger | None = None  # what the vehicle should be applying, per tick

    @property
    def source(self) -> CommandSource:
        """What the stream sends at each deadline: the one handed to it last."""
        return self._source

    def hand(self, source: CommandSource) -> None:
        """From the next deadline on, the stream sends what `source` says. The one way the
        source changes (a flight, an experiment, the homing, a hand flight each hand theirs
        over, and the resting one back): a new source starts owing nothing."""
        self._source = source

    @contextlib.contextmanager
    def handed(self, source: CommandSource, then: CommandSource) -> Iterator[None]:
        """The stream sends what `source` says while the block runs, and `then` after it,
        however it ends: a flight, an experiment and the homing each fly this way."""
        self.hand(source)
        try:
            yield
        finally:
            self.hand(then)

    def start_after(self, t: float) -> float:
        """The first deadline at or after vehicle time t and at least two periods from now:
        where a source handed over now can start whole."""
        return self.next_deadline(max(t, self.link.clock.now() + 2 * self.period))

    @property
    def transit_s(self) -> float:
        """Vehicle seconds a MOTOR_CMD takes on the line."""
        return MOTOR_CMD_FRAME / self.link.line_rate

    def next_deadline(self, after: float) -> float:
        """The first deadline of the stream's grid at or after vehicle time `after`."""
        return self.t0 + math.ceil((after - self.t0) / self.period - 1e-9) * self.period

    def stop(self) -> None:
        self._stop.set()

    def tick_aligned_start(self) -> float:
        """The first deadline, placed on the vehicle's tick grid so that each command reaches
        the vehicle just after a tick and is applied at the next one, whatever the jitter
        up to most of a tick (a command that straddles a tick would slip by one)."""
        clock = self.link.clock
        info = self.link.info
        if info is None or not clock.synced or not info.tick_hz:
            return clock.now()
        tick = 1.0 / info.tick_hz
        lead = self.transit_s + tick - ARRIVAL_MARGIN * tick
        now = clock.now()
        return math.ceil((now + lead) / tick) * tick - lead

    def cutoff(self) -> float:
        """Vehicle seconds after its deadline past which a command would reach the vehicle
        after the tick it was meant for (only when one command serves each tick)."""
        info = self.link.info
        if info is None or not info.tick_hz or self.period > 1.01 / info.tick_hz:
            return math.inf
        return CUTOFF_SHARE / info.tick_hz

    async def run(self) -> None:
        """Stream until stopped. A command the vehicle will not get in time (the station
        woke too late for its tick, or more than a period late) is not sent: the vehicle
        holds the last one instead, and what that holding gives too much or too little is
        carried into the next command sent, so that the sum of the commands, which the
        props' lag turns into motion, stays what the script asks (until the source changes:
        a Level 2 switch zeroes at once)."""
        clock = self.link.clock
        self.t0 = self.tick_aligned_start()
        cutoff = self.cutoff()
        k = 0
        beat_every = max(1, round(self.rate_hz / HEARTBEAT_HZ))
        idle = 0
        source_seen = self.source
        while not self._stop.is_set() and self.link.error is None:
            deadline = self.t0 + k * self.period
            await clock.sleep_until(deadline, self.spin_s)
            if self.ledger is None:
                self._open_ledger()
            late = clock.now() - deadline
            self.lateness.append(late)
            source = self.source
            if source is not source_seen:
                source_seen = source
                self._owe_nothing()
            command = source(deadline)
            if command is None:
                self._owe_nothing()
                if idle % beat_every == 0:
                    self.link.send(p.Heartbeat())
                idle += 1
            elif late > cutoff and k > 0:
                self.too_late += 1
                self._hold_instead(command)
            else:
                idle = 0
                self._send(command)
            k += 1
            behind = int((clock.now() - self.t0) / self.period) - k
            if behind > 0:  # fell more than a period behind: skip, never burst
                if command is not None:
                    for j in range(k, k + behind):
                        skipped = source(self.t0 + j * self.period)
                        if skipped is not None:
                            self._hold_instead(skipped)
                self.missed += behind
                k += behind

    def _open_ledger(self) -> None:
        """Once the vehicle's tick and clock are known, keep a ledger of what it applies."""
        info = self.link.info
        if info is not None and info.tick_hz and self.link.clock.synced:
            self.ledger = CommandLedger(1.0 / info.tick_hz)
            self.link.add_listener(self._on_message)

    def _owe_nothing(self) -> None:
        self._carry[:] = [0] * 6
        if self.ledger is not None:
            self.ledger.reset()

    def _send(self, command: tuple[float, ...]) -> None:
        carry = self._carry
        want = [c + e for c, e in zip(command, carry, strict=True)]
        sent = tuple(clamp_command(w) for w in want)
        carry[:] = [w - s for w, s in zip(want, sent, strict=True)]
        seq = self.link.send(p.MotorCmd(sent))
        if self.ledger is not None:
            self.ledger.record(self.link.clock.now() + self.transit_s, seq, sent)
        self.last_command = sent
        self.sent += 1

    def _on_message(self, msg: p.Message, vt: float) -> None:
        """STATUS tells which command the vehicle was applying: what it applied beyond what
        the stream believed (a frame late or lost) is taken off what the next ones carry."""
        if self.ledger is None or not isinstance(msg, p.Status) or msg.mode is not p.Mode.ARMED:
            return
        extra = self.ledger.reconcile(msg.time_ms, msg.last_cmd_seq)
        if any(extra):
            self._carry[:] = [e - x for e, x in zip(self._carry, extra, strict=True)]

    def _hold_instead(self, command: tuple[float, ...]) -> None:
        """The vehicle holds the last command where `command` was meant: carry the difference."""
        carry = self._carry
        carry[:] = [e + c - h for e, c, h in zip(carry, command, self.last_command, strict=True)]

    def jitter_ms(self) -> dict[str, float]:
        if not self.lateness:
            return {"p50": 0.0, "p99": 0.0, "max": 0.0, "n": 0}
        x = np.array(self.lateness) * 1000.0
        return {
            "p50": float(np.percentile(x, 50)),
            "p99": float(np.percentile(x, 99)),
            "max": float(x.max()),
            "n": len(x),
            "missed": self.missed,
            "too_late": self.too_late,
            "vehicle_off_stream": 0 if self.ledger is None else self.ledger.mismatches,
        }
