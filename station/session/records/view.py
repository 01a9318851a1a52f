"""What the operator sees while a session runs: a rich live panel on a terminal, plain
lines otherwise (a log, a CI job)."""

from __future__ import annotations

import sys
import time
from typing import TYPE_CHECKING, Any

import protocol as p

from ...planning.poses import errors, pose_matrix

if TYPE_CHECKING:
    from .progress import SessionProgress


def health_text(prop_ok: int) -> str:
    """Each prop by number, a failed one marked: '1 2 3 4 5x 6x'."""
    return " ".join(f"{i + 1}" if prop_ok >> i & 1 else f"{i + 1}x" for i in range(6))


def props_text(values: tuple[int, ...]) -> str:
    """Six prop values (commands or speeds, in command units) in signed columns."""
    return " ".join(f"{v:+4d}" for v in values)


def flight_share(now: float, start: float, t_f: float) -> float:
    """The share of a flight of t_f seconds begun at `start` flown by `now`."""
    return min(1.0, max(0.0, (now - start) / t_f)) if t_f > 0 else 1.0


def _bar(share: float, width: int) -> str:
    filled = round(share * width)
    return f"[{'#' * filled}{'.' * (width - filled)}]"


def progress_text(now: float, start: float, t_f: float, width: int = 20) -> str:
    """'[#######.............] 35% of 16.0 s' for a flight of t_f seconds begun at `start`."""
    share = flight_share(now, start, t_f)
    return f"{_bar(share, width)} {100 * share:3.0f}% of {t_f:.1f} s"


def session_progress_text(legs_flown: float, legs: int, width: int = 20) -> str:
    """'[######..............] 1.8 of 6 legs': the whole session's legs, the one under way
    by its share flown (Level 1's corrections at a maneuver's end are not legs)."""
    share = min(1.0, legs_flown / legs) if legs else 1.0
    return f"{_bar(share, width)} {legs_flown:.1f} of {legs} legs"


class SessionView:
    """`quiet`: keep the events (`events`) and print nothing, as a campaign's runs do."""

    def __init__(
        self, name: str, live: bool | None = None, console: Any = None, quiet: bool = False
    ) -> None:
        self.name = name
        self.quiet = quiet
        self.live_mode = not quiet and (sys.stdout.isatty() if live is None else live)
        self._live: Any = None
        self._status: p.Status | None = None
        self._pose: p.Pose | None = None
        self._link: dict[str, object] = {}
        self._state: SessionProgress | None = None
        self._commands: tuple[int, ...] = (0,) * 6
        self._events: list[str] = []
        self._last = 0.0
        if self.live_mode:
            try:
                from rich.live import Live

                self._live = Live(
                    self._render(), refresh_per_second=4, transient=False, console=console
                )
                self._live.start()
            except ImportError:
                self.live_mode = False

    def event(self, text: str) -> None:
        self._events.append(text)
        if self.quiet:
            return
        if self._live is None:
            print(f"[{self.name}] {text}", flush=True)
        else:
            self._live.update(self._render())

    @property
    def events(self) -> list[str]:
        return list(self._events)

    def status(
        self,
        msg: p.Status,
        link: dict[str, object],
        state: SessionProgress,
        commands: tuple[int, ...] | None = None,
    ) -> None:
        self._status, self._link, self._state = msg, link, state
        if commands is not None:
            self._commands = commands
        self._refresh()

    def pose(self, msg: p.Pose, state: SessionProgress) -> None:
        self._pose, self._state = msg, state
        self._refresh()

    def _refresh(self) -> None:
        if self._live is not None and time.monotonic() - self._last > 0.25:
            self._last = time.monotonic()
            self._live.update(self._render())

    def _render(self) -> Any:
        from rich.markup import escape
        from rich.panel import Panel
        from rich.table import Table

        grid = Table.grid(padding=(0, 2))

        def row(label: str, text: str) -> None:
            grid.add_row(escape(label), escape(text))  # plain text: "[###...]" is no markup

        st, po, state = self._status, self._pose, self._state
        if state is not None:
            of = f" of {state.maneuvers}" if state.maneuvers else ""
            row("maneuver", f"{state.maneuver_index}{of}: {state.activity}")
            flown = float(state.legs_done)
            if state.flight is not None and st is not None:
                start, t_f = state.flight
                row("flight", progress_text(st.time_ms / 1000, start, t_f))
                if state.activity.startswith("leg"):
                    flown += flight_share(st.time_ms / 1000, start, t_f)
            if state.legs:
                row("session", session_progress_text(flown, state.legs))
            row("authority", str(state.authority))
        if po is not None:
            x, y, z = po.position_m
            row("pose", f"t={po.time_ms / 1000:8.2f}s  x {x:+.4f}  y {y:+.4f}  z {z:+.4f} m")
            if state is not None and state.target is not None:
                tx, ty, tz = state.target[:3, 3]
                dp, da = errors(pose_matrix(po), state.target)
                row(
                    "target",
                    f"x {tx:+.4f}  y {ty:+.4f}  z {tz:+.4f} m   off by {dp:.1f} mm, {da:.2f} deg",
                )
        row("commands", props_text(self._commands))
        if st is not None:
            row("speeds", props_text(st.prop_speeds))
            row("health", f"{health_text(st.prop_ok)}   mode {st.mode.name}")
        if self._link:
            row("link", ", ".join(f"{k} {v}" for k, v in self._link.items()))
        for e in self._events[-6:]:
            row("", e)
        return Panel(grid, title=escape(f"scamp-station: {self.name}"))

    def close(self) -> None:
        if self._live is not None:
            self._live.update(self._render())
            self._live.stop()
            self._live = None
