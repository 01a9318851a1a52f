"""Aiming a flight upstream of the water current: when it starts (the plan is made while the
vehicle drifts), and how far the current carries the vehicle from the pose it was planned
from to the pose that measures its landing."""

from __future__ import annotations

import numpy as np

from ...planning.poses import relative_gamma
from .current import StillWaterCurrent

MIN_LEAD_S = 1.0  # vehicle seconds from a measured pose to the start of a flight, at least
PLAN_BUDGET_FACTOR = 1.5  # times what the last planning took


class Aim:
    """`current`: the estimate of the water current. `flight_settle_s`: what a flight waits
    after its last command; `stream_hz` and `pose_ms`: the rates that decide, on average,
    when a flight's first command goes out and when the next POSE measures its landing."""

    def __init__(
        self,
        current: StillWaterCurrent,
        stream_hz: float,
        pose_ms: int,
        flight_settle_s: float,
    ) -> None:
        self.current = current
        self.stream_hz = stream_hz
        self.pose_ms = pose_ms
        self.flight_settle_s = flight_settle_s
        self.pose_t = 0.0  # vehicle time of the last measured pose
        self.planned_from_t = 0.0  # ... of the pose the plan being made started from
        self.start_at = 0.0  # vehicle time the next flight is to start (0: at once)
        self.plan_s = MIN_LEAD_S  # vehicle seconds the last planning took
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

    def planned(self, now: float) -> None:
        """A plan is in hand at vehicle time `now`: the next lead is set by how long it took."""
        self.plan_s = now - self.planned_from_t

    def lead(self) -> float:
        """Vehicle seconds from the measured pose to the scheduled start of the flight."""
        return max(0.0, self.start_at - self.planned_from_t)

    def drift_span(self, duration: float) -> float:
        """Vehicle seconds the water carries the vehicle from the measured pose to the pose
        that measures the landing: the lead, half a stream period on average to the flight's
        first deadline, the flight, its settling, and half a POSE period to the next POSE,
        then (samples - 1) / 2 more to the mean time of the POSEs the landing averages. (The
        measured pose is the mean of its POSEs too, and the lead counts from their mean
        time.)"""
        return (
            self.lead()
            + 0.5 / self.stream_hz
            + duration
            + self.flight_settle_s
            + 0.5 * self.samples * self.pose_ms / 1000
        )

    def rest_span(self) -> float:
        """The part of drift_span the vehicle spends at rest outside the flight and its
        settling (which the plan's own forecast covers): the lead, half a stream period, and
        the half POSE periods."""
        return self.lead() + 0.5 / self.stream_hz + 0.5 * self.samples * self.pose_ms / 1000

    def pushed(self, here: np.ndarray) -> np.ndarray:
        """How far the known push carries the vehicle while it rests at the attitude of
        `here` (world, m): the plan's forecast has it over the flight, not before or
        after."""
        push = self.push
        if push is None:
            return np.zeros(3)
        moved: np.ndarray = (here[:3, :3] @ push) * self.rest_span()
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
        shifted[:3, 3] -= self.drift * self.drift_span(duration) + self.pushed(here)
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
        out[:3, 3] += self.drift * self.drift_span(duration) + self.pushed(here)
        return out
