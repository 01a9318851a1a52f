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
