"""The props' first-order lag as a filter: y[n] = d y[n-1] + (1 - d) x[n] down the first
axis, from rest. It is what scipy.signal.lfilter([1 - d], [1, -d], x, axis=0) computes, in
numpy alone: scipy.signal takes a second of CPU to import, which every session's planning
worker paid for this one filter.

The recursion is solved in closed form, y[j] = d^(j+1) y[-1] + (1 - d) d^j sum_{i<=j} d^-i
x[i], over blocks short enough that d^-i stays within float range; the sums only grow, so
scaling them back loses no more than the last bit. A lag of a few samples' memory is a
truncated sum instead.
"""

from __future__ import annotations

import math

import numpy as np
import numpy.typing as npt
from numpy.typing import ArrayLike

from .se3 import Array

EXP_SPAN = 300.0  # d^-i within e^300 in a block (float64 reaches e^709)
FORGET = 40.0  # a short memory is cut where d^j falls under e^-40 (4e-18)
SHORT_BLOCK = 64  # blocks shorter than this: the memory is short enough to sum directly


def first_order_lag(x: ArrayLike, decay: float) -> Array:
    """The filter above, applied along axis 0 of `x`; `decay` d in [0, 1)."""
    values = np.asarray(x, dtype=float)
    if not 0.0 <= decay < 1.0:
        raise ValueError(f"a lag's decay per sample must be in [0, 1), got {decay!r}")
    gain = 1.0 - decay
    if decay == 0.0 or len(values) == 0:
        out: Array = values.copy()
        return out
    rate = -math.log(decay)  # per sample
    block = int(EXP_SPAN / rate)
    if block < SHORT_BLOCK:
        summed: Array = gain * values
        for j in range(1, min(math.ceil(FORGET / rate), len(values))):
            summed[j:] += gain * decay**j * values[:-j]
        return summed
    return _blocks(values, decay, block, None)


def first_order_lag_at(x: ArrayLike, decay: float, at: ArrayLike) -> Array:
    """first_order_lag(x, decay)[at], the same figures, without forming the filter's every
    other sample: a fit that compares the filtered signal at a few instants runs the filter
    at each of its trials."""
    values = np.asarray(x, dtype=float)
    index = np.asarray(at, dtype=np.intp)
    if not 0.0 <= decay < 1.0:
        raise ValueError(f"a lag's decay per sample must be in [0, 1), got {decay!r}")
    if decay == 0.0 or len(values) == 0:
        out: Array = values[index].copy()
        return out
    block = int(EXP_SPAN / -math.log(decay))
    if block < SHORT_BLOCK:
        short: Array = first_order_lag(values, decay)[index]
        return short
    return _blocks(values, decay, block, index)


def _blocks(values: Array, decay: float, block: int, index: npt.NDArray[np.intp] | None) -> Array:
    """The closed form block by block (the module's docstring): every sample, or those at
    `index` (each block's last sample is formed all the same: the next block starts there)."""
    rate, gain = -math.log(decay), 1.0 - decay
    shape = (-1,) + (1,) * (values.ndim - 1)
    rows = len(values) if index is None else len(index)
    result: Array = np.empty((rows, *values.shape[1:]))
    previous = np.zeros(values.shape[1:])
    for start in range(0, len(values), block):
        chunk = values[start : start + block]
        k = np.arange(len(chunk), dtype=float)
        grow = np.exp(k * rate).reshape(shape)  # d^-i
        summed = np.cumsum(chunk * grow, axis=0)
        if index is None:
            shrink = np.exp(-(k + 1) * rate).reshape(shape)  # d^(j+1)
            y = shrink * previous + gain * (shrink / decay) * summed
            result[start : start + len(chunk)] = y
            previous = y[-1]
            continue
        here = (index >= start) & (index < start + len(chunk))
        j = np.append(index[here] - start, len(chunk) - 1)
        shrink = np.exp(-(k[j] + 1) * rate).reshape(shape)
        y = shrink * previous + gain * (shrink / decay) * summed[j]
        result[here] = y[:-1]
        previous = y[-1]
    return result
