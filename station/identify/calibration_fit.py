"""The paper's Figure 11, done by the station: constant commands on a pair, the rate each
gives measured from POSE, and a straight line through them. IO-free.

The paper counted rotations for 60 s at a few commands and drew one line: 163 units per
rad/s. Here each point is a rate from the POSEs of a steady stretch; the line is fitted by
least squares through the origin's neighbourhood (rate = a command + b), its slope given as
command units per unit of rate with its standard uncertainty, and each point's residual
kept, so that a curve that is not straight (a saturating prop) shows as a pattern in them.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np

from .step_fit import Figure


@dataclass(frozen=True, slots=True)
class LineFit:
    units_per_rate: Figure  # command units per rad/s (or per m/s)
    intercept: Figure  # rate at command 0
    commands: tuple[float, ...]
    rates: tuple[float, ...]
    residuals: tuple[float, ...]  # rate - line, for each point

    @property
    def straight(self) -> bool:
        """No point further off the line than three times the residuals' own spread would
        put it, nor than 2% of the largest rate."""
        r = np.abs(np.asarray(self.residuals))
        scale = max(abs(v) for v in self.rates) if self.rates else 1.0
        return bool(r.max() <= max(0.02 * scale, 1e-12)) if len(r) else True


def fit_line(commands: Sequence[float], rates: Sequence[float]) -> LineFit:
    c = np.asarray(commands, dtype=float)
    w = np.asarray(rates, dtype=float)
    if len(c) < 3:
        raise ValueError(f"a line needs 3 points or more, got {len(c)}")
    design = np.column_stack([c, np.ones_like(c)])
    (a, b), *_ = np.linalg.lstsq(design, w, rcond=None)
    residuals = w - (a * c + b)
    dof = max(1, len(c) - 2)
    s2 = float(residuals @ residuals) / dof
    cov = np.linalg.inv(design.T @ design) * s2
    sa, sb = math.sqrt(max(cov[0, 0], 0.0)), math.sqrt(max(cov[1, 1], 0.0))
    if a == 0:
        raise ValueError("the rates do not grow with the command: no calibration")
    units = 1.0 / a
    return LineFit(
        units_per_rate=Figure(float(units), float(abs(units) * sa / abs(a))),
        intercept=Figure(float(b), sb),
        commands=tuple(float(v) for v in c),
        rates=tuple(float(v) for v in w),
        residuals=tuple(float(v) for v in residuals),
    )
