"""The water current, from how the vehicle moves while its props are still.

When STATUS shows every prop at speed 0 (and has for long enough that the lag's tail, below
STATUS's rounding, has died away too), nothing but the water moves the vehicle: the POSEs
taken then give the current directly, as all the displacement over all the still time.
Fitting the current to what flights missed by took a flight's own miss (a command the vehicle
got late on a stalling machine, say) for a current, and aimed the next legs against water
that was not there.
"""

from __future__ import annotations

import numpy as np

MIN_WINDOW_S = 0.3  # vehicle seconds: a still spell shorter than this is not used
# m/s: below this the water is taken as still (the props' lag tail can leave tens of um/s)
STILL_WATER_M_S = 5e-5


class StillWaterCurrent:
    def __init__(self, settle_s: float) -> None:
        self.settle_s = settle_s  # after the last STATUS with a prop turning
        self._moving_until = 0.0  # vehicle time of the last STATUS with a prop turning
        self._shift = np.zeros(3)  # displacement summed over closed still windows (m)
        self._time = 0.0  # and their vehicle seconds
        self._open: tuple[float, np.ndarray, float, np.ndarray] | None = None

    def status(self, t: float, prop_speeds: tuple[int, ...]) -> None:
        """A STATUS stamped at vehicle time t."""
        if any(prop_speeds):
            self._moving_until = t
            self._close()

    def commanding(self, start: float, end: float) -> None:
        """The station commands the props from vehicle time `start` (still ahead) to `end`.
        The still spell ends here, however small the first commands are (a prop at 0.4
        units reads 0 in STATUS and moves the vehicle all the same), and no spell opens
        until the props have settled after `end`."""
        self._close()
        self._moving_until = max(self._moving_until, end)

    def pose(self, t: float, position: np.ndarray) -> None:
        """A POSE stamped at vehicle time t (position in the world frame, m)."""
        if t < self._moving_until + self.settle_s:
            self._close()
            return
        if self._open is None:
            self._open = (t, position, t, position)
        else:
            t0, p0, _, _ = self._open
            self._open = (t0, p0, t, position)

    def _close(self) -> None:
        if self._open is not None:
            t0, p0, t1, p1 = self._open
            if t1 - t0 >= MIN_WINDOW_S:
                self._shift = self._shift + (p1 - p0)
                self._time += t1 - t0
            self._open = None

    def velocity(self) -> np.ndarray:
        """The current (world frame, m/s): zero until a still spell has been seen, and in
        still water."""
        shift, time = self._shift, self._time
        if self._open is not None and self._open[2] - self._open[0] >= MIN_WINDOW_S:
            t0, p0, t1, p1 = self._open
            shift, time = shift + (p1 - p0), time + (t1 - t0)
        if time <= 0:
            return np.zeros(3)
        v = shift / time
        return v if float(np.linalg.norm(v)) >= STILL_WATER_M_S else np.zeros(3)
