"""The emulator as a referee: every spec violation by the station it serves, with its time."""

from __future__ import annotations

from collections import Counter
from dataclasses import dataclass, field
from typing import TextIO

#: kinds a noisy line (--ber/--drop) can cause without the station being at fault
LINE_KINDS = frozenset({"bad_crc", "seq_gap"})


@dataclass(frozen=True, slots=True)
class Violation:
    time_s: float
    kind: str
    detail: str

    def line(self) -> str:
        return f"t={self.time_s:9.3f}s {self.kind}: {self.detail}"


@dataclass(slots=True)
class Referee:
    """Records violations; `strict_failures` leaves out what injected line noise explains."""

    line_noise: bool = False
    violations: list[Violation] = field(default_factory=list)
    counts: Counter[str] = field(default_factory=Counter)
    max_kept: int = 10000
    sink: TextIO | None = None  # each violation is also written here as it happens
    _last_seq: int | None = None

    def record(self, time_s: float, kind: str, detail: str) -> None:
        self.counts[kind] += 1
        if len(self.violations) < self.max_kept:
            violation = Violation(time_s, kind, detail)
            self.violations.append(violation)
            if self.sink is not None:
                self.sink.write("violation " + violation.line() + "\n")
                self.sink.flush()

    def frame_seq(self, time_s: float, seq: int, is_hello: bool) -> None:
        """SEQ must advance by one per frame; a HELLO may start a new count (a new station)."""
        last = self._last_seq
        self._last_seq = seq
        if last is None or is_hello:
            return
        gap = (seq - last - 1) & 0xFF
        if gap:
            self.record(
                time_s, "seq_gap", f"SEQ went {last} -> {seq} ({gap} frames missing or repeated)"
            )

    @property
    def strict_failures(self) -> int:
        return sum(
            n for kind, n in self.counts.items() if not (self.line_noise and kind in LINE_KINDS)
        )

    def summary(self) -> str:
        if not self.counts:
            return "referee: no violations by the station"
        parts = ", ".join(f"{kind} {n}" for kind, n in sorted(self.counts.items()))
        note = (
            " (bad_crc and seq_gap are expected under injected line noise)"
            if (self.line_noise)
            else ""
        )
        return f"referee: {sum(self.counts.values())} violations: {parts}{note}"
