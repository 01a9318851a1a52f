"""`--fault PROPS:KIND[@T]`: a fault a pilot rehearses with, injected on a simulator at T
vehicle seconds after arming (at once without @T). KIND is DEAD, STUCK=units (-128..127),
WEAK=percent (0..100) or RECOVER: `5,6:DEAD@10`, `3:STUCK=20`, `1:WEAK=50@5`."""

from __future__ import annotations

import math
import re
from dataclasses import dataclass

import protocol as p
from protocol.vehicle import N_PROPS

_FAULT = re.compile(
    r"^\s*([0-9,\s]+):\s*([A-Za-z]+)\s*(?:=\s*(-?\d+))?\s*(?:@\s*([0-9.eE+-]+))?\s*$"
)


class FaultSpecError(ValueError):
    """A --fault that cannot be read: the message names what is wrong."""


@dataclass(frozen=True)
class PilotFault:
    props: tuple[int, ...]
    kind: p.FaultKind
    value: int = 0
    at: float | None = None  # vehicle seconds after arming; None: at once


def parse_fault(text: str) -> PilotFault:
    m = _FAULT.match(text)
    if m is None:
        raise FaultSpecError(
            f"--fault {text!r}: write PROPS:KIND[@T], e.g. 5,6:DEAD@10 or 3:STUCK=20"
        )
    props_text, kind_text, value_text, at_text = m.groups()
    try:
        props = tuple(int(x) for x in props_text.replace(" ", "").split(",") if x)
    except ValueError:
        raise FaultSpecError(f"--fault {text!r}: props are numbers 1..{N_PROPS}") from None
    if not props or any(not 1 <= n <= N_PROPS for n in props):
        raise FaultSpecError(f"--fault {text!r}: props are numbers 1..{N_PROPS}")
    try:
        kind = p.FaultKind[kind_text.upper()]
    except KeyError:
        raise FaultSpecError(
            f"--fault {text!r}: KIND is one of {', '.join(k.name for k in p.FaultKind)}"
        ) from None
    needs_value = kind in (p.FaultKind.STUCK, p.FaultKind.WEAK)
    if needs_value and value_text is None:
        raise FaultSpecError(f"--fault {text!r}: {kind.name} needs a value ({kind.name}=N)")
    if not needs_value and value_text is not None:
        raise FaultSpecError(f"--fault {text!r}: {kind.name} takes no value")
    value = int(value_text) if value_text is not None else 0
    try:
        for prop in props:
            p.SimFault(prop, kind, value)
    except p.FieldValueError as err:
        raise FaultSpecError(f"--fault {text!r}: {err}") from None
    at = None
    if at_text is not None:
        try:
            at = float(at_text)
        except ValueError:
            at = math.nan
        if not (math.isfinite(at) and at >= 0):
            raise FaultSpecError(f"--fault {text!r}: @T is vehicle seconds after arming, >= 0")
    return PilotFault(props, kind, value, at)
