"""`--keys`: the two sticks on the keyboard, in a terminal screen (Textual) that shows what
is demanded and what the vehicle does: each axis's demanded and measured rate, how it is
flown (directly, by brackets, or not at all), the prop commands and speeds, health, and the
session's events.

Default keys: w/s surge, a/d sway, r/f heave (translation); u/o roll, i/k pitch, j/l yaw
(rotation). Each press moves its axis one step (a fifth of its top rate); space centres
both sticks, Escape stops every command at once, q quits (props zeroed, vehicle disarmed,
the folder written), Ctrl-C interrupts as it does everywhere.
"""

from __future__ import annotations

import os
import signal
from collections.abc import Awaitable, Callable
from typing import TYPE_CHECKING, Any, ClassVar

from rich.table import Table
from rich.text import Text
from textual.app import App, ComposeResult
from textual.binding import BindingType
from textual.events import Key
from textual.widgets import Footer, RichLog, Static

from .sticks import AXES, AllStop, KeySticks, Quit, axis_unit, in_axis_units

if TYPE_CHECKING:
    from textual.pilot import Pilot

    from .session import Dashboard, HandSession

#: key -> (axis, direction)
KEYMAP: dict[str, tuple[str, int]] = {
    "w": ("surge", 1),
    "s": ("surge", -1),
    "a": ("sway", -1),
    "d": ("sway", 1),
    "r": ("heave", -1),
    "f": ("heave", 1),
    "u": ("roll", -1),
    "o": ("roll", 1),
    "i": ("pitch", 1),
    "k": ("pitch", -1),
    "j": ("yaw", -1),
    "l": ("yaw", 1),
}
REFRESH_S = 0.1  # wall seconds between screen updates


def keys_of(axis: str) -> str:
    keys = [k for k, (a, _) in KEYMAP.items() if a == axis]
    return "/".join(sorted(keys, key=lambda k: -KEYMAP[k][1]))


class PilotApp(App[None]):
    """The pilot's screen. It puts each key's stick state on the session's queue and
    draws the session's dashboard every REFRESH_S."""

    TITLE = "scamp-station pilot"
    CSS = """
    #head { height: 1; background: $primary-background; }
    #sticks { height: auto; }
    #props { height: auto; }
    #events { height: 1fr; border: round $secondary; }
    """
    BINDINGS: ClassVar[list[BindingType]] = [
        ("q", "quit_flight", "quit"),
        ("escape", "all_stop", "all stop"),
        ("space", "centre", "centre"),
    ]

    def __init__(self, session: HandSession) -> None:
        super().__init__()
        self.session = session
        self.keys = KeySticks()
        self._shown_events = 0

    def compose(self) -> ComposeResult:
        yield Static("meeting the vehicle ...", id="head")
        yield Static(id="sticks")
        yield Static(id="props")
        yield RichLog(id="events", wrap=True)
        yield Footer()

    def on_mount(self) -> None:
        self.set_interval(REFRESH_S, self.redraw)

    def on_key(self, event: Key) -> None:
        if event.key == "ctrl+c":  # the terminal is raw: Ctrl-C is a key here
            event.stop()
            os.kill(os.getpid(), signal.SIGINT)
            return
        move = KEYMAP.get(event.key)
        if move is not None:
            event.stop()
            self.session.put(self.keys.press(*move))

    def action_centre(self) -> None:
        self.session.put(self.keys.centre())

    def action_all_stop(self) -> None:
        self.keys.centre()
        self.session.put(AllStop())

    def action_quit_flight(self) -> None:
        self.session.put(Quit())
        self.exit()

    def redraw(self) -> None:
        log = self.query_one("#events", RichLog)
        events = self.session.events
        for line in events[self._shown_events :]:
            log.write(line)
        self._shown_events = len(events)
        board = self.session.dashboard()
        if board is None:
            return
        self.query_one("#head", Static).update(_head(board))
        self.query_one("#sticks", Static).update(_sticks(board, self.session))
        self.query_one("#props", Static).update(_props(board))


def _head(board: Dashboard) -> Text:
    flying = f"  flying {board.flying} by brackets" if board.flying else ""
    level = "  levelling" if board.levelling else ""
    kept = "" if board.kept > 0.999 else f"  8 bits carry {100 * board.kept:.0f}% of the demand"
    return Text(f" t={board.t:8.2f} s  {board.mode}{flying}{level}{kept}", style="bold")


def _sticks(board: Dashboard, session: HandSession) -> Table:
    table = Table(title="sticks", expand=True, title_justify="left")
    for column in ("axis", "keys", "demanded", "measured", "top", "flown"):
        table.add_column(column)
    flight = session.flight
    assisted = {a.axis: a for a in flight.assisted()} if flight is not None else {}
    for i, axis in enumerate(AXES):
        unit = axis_unit(axis)
        top = flight.top(axis) if flight is not None else 0.0
        if axis in board.direct:
            how = "direct"
        elif axis in assisted:
            a = assisted[axis]
            how = f"brackets of {a.first} and {a.second}"
            if board.flying == axis:
                how += " (flying)"
        else:
            how = "[red]not flown[/red]"
        table.add_row(
            axis,
            keys_of(axis),
            f"{in_axis_units(axis, board.demanded[i]):+8.2f} {unit}",
            f"{in_axis_units(axis, board.measured[i]):+8.2f} {unit}",
            f"{in_axis_units(axis, top):7.2f} {unit}",
            how,
        )
    return table


def _props(board: Dashboard) -> Table:
    table = Table(title="props", expand=True, title_justify="left")
    table.add_column("")
    for n in range(1, 7):
        table.add_column(f"prop {n}", justify="right")
    table.add_row("command", *(str(c) for c in board.command))
    speeds = board.speeds or (0,) * 6
    table.add_row("speed", *(str(s) for s in speeds))
    table.add_row(
        "health",
        *("ok" if board.prop_ok >> i & 1 else "[red]FAILED[/red]" for i in range(6)),
    )
    return table


class KeysInput:
    """The keyboard adapter: the screen runs until q (or a failure, which is a lost input).
    `drive`: a coroutine given Textual's test pilot, which presses the keys instead of a
    person (the tests, and a screenshot for the docs); the screen then runs headless."""

    def __init__(self, drive: Callable[[Pilot[Any]], Awaitable[None]] | None = None) -> None:
        self.drive = drive
        self.app: PilotApp | None = None

    async def feed(self, session: HandSession) -> None:
        self.app = app = PilotApp(session)
        if self.drive is None:
            await app.run_async()
        else:
            async with app.run_test(size=(110, 40)) as pilot:
                await self.drive(pilot)
