"""The props' lag filter (station/planning/lag_filter.py) against the library filter it
stands in for, scipy.signal.lfilter, on any signal and any decay a prop can have."""

from __future__ import annotations

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st
from scipy.signal import lfilter

from station.planning.lag_filter import first_order_lag, first_order_lag_at


@settings(max_examples=200, deadline=None)
@given(
    n=st.integers(0, 3000),
    decay=st.one_of(st.sampled_from([0.0, 0.5, 0.9917, 0.99999]), st.floats(0.0, 0.999999)),
    seed=st.integers(0, 2**32 - 1),
)
def test_the_lag_filter_is_lfilters_first_order_recursion(n: int, decay: float, seed: int) -> None:
    x = np.random.default_rng(seed).normal(scale=100.0, size=(n, 6))
    want = lfilter([1.0 - decay], [1.0, -decay], x, axis=0) if n else x
    assert np.allclose(first_order_lag(x, decay), want, rtol=1e-10, atol=1e-9)


def test_a_long_flight_through_a_slow_prop_stays_exact() -> None:
    """A 58-s script at 400 substeps a second through a 0.6-s lag, and a step held for
    longer than one block: the closed form's blocks join without a seam."""
    x = np.ones((400_000, 1))
    x[200_000:] = -1.0
    decay = float(np.exp(-1 / 400 / 0.6))
    assert np.allclose(first_order_lag(x, decay), lfilter([1 - decay], [1, -decay], x, axis=0))


@settings(max_examples=200, deadline=None)
@given(
    n=st.integers(1, 40_000),
    decay=st.one_of(st.sampled_from([0.0, 0.5, 0.9, 0.99, 0.9999]), st.floats(0.0, 0.999999)),
    seed=st.integers(0, 2**32 - 1),
)
def test_the_filter_at_a_few_samples_is_the_filter_there(n: int, decay: float, seed: int) -> None:
    """What props_seen's fit asks at each of its trials: the same figures, to the bit, over
    as many blocks as a long flight through a fast prop spans."""
    rng = np.random.default_rng(seed)
    x = rng.normal(scale=100.0, size=(n, 6))
    at = rng.integers(0, n, size=min(n, 500))
    assert np.array_equal(first_order_lag_at(x, decay, at), first_order_lag(x, decay)[at])


def test_a_decay_outside_0_to_1_is_refused() -> None:
    with pytest.raises(ValueError, match="decay"):
        first_order_lag(np.ones(3), 1.0)
    with pytest.raises(ValueError, match="decay"):
        first_order_lag_at(np.ones(3), -0.1, [0])
