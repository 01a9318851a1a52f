"""A file of timed stick states, flown as a pilot would: a rehearsal anyone can repeat, and
how the tests fly the vehicle by hand. TOML, one `[[at]]` table per moment, `t` in vehicle
seconds after arming, each axis a fraction -1..1 of its top rate (axes not named are
centred), or one of `centre`, `escape`, `quit`, `lost` (the device unplugged) set true:

    [[at]]
    t = 0.0
    yaw = 0.5
    [[at]]
    t = 20.0
    centre = true
    [[at]]
    t = 30.0
    quit = true

A file that ends without `quit` quits at its last moment."""

from __future__ import annotations

import math
import tomllib
from dataclasses import dataclass
from pathlib import Path
from typing import TYPE_CHECKING

from ..planning.axes import AXES
from .sticks import CENTRED, AllStop, InputLost, PilotInput, Quit, Sticks

if TYPE_CHECKING:
    from .session import HandSession

ACTIONS: dict[str, PilotInput] = {
    "centre": CENTRED,
    "escape": AllStop(),
    "quit": Quit(),
    "lost": InputLost("the script says the device was unplugged"),
}


class ScriptError(ValueError):
    """The file cannot be flown: the message names the moment and the key."""


@dataclass(frozen=True)
class Moment:
    t: float
    event: PilotInput


def read_script(path: str | Path) -> tuple[Moment, ...]:
    name = str(path)
    try:
        data = tomllib.loads(Path(path).read_text())
    except OSError as err:
        raise ScriptError(f"{name}: {err.strerror or err}") from None
    except tomllib.TOMLDecodeError as err:
        raise ScriptError(f"{name}: not TOML ({err})") from None
    moments = data.get("at")
    extra = sorted(set(data) - {"at", "description"})
    if extra:
        raise ScriptError(f"{name}: unknown key {extra[0]!r} (the moments are [[at]] tables)")
    if not isinstance(moments, list) or not moments:
        raise ScriptError(f"{name}: no [[at]] moments")
    out: list[Moment] = []
    last = -math.inf
    for n, table in enumerate(moments, 1):
        where = f"{name}: at[{n}]"
        if not isinstance(table, dict):
            raise ScriptError(f"{where} is not a table")
        t = table.get("t")
        if isinstance(t, bool) or not isinstance(t, int | float) or not math.isfinite(t) or t < 0:
            raise ScriptError(f"{where}.t must be vehicle seconds >= 0, got {t!r}")
        if t < last:
            raise ScriptError(f"{where}.t = {t} is before the moment above it ({last})")
        last = float(t)
        unknown = sorted(set(table) - {"t", *AXES, *ACTIONS})
        if unknown:
            raise ScriptError(
                f"{where}: unknown key {unknown[0]!r} (axes: {', '.join(AXES)}; actions: "
                f"{', '.join(ACTIONS)})"
            )
        actions = [a for a in ACTIONS if table.get(a) is True]
        axes = {a: table[a] for a in AXES if a in table}
        if (actions and axes) or len(actions) > 1:
            raise ScriptError(f"{where}: one action or some axes, not both")
        if actions:
            out.append(Moment(float(t), ACTIONS[actions[0]]))
            continue
        for axis, value in axes.items():
            if (
                isinstance(value, bool)
                or not isinstance(value, int | float)
                or not -1 <= value <= 1
            ):
                raise ScriptError(
                    f"{where}.{axis} must be a fraction -1..1 of its top, got {value!r}"
                )
        out.append(Moment(float(t), Sticks(**{a: float(v) for a, v in axes.items()})))
    return tuple(out)


class ScriptedInput:
    """Each moment put on the session's queue at its vehicle time."""

    def __init__(self, moments: tuple[Moment, ...]) -> None:
        self.moments = moments

    async def feed(self, session: HandSession) -> None:
        await session.armed()
        start = session.t_armed
        for moment in self.moments:
            await session.sleep_until(start + moment.t)
            session.put(moment.event)
            if isinstance(moment.event, Quit | InputLost):
                return
        session.put(Quit())
