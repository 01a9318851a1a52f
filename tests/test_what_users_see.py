"""What a session prints says what is so: a check's name says what it checks and its limit
is printed beside it from the one figure the file gives; in lockstep there is no stream
jitter or time scale to report, and the lines say what there is instead."""

from __future__ import annotations

import re
from dataclasses import replace
from pathlib import Path

from station.runtime.clock import ClockRecord
from station.session.records.outputs import summary_lines
from station.session.spec.bundled_files import bundled
from station.session.spec.config import load
from station.session.spec.result import CheckOutcome, SessionResult
from tests.session_helpers import park_yaw_failure_in


def test_no_bundled_check_name_quotes_a_figure() -> None:
    """A figure in a name ("about 180 (the paper: +-10)") is a second copy of the limit,
    free to disagree with it: the limit is printed beside the name from the check itself."""
    for name, path in bundled("sessions").items():
        for check in load(path).checks:
            assert not re.search(r"\d", check.name), f"{name}: {check.name!r}"


def test_a_check_line_prints_the_limit_the_file_gives() -> None:
    session = load(bundled("sessions")["tank-experiment"])
    yaw = next(c for c in session.checks if c.kind == "yaw_deg")
    result = SessionResult(
        "tank-experiment",
        "sim://",
        Path("."),
        ok=True,
        checks=(CheckOutcome(yaw.name, "yaw_deg", 164.1, "180 +- 20", True),),
    )
    (line,) = [ln for ln in summary_lines(result) if ln.startswith("PASS ")]
    assert line == f"PASS {yaw.name}: 164.1 (limit {yaw.expected:g} +- {yaw.tolerance:g})"


def test_lockstep_says_its_clock_and_no_jitter() -> None:
    base = SessionResult(
        "park", "sim://", Path("."), ok=True, jitter_ms={"p50": 0.0, "p99": 0.0, "max": 0.0}
    )
    lockstep = summary_lines(replace(base, clock=ClockRecord("lockstep", vehicle_s=19.46)))
    assert not any("jitter (" in ln and "ms" in ln for ln in lockstep), lockstep
    assert (
        "clock: lockstep, 19.5 s of vehicle time; every command sent on its tick (no stream "
        "jitter in lockstep)"
    ) in lockstep
    paced = summary_lines(
        replace(
            base,
            clock=ClockRecord("real-time", time_scale=4.0),
            jitter_ms={"p50": 0.1, "p99": 2.5, "max": 9.0},
        )
    )
    assert "stream jitter (vehicle time, real time x4): p50 0.10 ms, p99 2.50 ms, max 9.00 ms" in (
        paced
    )


def test_a_current_finer_than_whole_mm_s_is_said_as_it_is_flown(tmp_path) -> None:
    """SIM_CURRENT carries whole mm/s (the spec's 3 x i16): a file's 0.4 mm/s is flown as 0,
    and the session says so as it starts rather than flying other water in silence (here a
    current physics forbids, so that the run ends at the switch)."""
    run, summary = park_yaw_failure_in(tmp_path, "[0.4, 25.4, 0]")
    assert run.returncode == 4, run.stdout + run.stderr
    assert (
        "the current (0.40, 25.40, 0.00) mm/s is flown as (0, 25, 0) mm/s: SIM_CURRENT carries "
        "whole mm/s (docs/protocol.md)"
    ) in run.stdout, run.stdout
    assert summary["ended"] == "infeasible"


def test_the_demo_points_at_pictures_only_where_matplotlib_draws_them(monkeypatch) -> None:
    """The demo's last line says where to look: session.png and path.png with matplotlib
    installed; from a plain `pip install .` there are none, and it says why and how to get
    them instead of pointing at files that are not there."""
    import importlib.util

    from station.commands.run import where_to_look

    assert "each session folder has session.png" in where_to_look()
    real_find_spec = importlib.util.find_spec

    def without_matplotlib(name: str, *args: object, **kwargs: object) -> object:
        return None if name == "matplotlib" else real_find_spec(name, *args, **kwargs)

    monkeypatch.setattr(importlib.util, "find_spec", without_matplotlib)
    line = where_to_look()
    assert "session.png" not in line and "redraws" not in line
    assert "no pictures: matplotlib is not installed, pip install '.[plot]'" in line
