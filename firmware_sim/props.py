"""Six ducted-fan props: each through its own transport delay, command-to-speed curve and
first-order lag (forward and reverse; firmware_sim.prop_profile), then injected faults."""

from __future__ import annotations

import math
from collections import deque
from dataclasses import dataclass

from protocol import FaultKind
from protocol.vehicle import N_PROPS

from .prop_profile import PropProfile


@dataclass(slots=True)
class Fault:
    kind: FaultKind
    value: int = 0


def _lag_terms(lag_s: float, tick_s: float) -> tuple[float, float]:
    """(decay over a tick, mean over the tick as a weight on the starting value) of a
    first-order lag, integrated exactly."""
    if lag_s <= 0:
        return 0.0, 0.0
    decay = math.exp(-tick_s / lag_s)
    return decay, (lag_s / tick_s) * (1.0 - decay)


class PropBank:
    """Prop speeds (command units) following their commands.

    Each prop's delay is a whole number of ticks (rounded); its lag is integrated exactly
    over a tick, with the forward time constant while it heads for a forward speed (or
    coasts from one) and the reverse one otherwise; `advance` returns the mean speed over
    the tick so that the kinematics see the thrust the props really gave.
    """

    def __init__(self, tick_s: float, profile: PropProfile) -> None:
        self.tick_s = tick_s
        self.profile = profile
        self.delay_ticks = [round(p.delay_s / tick_s) for p in profile.props]
        self._lag = [
            (_lag_terms(p.lag_forward_s, tick_s), _lag_terms(p.lag_reverse_s, tick_s))
            for p in profile.props
        ]
        # the command-to-speed curve, where a prop has one (an ideal prop's speed = command)
        self._curve = [None if p.ideal else p.steady_speed for p in profile.props]
        self.faults: dict[int, Fault] = {}
        self.reset()

    def reset(self) -> None:
        self._pipelines: list[deque[int] | None] = [
            deque([0] * d, maxlen=d) if d else None for d in self.delay_ticks
        ]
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
        """One tick with `commands` entering the delay lines; returns each prop's mean speed."""
        lagged = self._lagged
        mean = [0.0] * N_PROPS
        speeds = self.speeds
        faults = self.faults
        for i in range(N_PROPS):
            line = self._pipelines[i]
            if line is not None:
                command = line[0]
                line.append(commands[i])
            else:
                command = commands[i]
            curve = self._curve[i]
            target = float(command) if curve is None else curve(command)
            start = lagged[i]
            forward = target > 0 or (target == 0 and start > 0)
            decay, weight = self._lag[i][0 if forward else 1]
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
