"""One line describing the machine a benchmark ran on, for docs/benchmarks.md."""

from __future__ import annotations

import os
import platform


def describe() -> str:
    cpu = platform.processor() or platform.machine()
    try:
        with open("/proc/cpuinfo") as f:
            for line in f:
                if line.startswith("model name"):
                    cpu = line.split(":", 1)[1].strip()
                    break
    except OSError:
        pass
    return (
        f"{cpu}, {os.cpu_count()} cores, Python {platform.python_version()}, "
        f"{platform.system()} {platform.release()}"
    )


def wakeup_lateness_ms(seconds: float, period: float = 0.02, poll_s: float = 0.004) -> dict:
    """The machine's own floor for a timed loop: how late a process that does nothing else
    wakes for deadlines every `period`, sleeping until `poll_s` before each and polling the
    rest (poll_s = period: never sleeps). Run beside a jitter figure in the same run, it
    tells the machine's share of it from the program's."""
    import time

    from firmware_sim.pty_server import TickJitter  # the same percentiles as scamp-sim's

    late: list[float] = []
    start = time.monotonic()
    k = 0
    while (k + 1) * period <= seconds:
        k += 1
        deadline = start + k * period
        left = deadline - time.monotonic() - poll_s
        if left > 0:
            time.sleep(left)
        while time.monotonic() < deadline:
            pass
        late.append(time.monotonic() - deadline)
    return TickJitter(lateness=late).percentiles_ms()


def format_lateness(r: dict) -> str:
    return f"p50 {r['p50']:.3f} ms, p99 {r['p99']:.3f} ms, max {r['max']:.3f} ms over {r['n']}"


WITNESS_NAP_S = 0.0005
WITNESS_GAP_S = 0.001  # a nap this much longer than asked is a gap in the witness's run
WITNESS_NICE = -10  # (needs root; else it runs at the measured processes' own priority)


def _witness(seconds: float, conn: object, cpu: int | None = None) -> None:
    """Nap WITNESS_NAP_S at a time for `seconds` (on `cpu` alone, if given); send back each
    (start, end) of time.monotonic() during which the process did not run though it had
    asked to."""
    import contextlib
    import os
    import time

    if cpu is not None:
        os.sched_setaffinity(0, {cpu})

    # ahead of the processes measured, so that its gaps are the machine's, not theirs
    with contextlib.suppress(PermissionError):
        os.nice(WITNESS_NICE)
    gaps: list[tuple[float, float]] = []
    end = time.monotonic() + seconds
    now = time.monotonic()
    while now < end:
        time.sleep(WITNESS_NAP_S)
        woke = time.monotonic()
        if woke - now > WITNESS_NAP_S + WITNESS_GAP_S:
            gaps.append((now + WITNESS_NAP_S, woke))
        now = woke
    conn.send(gaps)  # type: ignore[attr-defined]


class StallWitness:
    """A process of its own that naps half a millisecond at a time beside a measurement and
    notes each moment it could not run: a stall of the machine as a whole (a virtual
    machine's CPUs taken away by its host) shows in it and in the program measured at once,
    a delay of the program's own does not. It runs at a higher priority than the processes
    measured (as root), so that they do not hold it up. Costs a few percent of a core."""

    def __init__(self, seconds: float, cpu: int | None = None) -> None:
        """On `cpu` alone, if given: beside a process pinned there, it sees that CPU's
        stalls (a virtual machine's CPUs are not always stalled together)."""
        import multiprocessing as mp

        ctx = mp.get_context("spawn")
        self._recv, send = ctx.Pipe(duplex=False)
        self._proc = ctx.Process(target=_witness, args=(seconds, send, cpu), daemon=True)
        self._proc.start()

    def gaps(self) -> list[tuple[float, float]]:
        """The witness's gaps, once its time is up."""
        gaps = self._recv.recv()
        self._proc.join()
        return gaps


def covered_s(start: float, end: float, gaps: list[tuple[float, float]]) -> float:
    """How much of [start, end] the gaps (sorted, not overlapping) cover, in seconds."""
    return sum(max(0.0, min(end, b) - max(start, a)) for a, b in gaps)


def own_lateness_ms(
    late_ticks: list[dict[str, float]], gaps: list[tuple[float, float]]
) -> list[float]:
    """Each late tick's lateness less the part of it the witness also could not run: what
    the program itself lost, beyond the machine's stall."""
    return [
        t["late_ms"]
        - 1000 * covered_s(t["monotonic_s"], t["monotonic_s"] + t["late_ms"] / 1000, gaps)
        for t in late_ticks
    ]
