"""The water current, from how the vehicle moves while its props are still.

When STATUS shows every prop at speed 0 (and has for long enough that the lag's tail, below
STATUS's rounding, has died away too), nothing but the water moves the vehicle: the POSEs
taken then give the current directly: the slope of a line fitted through them.
Fitting the current to what flights missed by took a flight's own miss (a command the vehicle
got late on a stalling machine, say) for a current, and aimed the next legs against water
that was not there.
"""

from __future__ import annotations

import numpy as np

MIN_WINDOW_S = 0.3  # vehicle seconds: a still spell shorter than this is not used
HELD_SLACK_UNITS = 1  # units a prop held at a speed may read off it and count as at rest
# m/s: below this the water is taken as still (the props' lag tail can leave tens of um/s)
STILL_WATER_M_S = 5e-5
# a current smaller than this many standard errors of its own estimate is the tracking
# system's noise, not water
SIGNIFICANT_SE = 3.0


class _Spell:
    """Sums of one still spell's POSEs for a least-squares line through them (times from
    the spell's first POSE, positions from its first position, for round-off)."""

    def __init__(self, t: float, position: np.ndarray) -> None:
        self.t0, self.p0 = t, position
        self.n = 0
        self.st = self.stt = 0.0
        self.sp, self.stp, self.spp = np.zeros(3), np.zeros(3), np.zeros(3)
        # each three successive POSEs: the change of speed from one step to the next,
        # squared, and what the tracking noise puts in it (its variance over sigma^2)
        self.bends_pp, self.bends_weight, self.bends = np.zeros(3), 0.0, 0
        self.last_t, self.last_p = t, position
        self._step: tuple[float, np.ndarray] | None = None  # the last step: (dt, speed)
        self.add(t, position)

    def add(self, t: float, position: np.ndarray) -> None:
        dt, dp = t - self.t0, position - self.p0
        if self.n and t > self.last_t:
            h = t - self.last_t
            speed = (position - self.last_p) / h
            if self._step is not None:
                h0, speed0 = self._step
                bend = speed - speed0
                self.bends_pp = self.bends_pp + bend * bend
                self.bends_weight += 1 / (h * h) + (1 / h + 1 / h0) ** 2 + 1 / (h0 * h0)
                self.bends += 1
            self._step = (h, speed)
        self.n += 1
        self.st += dt
        self.stt += dt * dt
        self.sp = self.sp + dp
        self.stp = self.stp + dt * dp
        self.spp = self.spp + dp * dp
        self.last_t, self.last_p = t, position

    @property
    def span(self) -> float:
        return self.last_t - self.t0

    def centred(self) -> tuple[float, np.ndarray, np.ndarray]:
        """S_tt, S_tp and S_pp about the spell's own means."""
        n = self.n
        return (
            self.stt - self.st * self.st / n,
            self.stp - self.st * self.sp / n,
            self.spp - self.sp * self.sp / n,
        )


