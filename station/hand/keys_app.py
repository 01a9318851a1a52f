"""`--keys`: the two sticks on the keyboard, in a terminal screen (Textual) that shows what
is demanded and what the vehicle does: each axis's demanded and measured rate, how it is
flown (directly, by brackets, or not at all), the prop commands and speeds, health, and the
session's events.

Default keys: w/s surge, a/d sway, r/f heave (translation); u/o roll, i/k pitch, j/l yaw
(rotation). Each press moves its axis one step (a fifth of its top rate); space centres
both sticks, Escape stops every command at once, q quits (props zeroed, vehicle disarmed,
the folder written), Ctrl-C interrupts as it does everywhere.

The session runs on a thread of its own, with its own event loop: drawing the screen takes
tens of milliseconds a frame, and the command stream must never wait for it (the vehicle's
watchdog would). The screen reads the session's Dashboard, a frozen value the session
remakes ten times a second, and hands each key's stick state to the session's loop.
"""

from __future__ import annotations

import asyncio
import signal
import threading
from collections.abc import Awaitable, Callable
from types import FrameType
from typing import TYPE_CHECKING, Any, ClassVar

from rich.table import Table
from rich.text import Text
from textual.app import App, ComposeResult
from textual.binding import BindingType
from textual.events import Key
from textual.timer import Timer
from textual.widgets import Footer, RichLog, Static

from ..planning.axes import AXES
from ..runtime.lockstep import lockstep_loop_factory
from .sticks import AllStop, InputLost, KeySticks, PilotInput, Quit, axis_unit, in_axis_units

if TYPE_CHECKING:
    from textual.pilot import Pilot

    from .session import Dashboard, HandSession, PilotResult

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
REFRESH_S = 0.2  # wall seconds between screen updates (a frame costs 30 to 60 ms)


def keys_of(axis: str) -> str:
    keys = [k for k, (a, _) in KEYMAP.items() if a == axis]
    return "/".join(sorted(keys, key=lambda k: -KEYMAP[k][1]))


class SessionThread:
    """A HandSession run on a thread of its own, fed from another (the screen's)."""

    def __init__(self, session: HandSession) -> None:
        self.session = session
        self.result: PilotResult | None = None
        self.error: BaseException | None = None
        self.done = threading.Event()
        self._loop: asyncio.AbstractEventLoop | None = None
        self._task: asyncio.Task[PilotResult] | None = None
        self._started = threading.Event()
        self._thread = threading.Thread(target=self._run, name="scamp-pilot-session", daemon=True)

    def start(self) -> None:
        self._thread.start()
        self._started.wait()

    def _run(self) -> None:
        try:
            with asyncio.Runner(loop_factory=lockstep_loop_factory) as runner:
                self._loop = runner.get_loop()
                self.result = runner.run(self._main())
        except BaseException as err:  # PilotError, LinkError, the interrupt: the caller's
            self.error = err
        finally:
            self._started.set()
            self.done.set()

    async def _main(self) -> PilotResult:
        self._task = asyncio.current_task()
        self._started.set()
        return await self.session.run(_Handed())

    def put(self, event: PilotInput) -> None:
        """Hand an input event to the session's loop (from any thread)."""
        loop = self._loop
        if loop is not None and not self.done.is_set():
            loop.call_soon_threadsafe(self.session.put, event)

    def interrupt(self) -> None:
        """Stop the session as Ctrl-C does (it disarms and writes its folder first)."""
        loop, task = self._loop, self._task
        if loop is not None and task is not None and not self.done.is_set():
            loop.call_soon_threadsafe(task.cancel)

    def join(self) -> None:
        self._thread.join()


class _Handed:
    """The keys' adapter, seen from the session: its events are handed in from the
    screen's thread, so there is nothing to feed here but to wait."""

    async def feed(self, session: HandSession) -> None:
        await asyncio.Event().wait()


