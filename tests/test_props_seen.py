"""A session says when the vehicle's props are not what its file declares: one delay and
one lag fitted to STATUS against the commands sent, held against [vehicle] lag and delay.
The issue's own case: the tank experiment on a vehicle whose props have no lag, which
missed its forecast by 8 degrees with nothing to say why."""

from __future__ import annotations

import re
from pathlib import Path

import pytest

from tests.session_helpers import run_session

pytestmark = pytest.mark.asyncio


async def test_props_that_are_what_the_session_declares_pass_unremarked(tmp_path) -> None:
    result = await run_session("tank-experiment", tmp_path)
    seen = result["props_seen"]
    assert seen["lag_s"] == pytest.approx(0.3, abs=0.02)
    assert 0.1 <= seen["delay_s"] <= 0.125  # the vehicle's, and up to a tick to its next
    assert "warning" not in seen
    assert "note: the props respond" not in (Path(result["folder"]) / "summary.txt").read_text()


@pytest.mark.parametrize(("lag", "delay"), [(0.0, 0.1), (0.6, 0.2)])
async def test_props_that_differ_are_said_in_one_line_with_both_figures(
    tmp_path, lag: float, delay: float
) -> None:
    result = await run_session(
        "tank-experiment", tmp_path, extra_sim_args=("--lag", str(lag), "--delay", str(delay))
    )
    seen = result["props_seen"]
    assert seen["lag_s"] == pytest.approx(lag, abs=0.02)
    assert delay <= seen["delay_s"] <= delay + 0.025
    text = (Path(result["folder"]) / "summary.txt").read_text()
    (line,) = [ln for ln in text.splitlines() if ln.startswith("note: the props respond")]
    said = re.search(r"with lag ([\d.]+) s and delay ([\d.]+) s", line)
    assert said, line
    assert float(said.group(1)) == pytest.approx(seen["lag_s"], abs=0.006)
    assert float(said.group(2)) == pytest.approx(seen["delay_s"], abs=0.006)
    assert "not the lag 0.3 s and delay 0.1 s the session declares" in line
