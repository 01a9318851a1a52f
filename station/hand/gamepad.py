"""`--gamepad`: two analogue sticks and the triggers through SDL (PySDL2, with the SDL
library pysdl2-dll ships), mapped by a small TOML file (`bundled/gamepads/default.toml`).

The adapter polls the pad at the stream's rate and puts a stick state on the session's
queue whenever one changes; the pad unplugged (SDL's JOYDEVICEREMOVED) is a lost input."""

from __future__ import annotations

import asyncio
import ctypes
import math
import tomllib
from dataclasses import dataclass
from importlib import resources
from pathlib import Path
from typing import TYPE_CHECKING, Any

from ..planning.axes import AXES
from .sticks import CENTRED, AllStop, Quit, Sticks

if TYPE_CHECKING:
    from .session import HandSession

POLL_S = 0.02  # wall seconds between reads of the pad
AXIS_FULL = 32767.0
BUTTONS = ("centre", "stop", "quit")


class GamepadError(Exception):
    """No pad, no SDL, or a map that cannot be read: one line."""


@dataclass(frozen=True)
class AxisBinding:
    axis: int | None = None
    scale: float = 1.0
    triggers: tuple[int, int] | None = None
    buttons: tuple[int, int] | None = None


@dataclass(frozen=True)
class GamepadMap:
    deadzone: float
    axes: dict[str, AxisBinding]
    buttons: dict[str, int]

    def sticks(self, axis_value: Any, button: Any) -> Sticks:
        """The stick state from the pad's raw axes (-32768..32767) and buttons (0/1)."""

        def dead(v: float) -> float:
            if abs(v) < self.deadzone:
                return 0.0
            return math.copysign((abs(v) - self.deadzone) / (1.0 - self.deadzone), v)

        values: dict[str, float] = {}
        for name, b in self.axes.items():
            if b.axis is not None:
                values[name] = dead(b.scale * max(-1.0, axis_value(b.axis) / AXIS_FULL))
            elif b.triggers is not None:
                plus, minus = ((axis_value(i) / AXIS_FULL + 1.0) / 2.0 for i in b.triggers)
                values[name] = dead(max(0.0, plus) - max(0.0, minus))
            elif b.buttons is not None:
                values[name] = float(button(b.buttons[0])) - float(button(b.buttons[1]))
        return Sticks(**values)


def default_map_text() -> str:
    return resources.files("station").joinpath("bundled/gamepads/default.toml").read_text()


def read_map(path: str | Path | None = None) -> GamepadMap:
    """The pad's map: a file the user edited, or the bundled default."""
    name = str(path) if path is not None else "the bundled gamepad map"
    try:
        text = Path(path).read_text() if path is not None else default_map_text()
        data = tomllib.loads(text)
    except OSError as err:
        raise GamepadError(f"{name}: {err.strerror or err}") from None
    except tomllib.TOMLDecodeError as err:
        raise GamepadError(f"{name}: not TOML ({err})") from None
    unknown = sorted(set(data) - {"deadzone", "axes", "buttons"})
    if unknown:
        raise GamepadError(f"{name}: unknown key {unknown[0]!r} (deadzone, [axes], [buttons])")
    deadzone = data.get("deadzone", 0.12)
    if isinstance(deadzone, bool) or not isinstance(deadzone, int | float) or not 0 <= deadzone < 1:
        raise GamepadError(f"{name}: deadzone must be a fraction 0..1 of a stick's travel")
    axes: dict[str, AxisBinding] = {}
    for axis, spec in dict(data.get("axes", {})).items():
        where = f"{name}: axes.{axis}"
        if axis not in AXES:
            raise GamepadError(f"{where}: no such axis (axes: {', '.join(AXES)})")
        if not isinstance(spec, dict) or len(set(spec) & {"axis", "triggers", "buttons"}) != 1:
            raise GamepadError(
                f"{where}: give one of axis = N, triggers = [P, M], buttons = [P, M]"
            )
        extra = sorted(set(spec) - {"axis", "scale", "triggers", "buttons"})
        if extra:
            raise GamepadError(f"{where}: unknown key {extra[0]!r}")
        axes[axis] = _binding(where, spec)
    buttons: dict[str, int] = {}
    for action, number in dict(data.get("buttons", {})).items():
        if action not in BUTTONS:
            raise GamepadError(f"{name}: buttons.{action}: no such action ({', '.join(BUTTONS)})")
        buttons[action] = _index(f"{name}: buttons.{action}", number)
    return GamepadMap(float(deadzone), axes, buttons)