class PilotApp(App[None]):
    """The pilot's screen. Each key's stick state goes to the session; the session's
    Dashboard and events are drawn every REFRESH_S; the screen ends with the session."""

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

    def __init__(self, flight: SessionThread) -> None:
        super().__init__()
        self.flight = flight
        self.session = flight.session
        self.keys = KeySticks()
        self._shown_events = 0
        # the widgets, held here: a redraw due as the app exits finds them, where a query
        # of the screen being taken down found none (and ended the flight with NoMatches)
        self._head_view = Static("meeting the vehicle ...", id="head")
        self._sticks_view = Static(id="sticks")
        self._props_view = Static(id="props")
        self._events_log = RichLog(id="events", wrap=True)
        self._redraws: Timer | None = None

    def compose(self) -> ComposeResult:
        yield self._head_view
        yield self._sticks_view
        yield self._props_view
        yield self._events_log
        yield Footer()

    def on_mount(self) -> None:
        self._redraws = self.set_interval(REFRESH_S, self.redraw)

    def on_key(self, event: Key) -> None:
        if event.key == "ctrl+c":  # the terminal is raw: Ctrl-C is a key here
            event.stop()
            self.interrupt()
            return
        move = KEYMAP.get(event.key)
        if move is not None:
            event.stop()
            self.flight.put(self.keys.press(*move))

    def interrupt(self) -> None:
        self.flight.interrupt()

    def action_centre(self) -> None:
        self.flight.put(self.keys.centre())

    def action_all_stop(self) -> None:
        self.keys.centre()
        self.flight.put(AllStop())

    def action_quit_flight(self) -> None:
        self.flight.put(Quit())

    def redraw(self) -> None:
        events = self.session.events
        for line in events[self._shown_events :]:
            self._events_log.write(line)
        self._shown_events = len(events)
        if self.flight.done.is_set():
            if self._redraws is not None:
                self._redraws.stop()
            self.exit()
            return
        board = self.session.board
        if board is None:
            return
        self._head_view.update(_head(board))
        self._sticks_view.update(_sticks(board))
        self._props_view.update(_props(board))


def _head(board: Dashboard) -> Text:
    flying = f"  flying {board.flying} by brackets" if board.flying else ""
    level = "  levelling" if board.levelling else ""
    kept = "" if board.kept > 0.999 else f"  8 bits carry {100 * board.kept:.0f}% of the demand"
    tripped = (
        "  (watchdog tripped: centre the sticks to re-arm)" if board.mode == "FAILSAFE" else ""
    )
    return Text(f" t={board.t:8.2f} s  {board.mode}{tripped}{flying}{level}{kept}", style="bold")


def _authority(board: Dashboard) -> str:
    """The authority the healthy props leave, as the pilot flies it."""
    direct = [a for a, how in zip(AXES, board.how, strict=True) if how == "direct"]
    assisted = [a for a, how in zip(AXES, board.how, strict=True) if how.startswith("brackets")]
    lost = [a for a, how in zip(AXES, board.how, strict=True) if how == "not flown"]
    text = f"authority: {', '.join(direct) or 'nothing'} direct"
    if assisted:
        text += f"; {', '.join(assisted)} by brackets"
    if lost:
        text += f"; {', '.join(lost)} not flown"
    return text


def _sticks(board: Dashboard) -> Table:
    table = Table(title=f"sticks  ({_authority(board)})", expand=True, title_justify="left")
    for column in ("axis", "keys", "demanded", "measured", "top", "flown"):
        table.add_column(column)
    for i, axis in enumerate(AXES):
        unit = axis_unit(axis)
        how = board.how[i]
        if board.flying == axis:
            how += " (flying)"
        if how == "not flown":
            how = "[red]not flown[/red]"
        table.add_row(
            axis,
            keys_of(axis),
            f"{in_axis_units(axis, board.demanded[i]):+8.2f} {unit}",
            f"{in_axis_units(axis, board.measured[i]):+8.2f} {unit}",
            f"{in_axis_units(axis, board.tops[i]):7.2f} {unit}",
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


def fly_with_keys(session: HandSession) -> SessionThread:
    """The screen in this (the main) thread until the session ends; Ctrl-C (a key, the
    terminal being raw), SIGINT, SIGTERM and SIGHUP interrupt the session, which disarms
    and writes its folder. The session thread, ended."""
    flight = SessionThread(session)
    app = PilotApp(flight)

    def on_signal(signum: int, frame: FrameType | None) -> None:
        app.interrupt()

    previous = signal.signal(signal.SIGINT, on_signal)  # SIGTERM, SIGHUP come through it
    try:
        flight.start()
        app.run()
        if not flight.done.is_set():  # the screen went away first (a crash of its own)
            flight.put(InputLost("the screen closed"))
        flight.join()
    finally:
        signal.signal(signal.SIGINT, previous)
    return flight


async def fly_with_test_pilot(
    session: HandSession,
    drive: Callable[[Pilot[Any]], Awaitable[None]],
    size: tuple[int, int] = (110, 40),
) -> SessionThread:
    """The screen under Textual's test pilot: `drive` presses the keys instead of a person
    (the tests, and the docs' picture of the screen). The session thread, ended."""
    flight = SessionThread(session)
    app = PilotApp(flight)
    flight.start()
    try:
        async with app.run_test(size=size) as pilot:
            while session.board is None and not flight.done.is_set():
                await asyncio.sleep(0.05)
            await drive(pilot)
            while not flight.done.is_set():
                await asyncio.sleep(0.05)
    finally:  # a drive that failed or was cancelled: the session stopped as by Ctrl-C
        flight.interrupt()
        await asyncio.to_thread(flight.join)
    return flight
