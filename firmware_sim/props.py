"""Six ducted-fan props: transport delay, first-order lag, and injected faults."""

from __future__ import annotations

import math
from collections import deque
from dataclasses import dataclass

from protocol import FaultKind
from protocol.vehicle import N_PROPS


@dataclass(slots=True)
class Fault:
    kind: FaultKind
    value: int = 0


class PropBank:
    """Prop speeds (command units) following their commands through delay and lag.

    The delay is a whole number of ticks (rounded); the lag is integrated exactly over
    a tick, and `advance` returns the mean speed over the tick so that the kinematics
    see the thrust the props really gave.
    """

    def __init__(self, tick_s: float, lag_s: float, delay_s: float) -> None:
        if lag_s < 0 or delay_s < 0:
            raise ValueError("lag and delay must not be negative")
        self.tick_s = tick_s
        self.lag_s = lag_s
        self.delay_ticks = round(delay_s / tick_s)
        self._decay = math.exp(-tick_s / lag_s) if lag_s > 0 else 0.0
        # mean over a tick of the lag's response, as a weight on the starting value
        self._mean_weight = (lag_s / tick_s) * (1.0 - self._decay) if lag_s > 0 else 0.0
        self.faults: dict[int, Fault] = {}
        self.reset()

    def reset(self) -> None:
        self._pipeline: deque[tuple[int, ...]] = deque(
            [(0,) * N_PROPS] * self.delay_ticks, maxlen=self.delay_ticks or None
        )
        self._lagged = [0.0] * N_PROPS
        self.speeds = [0.0] * N_PROPS
        self.faults.clear()

    def set_fault(self, prop: int, kind: FaultKind, value: int) -> None:
        if kind is FaultKind.RECOVER:
            self.faults.pop(prop, None)
        else:
            self.faults[prop] = Fault(kind, value)

    @property
    def health_bits(self) -> int:
        """STATUS prop_ok: DEAD and STUCK clear the bit, WEAK is silent."""
        bits = 0
        for prop in range(1, N_PROPS + 1):
            fault = self.faults.get(prop)
            if fault is None or fault.kind is FaultKind.WEAK:
                bits |= 1 << (prop - 1)
        return bits

    def advance(self, commands: tuple[int, ...]) -> list[float]:
        """One tick with `commands` entering the delay line; returns each prop's mean speed."""
        if self.delay_ticks:
            delayed = self._pipeline[0]
            self._pipeline.append(commands)
        else:
            delayed = commands
        decay, weight = self._decay, self._mean_weight
        lagged = self._lagged
        mean = [0.0] * N_PROPS
        speeds = self.speeds
        faults = self.faults
        for i in range(N_PROPS):
            target = delayed[i]
            start = lagged[i]
            end = target + (start - target) * decay
            avg = target + (start - target) * weight
            lagged[i] = end
            if faults:
                fault = faults.get(i + 1)
                if fault is not None:
                    if fault.kind is FaultKind.DEAD:
                        end = avg = 0.0
                    elif fault.kind is FaultKind.STUCK:
                        end = avg = float(fault.value)
                    elif fault.kind is FaultKind.WEAK:
                        gain = fault.value / 100.0
                        end *= gain
                        avg *= gain
            speeds[i] = end
            mean[i] = avg
        return mean