def _index(where: str, value: object) -> int:
    if isinstance(value, bool) or not isinstance(value, int) or not 0 <= value < 64:
        raise GamepadError(f"{where} must be an SDL number 0..63, got {value!r}")
    return value


def _binding(where: str, spec: dict[str, Any]) -> AxisBinding:
    if "axis" in spec:
        scale = spec.get("scale", 1.0)
        if (
            isinstance(scale, bool)
            or not isinstance(scale, int | float)
            or not math.isfinite(scale)
        ):
            raise GamepadError(f"{where}.scale must be a number")
        return AxisBinding(axis=_index(f"{where}.axis", spec["axis"]), scale=float(scale))
    if "scale" in spec:
        raise GamepadError(f"{where}: scale goes with axis = N")
    key = "triggers" if "triggers" in spec else "buttons"
    pair = spec[key]
    if not isinstance(pair, list) or len(pair) != 2:
        raise GamepadError(f"{where}.{key} must be [PLUS, MINUS]")
    both = (_index(f"{where}.{key}", pair[0]), _index(f"{where}.{key}", pair[1]))
    return AxisBinding(triggers=both) if key == "triggers" else AxisBinding(buttons=both)


def _sdl() -> Any:
    try:
        import sdl2
    except ImportError as err:  # no SDL library to load, or PySDL2 missing
        raise GamepadError(
            f"--gamepad needs SDL: pip install 'scamp-station[gamepad]' ({err})"
        ) from None
    return sdl2


def open_pad(index: int = 0) -> Any:
    """SDL started and pad `index` opened; raises GamepadError when there is none."""
    sdl2 = _sdl()
    sdl2.SDL_SetHint(sdl2.SDL_HINT_JOYSTICK_ALLOW_BACKGROUND_EVENTS, b"1")
    if (
        sdl2.SDL_WasInit(sdl2.SDL_INIT_JOYSTICK) == 0
        and sdl2.SDL_InitSubSystem(sdl2.SDL_INIT_JOYSTICK) != 0
    ):
        raise GamepadError(f"SDL cannot start its joysticks: {sdl2.SDL_GetError().decode()}")
    count = sdl2.SDL_NumJoysticks()
    if index >= count:
        raise GamepadError(
            f"no gamepad {index} (SDL sees {count}): plug one in, or fly with --keys"
        )
    pad = sdl2.SDL_JoystickOpen(index)
    if not pad:
        raise GamepadError(f"SDL cannot open gamepad {index}: {sdl2.SDL_GetError().decode()}")
    return pad


class GamepadInput:
    """The pad's adapter. `pad`: an SDL joystick already opened (open_pad)."""

    def __init__(self, pad: Any, mapping: GamepadMap) -> None:
        self.pad = pad
        self.mapping = mapping
        self.name = (_sdl().SDL_JoystickName(pad) or b"?").decode(errors="replace")

    async def feed(self, session: HandSession) -> None:
        sdl2 = _sdl()
        pad = self.pad
        pad_id = sdl2.SDL_JoystickInstanceID(pad)
        await session.armed()
        session.say(f"gamepad {self.name!r}: {', '.join(sorted(self.mapping.axes))} mapped")
        last: Sticks | None = None
        held = dict.fromkeys(BUTTONS, False)
        event = sdl2.SDL_Event()
        try:
            while True:
                while sdl2.SDL_PollEvent(ctypes.byref(event)):
                    if event.type == sdl2.SDL_JOYDEVICEREMOVED and event.jdevice.which == pad_id:
                        return  # unplugged: the session takes it as a lost input
                sdl2.SDL_JoystickUpdate()
                if not sdl2.SDL_JoystickGetAttached(pad):
                    return
                for action, number in self.mapping.buttons.items():
                    down = bool(sdl2.SDL_JoystickGetButton(pad, number))
                    if down and not held[action]:
                        if action == "quit":
                            session.put(Quit())
                            return
                        if action == "stop":
                            session.put(AllStop())
                        else:
                            session.put(CENTRED)
                        last = CENTRED
                    held[action] = down
                sticks = self.mapping.sticks(
                    lambda i: sdl2.SDL_JoystickGetAxis(pad, i),
                    lambda i: sdl2.SDL_JoystickGetButton(pad, i),
                )
                if sticks != last and not held["stop"]:
                    session.put(sticks)
                    last = sticks
                await asyncio.sleep(POLL_S)
        finally:
            sdl2.SDL_JoystickClose(pad)
