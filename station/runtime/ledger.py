"""What the station believes the vehicle applied at each tick, checked against what STATUS
says it did.

Every MOTOR_CMD the stream sends is meant for one tick (the stream places them so), and the
vehicle holds it until the next one. STATUS names, for the tick it was stamped at, the last
MOTOR_CMD the vehicle took (last_cmd_seq). When that is not the frame the station believed in
effect then, the vehicle ran behind (or ahead of) the stream by that many frames: a frame
reached it late (a stalled machine, a slow serial driver) or was lost on the line. Between two
STATUS the lag is taken as small as the two allow (`lag_between`); what the vehicle applied is
estimated tick by tick from it, and the difference from the belief is handed back for the
stream to carry, as it carries the commands it knew it missed.
"""

from __future__ import annotations

import bisect
import math
from collections import deque


def lag_between(before: int, after: int, ticks_left: int) -> int:
    """The vehicle's lag at a tick between two STATUS, `ticks_left` before the later one,
    taken as small as the two allow: a lag grows by at most one a tick (a frame held), so a
    growing one is taken to have grown as late as it could; a lag shrinks at once (frames
    that come together leave only the last), so a shrinking one is taken to have shrunk just
    after the earlier STATUS. A frame one tick late thus counts for that tick alone."""
    if after == 0:
        return 0
    sign = 1 if after > 0 else -1
    base = abs(before) if before * after > 0 else 0
    if abs(after) <= base:
        return after
    return sign * max(base, abs(after) - ticks_left)


MAX_LAG = 64  # frames: more than a second behind or ahead, a link is not streaming at all


class CommandLedger:
    def __init__(self, tick_s: float, keep: int = 512) -> None:
        self.tick_s = tick_s
        self._ticks: deque[int] = deque(maxlen=keep)  # tick index each frame is meant for
        self._seqs: deque[int] = deque(maxlen=keep)
        self._commands: deque[tuple[int, ...]] = deque(maxlen=keep)
        self._last: tuple[int, int] | None = None  # (tick index, lag) of the last STATUS used
        self.mismatches = 0  # STATUS that found the vehicle on another frame than believed

    def reset(self) -> None:
        """A new source: what went before is not owed to it."""
        self._ticks.clear()
        self._seqs.clear()
        self._commands.clear()
        self._last = None

    def tick_of(self, arrival: float) -> int:
        """The index of the first tick at or after vehicle time `arrival`."""
        return math.ceil(arrival / self.tick_s - 1e-9)

    def record(self, arrival: float, seq: int, command: tuple[int, ...]) -> None:
        """A MOTOR_CMD sent, whole at the vehicle at vehicle time `arrival` (as the stream
        reckons it)."""
        tick = self.tick_of(arrival)
        if self._ticks and tick <= self._ticks[-1]:  # the same tick as the one before: it wins
            self._ticks.pop()
            self._seqs.pop()
            self._commands.pop()
        self._ticks.append(tick)
        self._seqs.append(seq)
        self._commands.append(command)

    def _believed(self, tick: int) -> int | None:
        """Position (in the ledger) of the frame believed in effect at tick `tick`."""
        i = bisect.bisect_right(self._ticks, tick) - 1
        return i if i >= 0 else None

    def _position_of(self, seq: int, near: int) -> int | None:
        """Position of the frame with SEQ `seq` nearest `near`, within MAX_LAG of it (SEQ
        wraps at 256: an older frame with the same SEQ is not the one)."""
        seqs = self._seqs
        for d in range(MAX_LAG + 1):
            for i in (near - d, near + d):
                if 0 <= i < len(seqs) and seqs[i] == seq:
                    return i
        return None

    def reconcile(self, time_ms: int, last_cmd_seq: int) -> list[int]:
        """A STATUS: what the vehicle applied beyond what the station believed, per prop,
        over the ticks since the last STATUS (zeros when it agrees)."""
        tick = round(time_ms / 1000 / self.tick_s)
        believed = self._believed(tick)
        if believed is None:
            return [0] * 6
        took = self._position_of(last_cmd_seq, believed)
        if took is None:
            return [0] * 6
        lag = believed - took
        last = self._last
        first = tick if last is None else last[0] + 1
        extra = [0] * 6
        newest = len(self._commands) - 1
        for k in range(first, tick + 1):
            lag_k = lag if last is None else lag_between(last[1], lag, tick - k)
            if lag_k == 0:
                continue
            b = self._believed(k)
            if b is None:
                continue
            a = min(max(b - lag_k, 0), newest)
            applied, meant = self._commands[a], self._commands[b]
            for j in range(6):
                extra[j] += applied[j] - meant[j]
        self._last = (tick, lag)
        if lag:
            self.mismatches += 1
        return extra
