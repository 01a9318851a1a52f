"""What the planner raises in the planning worker reaches the station whole: an exception is
pickled back from the worker process, and one that does not survive the trip breaks the pool,
which the station reads as a dead worker (level2-robustness's run 73, alone: "the planning
worker process died ... while it planned", where the planner had said its Newton stalled)."""

from __future__ import annotations

import pickle

import numpy as np
import pytest

from station.planning.refine import Refined, Stalled
from station.session.control.errors import Infeasible
from station.session.control.planning_pool import new_planning_pool


def _stall() -> None:
    raise Stalled(
        "cycles: Newton refinement stalled at terminal error 0.00156 after 1 steps",
        Refined(None, 1, 0.00156, [0.01, 0.00156]),  # type: ignore[arg-type]
    )


def test_a_stalled_newton_in_the_worker_is_raised_in_the_station_as_itself() -> None:
    pool = new_planning_pool()
    try:
        with pytest.raises(Stalled, match=r"stalled at terminal error 0\.00156") as raised:
            pool.submit(_stall).result(timeout=60)
        assert raised.value.refined.error == 0.00156
        assert raised.value.refined.history == [0.01, 0.00156]
        assert pool.submit(int, "7").result(timeout=60) == 7  # the worker is alive
    finally:
        pool.shutdown()


def test_the_sessions_own_errors_keep_what_they_carry_across_a_process() -> None:
    verdict = {"verdict": "infeasible", "reach": {"sway": {"top": float(np.float64(0.0175))}}}
    again = pickle.loads(pickle.dumps(Infeasible("the current's sway is above the reach", verdict)))
    assert isinstance(again, Infeasible) and again.verdict == verdict
    assert str(again) == "the current's sway is above the reach"