class StillWaterCurrent:
    """The current as one drift velocity fitted through every still spell's POSEs (each
    spell with a starting point of its own, since flights moved the vehicle between them):
    a least-squares slope, so that a noisy tracking system's error averages out over all
    the POSEs rather than sitting in two of them; exact, as the drift from first to last
    POSE is, when the tracking is."""

    def __init__(self, settle_s: float) -> None:
        self.settle_s = settle_s  # after the last STATUS with a prop turning
        self._moving_until = 0.0  # vehicle time of the last STATUS with a prop turning
        self._spells: list[_Spell] = []  # closed, each MIN_WINDOW_S long at least
        self._open: _Spell | None = None
        self._rest: tuple[int, ...] | None = None  # what STATUS reads at rest, None: all 0
        self.push: np.ndarray | None = None  # a known push, body frame (m/s), left out

    def restart(self, rest: tuple[int, ...], push: np.ndarray | None = None) -> None:
        """What moves the vehicle at rest changed (props held against a stuck one, or no
        longer): the spells so far measured another drift, and are dropped; from now on a
        prop is still at its `rest` speed (STATUS's reading), and the known `push` (body
        frame, m/s: what the stuck prop leaves) is taken off what the POSEs show, so that
        the estimate is the water's alone."""
        self._spells, self._open = [], None
        self._rest = rest if any(rest) else None
        self.push = None if push is None or not np.any(push) else np.asarray(push, dtype=float)

    def status(self, t: float, prop_speeds: tuple[int, ...]) -> None:
        """A STATUS stamped at vehicle time t."""
        rest = self._rest
        if rest is None:
            moving = any(prop_speeds)
        else:  # a held prop on a curve of its own may read a unit either side of its speed
            moving = any(
                abs(s - r) > HELD_SLACK_UNITS for s, r in zip(prop_speeds, rest, strict=True)
            )
        if moving:
            self._moving_until = t
            self._close()

    def commanding(self, start: float, end: float) -> None:
        """The station commands the props from vehicle time `start` (still ahead) to `end`.
        The still spell ends here, however small the first commands are (a prop at 0.4
        units reads 0 in STATUS and moves the vehicle all the same), and no spell opens
        until the props have settled after `end`."""
        self._close()
        self._moving_until = max(self._moving_until, end)

    def pose(self, t: float, position: np.ndarray, attitude: np.ndarray | None = None) -> None:
        """A POSE stamped at vehicle time t (position in the world frame, m; `attitude`, body
        to world, where a known push is to be taken off)."""
        if t < self._moving_until + self.settle_s:
            self._close()
            return
        if self.push is not None and attitude is not None:
            position = position - (attitude @ self.push) * t
        if self._open is None:
            self._open = _Spell(t, np.asarray(position, dtype=float))
        else:
            self._open.add(t, np.asarray(position, dtype=float))

    def _close(self) -> None:
        if self._open is not None and self._open.span >= MIN_WINDOW_S:
            self._spells.append(self._open)
        self._open = None

    def _all_spells(self) -> list[_Spell]:
        """The still spells closed, and the open one once it is long enough."""
        spells = list(self._spells)
        if self._open is not None and self._open.span >= MIN_WINDOW_S:
            spells.append(self._open)
        return spells

    def _fit(self) -> tuple[np.ndarray, np.ndarray, np.ndarray] | None:
        """The fitted drift, its standard error and the scatter of a POSE about the fitted
        lines (each per world axis), or None before a still spell long enough."""
        spells = self._all_spells()
        stt, stp, spp = 0.0, np.zeros(3), np.zeros(3)
        for spell in spells:
            a, b, c = spell.centred()
            stt, stp, spp = stt + a, stp + b, spp + c
        if stt <= 0:
            return None
        v = stp / stt
        # one start per spell and the slope fitted: that many fewer degrees of freedom
        dof = sum(spell.n for spell in spells) - len(spells) - 1
        if dof <= 0:
            return v, np.zeros(3), np.zeros(3)
        scatter = np.sqrt(np.maximum(spp - v * stp, 0.0) / dof)
        return v, scatter / np.sqrt(stt), scatter

    def estimate(self) -> tuple[np.ndarray, np.ndarray] | None:
        """The drift fitted so far and its standard error (world frame, m/s), or None
        before a still spell long enough; unlike `velocity`, not rounded to still water."""
        fit = self._fit()
        return None if fit is None else (fit[0], fit[1])

    def velocity(self) -> np.ndarray:
        """The current (world frame, m/s): zero until a still spell has been seen, in still
        water, and where the drift is within the tracking noise's reach."""
        fit = self._fit()
        if fit is None:
            return np.zeros(3)
        v, se, _ = fit
        speed = float(np.linalg.norm(v))
        if speed < STILL_WATER_M_S or speed < SIGNIFICANT_SE * float(np.linalg.norm(se)):
            return np.zeros(3)
        return v

    def tracking_noise(self) -> float:
        """The tracking system's noise: how far one POSE's position is off (m, the root
        mean square over the three axes), 0 with an exact one, or before enough still
        POSEs. From how the speed changes between successive steps of the still spells'
        POSEs: a steady drift changes it not at all and a vehicle still moving (a body in
        water coasting after a flight) a little, while each POSE's own error enters two
        steps, whichever way the vehicle moves. The scatter about the fitted drift took
        such a vehicle's slowing for noise: 18.8 mm on the scamp body, whose tracking is
        exact."""
        spells = self._all_spells()
        if sum(spell.bends for spell in spells) < 2:
            return 0.0
        bends_pp = sum((spell.bends_pp for spell in spells), np.zeros(3))
        weight = sum(spell.bends_weight for spell in spells)
        return float(np.sqrt(np.mean(bends_pp / weight)))
