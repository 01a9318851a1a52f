"""Aiming a flight upstream of the water current: when it starts (the plan is made while the
vehicle drifts), and how far the current carries the vehicle from the pose it was planned
from to the pose that measures its landing."""

from __future__ import annotations

import math
from collections.abc import Callable

import numpy as np

from ...planning.poses import relative_gamma
from .current import StillWaterCurrent

MIN_LEAD_S = 1.0  # vehicle seconds from a measured pose to the start of a flight, at least
PLAN_BUDGET_FACTOR = 1.5  # times what the last planning took


class Aim:
    """`current`: the estimate of the water current. `flight_settle_s`: what a flight waits
    after its last command; `stream_hz` and `pose_ms`: the rates that decide when a
    flight's first command goes out and when the next POSE measures its landing: on
    average, or exactly where `next_deadline` (the command stream's grid) and
    `last_pose_t` (the stamp of the last POSE in, None before one: the POSEs' own grid runs
    through it) are given.
    `forecast_extra_s`: how much longer than the flight a plan's forecast runs (the props'
    delay before it and their settling after it: PropModel.predicted_gamma), which is the
    span over which a plan carries a known push itself."""

    def __init__(
        self,
        current: StillWaterCurrent,
        stream_hz: float,
        pose_ms: int,
        flight_settle_s: float,
        next_deadline: Callable[[float], float] | None = None,
        forecast_extra_s: float | None = None,
        last_pose_t: Callable[[], float | None] | None = None,
    ) -> None:
        self.current = current
        self.stream_hz = stream_hz
        self.pose_ms = pose_ms
        self.flight_settle_s = flight_settle_s
        self.next_deadline = next_deadline
        self.forecast_extra_s = flight_settle_s if forecast_extra_s is None else forecast_extra_s
        self.last_pose_t = last_pose_t
        self.pose_t = 0.0  # vehicle time of the last measured pose
        self.planned_from_t = 0.0  # ... of the pose the plan being made started from
        self.start_at = 0.0  # vehicle time the next flight is to start (0: at once)
        self.plan_s = MIN_LEAD_S  # vehicle seconds the last planning took
        self.one_plan_s = MIN_LEAD_S / PLAN_BUDGET_FACTOR  # ... one plan of it alone
        self.samples = 1  # POSEs a measurement averages (Level 1's, as it last measured)

    @property
    def push(self) -> np.ndarray | None:
        """The known push the current's estimate leaves out, body frame (m/s): what a prop
        stuck spinning leaves (stuck.py), which the plans' forecasts carry over each flight;
        None, nothing."""
        return self.current.push

    @property
    def drift(self) -> np.ndarray:
        """The water current as measured so far (world frame, m/s)."""
        return self.current.velocity()

    def current_mm_s(self) -> list[float]:
        """The current as measured so far, for the summary (world frame, mm/s)."""
        return [round(1000 * float(v), 4) for v in self.drift]

    def schedule(self) -> None:
        """Fix when the flight planned from the pose just measured starts. Under a current
        (or a known push) the vehicle drifts while the planner works, so the start is set
        ahead by what planning last took (and held to): the drift until then is aimed for
        too."""
        self.planned_from_t = self.pose_t
        budget = max(MIN_LEAD_S, PLAN_BUDGET_FACTOR * self.plan_s)
        carried = self.drift.any() or self.push is not None
        self.start_at = self.pose_t + budget if carried else 0.0

    def planned(self, now: float, took: float) -> None:
        """A plan is in hand at vehicle time `now`, `took` vehicle seconds after it was asked
        for: the next lead is set by how long the planning since the measured pose took."""
        self.plan_s = now - self.planned_from_t
        self.one_plan_s = took

    def replanning(self, now: float) -> None:
        """Another plan is asked for at vehicle time `now` (a flight aimed again, Level 1's
        _aimed_plan): where one more plan would run past the scheduled start, the start
        moves later by what one plan takes, and what is aimed from now on is aimed for it.
        Left where it was, the flight started late by as much and the drift until then went
        unaimed: four plans of 0.5 s for a leg scheduled 1 s ahead started it 3.3 s late,
        31 mm off in 9.5 mm/s."""
        if self.start_at <= 0:
            return
        self.start_at = max(self.start_at, now + PLAN_BUDGET_FACTOR * self.one_plan_s)

    def lead(self) -> float:
        """Vehicle seconds from the measured pose to the scheduled start of the flight."""
        return max(0.0, self.start_at - self.planned_from_t)

    def first_pose_from(self, t: float) -> float | None:
        """The stamp of the first POSE at or after vehicle time t, on the grid of pose_ms
        through the last one in (None: none yet, or no last_pose_t given)."""
        last = self.last_pose_t() if self.last_pose_t is not None else None
        if last is None:
            return None
        period = self.pose_ms / 1000
        return last + math.ceil((t - last) / period - 1e-6) * period

    def landing_measured_from(self, start: float, duration: float) -> float | None:
        """Where a flight started at the deadline `start` and `duration` long is measured:
        the stamp of the first POSE after its settling (None: no POSE seen yet). The pilot
        measures the landing from there (LinkPilot.measure), so that the POSEs the aim counted
        on are the ones that measure it, whenever the station's loop gets to it."""
        return self.first_pose_from(start + duration + self.flight_settle_s - 1e-3)

    def drift_span(self, duration: float) -> float:
        """Vehicle seconds the water carries the vehicle from the measured pose to the pose
        that measures the landing. Exactly: from the measured pose's time (the mean of its
        POSEs) to the flight's first deadline, the flight, its settling, to the first POSE
        after it on the POSEs' grid, then (samples - 1) / 2 periods more to the mean time of
        the POSEs the landing averages. On average, where the grids are not known: the
        lead, half a stream period, the flight, its settling, and half a POSE period, plus
        (samples - 1) / 2. At 16 mm/s the POSE's phase alone (100 ms) moved a landing by up
        to 0.8 mm against the average, and Level 1 stopped 0.83 to 0.95 mm off its 0.5."""
        exact = self._exact_landing_t(duration)
        if exact is not None:
            return exact - self.planned_from_t
        return (
            self.lead()
            + 0.5 / self.stream_hz
            + duration
            + self.flight_settle_s
            + 0.5 * self.samples * self.pose_ms / 1000
        )

    def _exact_landing_t(self, duration: float) -> float | None:
        """The mean stamp of the POSEs that measure the landing of a flight of `duration`
        started at the scheduled start, or None where the grids are not known (or the
        flight starts at once, with nothing carrying the vehicle to aim for)."""
        if self.next_deadline is None or self.start_at <= 0:
            return None
        first = self.landing_measured_from(self.next_deadline(self.start_at), duration)
        if first is None:
            return None
        return first + 0.5 * (self.samples - 1) * self.pose_ms / 1000

    def rest_span(self, duration: float) -> float:
        """The part of drift_span outside the plan's own forecast (which carries a known
        push itself): from the measured pose to the flight's first deadline, and from the
        forecast's end (the props' delay, the flight and their settling after that
        deadline) to the landing's measurement. Counted as the flight and its settling
        alone, the push over the props' delay was carried twice: 0.06 s of it, and every
        correction landed 0.95 mm upstream of 16 mm/s."""
        return self.drift_span(duration) - duration - self.forecast_extra_s

    def pushed(self, here: np.ndarray, duration: float) -> np.ndarray:
        """How far the known push carries the vehicle while it rests at the attitude of
        `here` around a flight of `duration` (world, m): the plan's forecast has it over the
        flight, not before or after."""
        push = self.push
        if push is None:
            return np.zeros(3)
        moved: np.ndarray = (here[:3, :3] @ push) * self.rest_span(duration)
        return moved

    def resting_drift(self, here: np.ndarray) -> np.ndarray:
        """The vehicle's drift at rest at the attitude of `here` (world, m/s): the water's,
        and a known push's."""
        push = self.push
        drift: np.ndarray = self.drift if push is None else self.drift + here[:3, :3] @ push
        return drift

    def resting_speed(self) -> float:
        """How fast the vehicle drifts at rest, at most (m/s): the water's speed and a known
        push's, whatever the attitude."""
        push = 0.0 if self.push is None else float(np.linalg.norm(self.push))
        return float(np.linalg.norm(self.drift)) + push

    def upstream(self, here: np.ndarray, goal: np.ndarray, duration: float) -> np.ndarray:
        """The relative target that lands on `goal` once the current has carried the vehicle
        through the lead, `duration` and the settling (vehicle seconds)."""
        shifted = goal.copy()
        shifted[:3, 3] -= self.drift * self.drift_span(duration) + self.pushed(here, duration)
        return relative_gamma(here, shifted)

    def unknown_drift_m(self, duration: float) -> float | None:
        """How far the water may carry the vehicle, over a flight of `duration` (vehicle
        seconds) and its lead and settling, beyond what the aim allows for (m): the fitted
        drift the aim leaves out (one within the tracking noise's reach is aimed as still
        water) and two standard errors of the fit. None before any still spell."""
        estimate = self.current.estimate()
        if estimate is None:
            return None
        fitted, se = estimate
        left_out = float(np.linalg.norm(fitted - self.drift)) + 2 * float(np.linalg.norm(se))
        return left_out * self.drift_span(duration)

    def landing(self, here: np.ndarray, moved: np.ndarray, duration: float) -> np.ndarray:
        """Where a flight whose props move the vehicle by `moved` (a pose relative to `here`)
        lands once the current has carried it too."""
        out: np.ndarray = here @ moved
        out[:3, 3] += self.drift * self.drift_span(duration) + self.pushed(here, duration)
        return out
