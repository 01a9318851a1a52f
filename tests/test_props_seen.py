"""A session says when the vehicle's props are not what its file declares: one delay and
one lag fitted to STATUS against the commands sent, held against [vehicle] lag and delay.
The issue's own case: the tank experiment on a vehicle whose props have no lag, which
missed its forecast by 8 degrees with nothing to say why."""

from __future__ import annotations

import math
import re
from pathlib import Path

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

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


async def test_props_with_no_lag_are_said_though_the_lag_has_no_uncertainty(tmp_path) -> None:
    """A lag fitted at its bound (0) has no uncertainty the fit can give (its slope there is
    flat: sigma of 10^5 s), which hid a vehicle with no lag under a session declaring 0.3 s."""
    result = await run_session("park", tmp_path, extra_sim_args=("--lag", "0"))
    seen = result["props_seen"]
    assert seen["lag_s"] < 0.005
    assert "not the lag 0.3 s" in seen["warning"]


async def test_a_fit_that_cannot_tell_says_so_and_why() -> None:
    from station.identify.props_seen import PropsSeen

    unbounded = PropsSeen(0.1, float("inf"), 0.3, float("inf"), 1.0, 300)
    text = unbounded.cannot_tell()
    assert text is not None
    assert "cannot tell the delay (0.10 s, unbounded) or the lag (0.30 s, unbounded)" in text
    assert "hold too steady" in text
    wide = PropsSeen(0.1, 0.01, 0.3, 0.9, 1.0, 300)
    assert "the lag (0.30 s, +- 0.9 s)" in (wide.cannot_tell() or "")
    assert PropsSeen(0.1, 0.01, 0.0002, 1e5, 0.0, 300).cannot_tell() is None  # at its bound
    assert PropsSeen(0.1, 0.01, 0.3, 0.01, 0.2, 300).cannot_tell() is None


async def test_a_vehicle_profile_is_checked_prop_by_prop(tmp_path) -> None:
    """With a vehicle profile each prop is fitted alone, through its declared curve, and
    held against its own line: prop 3 of this vehicle lags 0.8 s where the profile says 0.3,
    and the note names prop 3 alone, with both figures."""
    from dataclasses import replace

    from station.planning.prop_specs import PropSpec, VehicleProfile

    declared = VehicleProfile((PropSpec(delay_s=0.1, lag_forward_s=0.3, lag_reverse_s=0.3),) * 6)

    def with_profile(session):
        return replace(session, profile=declared)

    result = await run_session(
        "park", tmp_path, extra_sim_args=("--prop", "3:lag=0.8"), edit=with_profile
    )
    seen = result["props_seen"]
    lags = {e["prop"]: e["lag_s"] for e in seen["each"] if e is not None}
    assert lags[3] == pytest.approx(0.8, rel=0.1)
    assert all(lag == pytest.approx(0.3, abs=0.05) for prop, lag in lags.items() if prop != 3)
    text = (Path(result["folder"]) / "summary.txt").read_text()
    (line,) = [ln for ln in text.splitlines() if ln.startswith("note: ")]
    assert line.startswith("note: prop 3 responds with lag 0.") and "prop 1" not in line
    assert "not the lag 0.3 s and delay 0.1 s of its profile" in line


@settings(max_examples=150, deadline=None)
@given(
    shift=st.one_of(st.sampled_from([0.0, 1.0, 0.5, 40.0, 199.99]), st.floats(0.0, 200.0)),
    lag=st.one_of(st.sampled_from([0.0, 5e-5, 0.02, 0.3, 5.0]), st.floats(0.0, 5.0)),
    seed=st.integers(0, 2**32 - 1),
)
async def test_the_fit_delays_the_lagged_commands_as_it_would_lag_the_delayed_ones(
    shift: float, lag: float, seed: int
) -> None:
    """The fit's prediction at each trial delays the commands lagged once, where it delayed
    them by interpolation and then lagged them: the same figures (to rounding), a first
    command that is not zero included (interpolation takes nothing from before it)."""
    from station.identify.props_seen import GRID_S, _delayed_and_lagged
    from station.planning.lag_filter import first_order_lag

    rng = np.random.default_rng(seed)
    n = int(rng.integers(300, 3000))
    held = np.repeat(rng.integers(-127, 128, size=(n // 4 + 1, 6)), 4, axis=0)[:n].astype(float)
    grid = np.arange(n) * GRID_S
    at = np.sort(rng.integers(0, n, size=100))
    u = np.column_stack(
        [np.interp(grid - shift * GRID_S, grid, held[:, i], left=0.0) for i in range(6)]
    )
    decay = math.exp(-GRID_S / lag) if lag > 1e-4 else 0.0
    want = first_order_lag(u, decay)[at]
    assert np.allclose(_delayed_and_lagged(held, at, shift, lag), want, rtol=0, atol=1e-8)
