"""One hand-flown session: the vehicle met and armed, the pilot's input streamed as prop
commands, the folder recorded like a session's; however it ends (q, Escape then q, a lost
input device, a dead link, Ctrl-C, SIGTERM, SIGHUP), the vehicle is left disarmed at zero."""

from __future__ import annotations

import asyncio
import contextlib
import json
import math
import shutil
import time
from collections.abc import Callable
from contextlib import AsyncExitStack
from dataclasses import dataclass
from pathlib import Path
from typing import Any, Protocol

import protocol as p
from protocol.vehicle import DEFAULT_BAUD, Calibration
from scamp_cli import (
    EXIT_FAILED,
    EXIT_INTERRUPTED,
    EXIT_LINK_FAILED,
    EXIT_PASSED,
    package_version,
)
from scamp_cli.keys import SigningKey

from ..planning.axes import AXES
from ..planning.bracket_cycles import direct_axes
from ..planning.poses import pose_matrix
from ..planning.prop_specs import VehicleProfile
from ..runtime.frame_log import FILE_NAME as FRAME_LOG
from ..runtime.frame_log import FrameLog
from ..runtime.link import VehicleLink
from ..runtime.ports import in_process_url
from ..runtime.sim_process import SimProcess, embedded_vehicle_words
from ..runtime.streamer import CommandStreamer
from ..session.records.folder import SessionFolder
from ..session.records.folder_writes import FolderWrites
from ..session.records.foxglove_record import FoxgloveRecord
from ..session.records.live_view import LiveView
from ..session.records.outputs import SessionOutputs
from ..session.spec.config import SessionError
from .faults import PilotFault
from .flight import DEFAULT_PERIOD_S, CycleBook, HandFlight
from .mixer import Mixer
from .sticks import AllStop, InputLost, PilotInput, Quit, Sticks, in_axis_units

STATUS_MS = 100
POSE_MS = 100
STREAM_HZ = 50.0
DEMAND_LOG_S = 0.2  # vehicle seconds between the demand channel's records while flying
LOST_WAIT_S = 1.5  # vehicle seconds to see the watchdog trip once the input is lost
BOARD_EVERY = 5  # stream deadlines between two Dashboards (10 a second at 50 Hz)


class PilotError(Exception):
    """Bad input, found before anything moved: one line, exit 2."""


@dataclass(frozen=True)
class PilotOptions:
    port: str | None = None  # None: the embedded vehicle
    out: str | Path = "results"
    clock: str = "real-time"  # or "lockstep" (the embedded vehicle in this process)
    time_scale: int = 1
    seed: int = 0
    key: SigningKey | None = None
    faults: tuple[PilotFault, ...] = ()
    foxglove_port: int | None = None
    foxglove_host: str = "127.0.0.1"
    period_s: float = DEFAULT_PERIOD_S
    lag_s: float = 0.3
    profile: VehicleProfile | None = None
    sim_args: tuple[str, ...] = ()
    plot: bool = True
    name: str = "pilot"


@dataclass(frozen=True)
class Dashboard:
    """What the screen shows, at one moment of vehicle time: a frozen value the session
    makes, so that a screen on another thread reads it whole."""

    t: float
    demanded: tuple[float, ...]  # rad/s and m/s, in AXES order
    measured: tuple[float, ...]
    tops: tuple[float, ...]  # full stick on each axis, as it is flown now
    how: tuple[str, ...]  # each axis: direct, brackets of A and B, or not flown
    command: tuple[int, ...]
    speeds: tuple[int, ...] | None
    prop_ok: int
    mode: str
    flying: str | None  # the axis a bracket cycle flies now
    levelling: bool
    kept: float


@dataclass(frozen=True)
class PilotResult:
    folder: Path
    ended: str  # quit, input lost, link failed, interrupted
    exit_status: int
    lines: tuple[str, ...]


class InputSource(Protocol):
    """An input device's adapter: it puts the pilot's input on the session's queue until
    the session ends; returning (or failing) before a Quit is a lost input device."""

    async def feed(self, session: HandSession) -> None: ...


class HandSession:
    def __init__(self, options: PilotOptions, say: Callable[[str], None] | None = None) -> None:
        self.options = options
        self.embedded = options.port is None
        stamp = time.strftime("%Y%m%d-%H%M%S")
        self.folder = Path(options.out) / f"{options.name}-{stamp}"
        self.writes = FolderWrites()
        self.book = CycleBook(Calibration(), options.period_s, options.lag_s)
        self.flight: HandFlight | None = None
        self.link: VehicleLink | None = None
        self.record: FoxgloveRecord | None = None
        self.events: list[str] = []
        self._say_out = say
        self._inputs: asyncio.Queue[PilotInput] = asyncio.Queue()
        self._armed = asyncio.Event()
        self._status: p.Status | None = None
        self._alive = True  # the pilot's input is alive: the stream feeds the watchdog
        self._failsafe_at: float | None = None
        self._t_armed = 0.0
        self._demands = 0
        self._last_demand_log = -math.inf
        self._demand_channel: Any = None
        self._outputs: SessionOutputs | None = None
        self._faults_done: list[dict[str, object]] = []
        self._deadlines = 0
        #: the latest Dashboard, remade every BOARD_EVERY stream deadlines (a screen reads it)
        self.board: Dashboard | None = None

    # ------------------------------------------------------------------ for input devices
    def put(self, event: PilotInput) -> None:
        self._inputs.put_nowait(event)

    @property
    def t_armed(self) -> float:
        """Vehicle time the vehicle was armed at: a scripted input's times count from it."""
        return self._t_armed

    async def armed(self) -> None:
        """Wait until the vehicle is armed (an input device starts feeding then)."""
        await self._armed.wait()

    def now(self) -> float:
        link = self.link
        return link.clock.now() if link is not None and link.clock.synced else 0.0

    async def sleep_until(self, vehicle_t: float) -> None:
        assert self.link is not None
        await self.link.clock.sleep_until(vehicle_t)

    def dashboard(self) -> Dashboard | None:
        """The screen's picture of the flight now (None before arming)."""
        flight = self.flight
        if flight is None:
            return None
        status = self._status
        direct = direct_axes(flight.prop_ok)
        assisted = {a.axis: a for a in flight.assisted()}

        def how(axis: str) -> str:
            if axis in direct:
                return "direct"
            if axis in assisted:
                return f"brackets of {assisted[axis].first} and {assisted[axis].second}"
            return "not flown"

        return Dashboard(
            t=self.now(),
            demanded=tuple(float(v) for v in flight.demanded()),
            measured=tuple(float(v) for v in flight.measured),
            tops=tuple(flight.top(a) for a in AXES),
            how=tuple(how(a) for a in AXES),
            command=tuple(round(c) for c in flight.command),
            speeds=status.prop_speeds if status is not None else None,
            prop_ok=flight.prop_ok,
            mode=status.mode.name if status is not None else "?",
            flying=flight.flying_by_brackets,
            levelling=flight.levelling,
            kept=flight.kept,
        )

    # ------------------------------------------------------------------ the session
    async def run(self, source: InputSource) -> PilotResult:
        """The session, start to end. Raises PilotError or p.LinkError before anything is
        recorded (no folder left); Ctrl-C and the stop signals (cancellation) disarm,
        write the folder, and are raised again."""
        options = self.options
        await asyncio.to_thread(self.book.prepare)
        async with AsyncExitStack() as station:
            live = None
            if options.foxglove_port is not None:
                try:
                    live = LiveView.start(
                        options.foxglove_port, options.name, options.foxglove_host
                    )
                except SessionError as err:
                    raise PilotError(str(err)) from None
                station.callback(live.stop)
            self.folder.mkdir(parents=True, exist_ok=False)
            vehicle = AsyncExitStack()
            try:
                link = await self._connect(vehicle, live)
            except (p.LinkError, PilotError, asyncio.CancelledError):
                await vehicle.aclose()
                shutil.rmtree(self.folder, ignore_errors=True)
                raise
            ended, interrupted = "quit", None
            async with vehicle:  # the record closes last, with every line said
                try:
                    ended = await self._fly(link, source)
                except p.ScampError as err:
                    ended = "link failed" if link.error is not None else f"stopped: {err}"
                    self.say(f"session stopped: {err}")
                except asyncio.CancelledError as err:
                    from ..session.runner import interrupted_why

                    ended, interrupted = "interrupted", err
                    self.say(f"session stopped: {interrupted_why()}")
            result = self._close(link, ended)
        if interrupted is not None:
            raise interrupted
        return result

    async def _connect(self, vehicle: AsyncExitStack, live: LiveView | None) -> VehicleLink:
        options = self.options
        vehicle.callback(self._close_record)
        port = options.port
        if port is None and options.clock == "lockstep":
            port = in_process_url(self._vehicle_words())
        elif port is None:
            port = vehicle.enter_context(SimProcess(*self._vehicle_words())).port
        link = VehicleLink(
            port,
            DEFAULT_BAUD,
            FrameLog(self.folder / FRAME_LOG, self.writes.fail),
            lockstep=options.clock != "real-time",
            key=options.key,
        )
        try:
            await link.open()
        except p.LinkError:
            link.log.close()
            raise
        vehicle.push_async_callback(link.close, True, not self.embedded)
        self.link = link
        info = await link.meet(self.embedded, options.clock)
        if options.faults and not info.simulator:
            raise PilotError(
                f"--fault needs a simulator: {info.firmware_id!r} on {link.port} does not say "
                "it is one (HELLO_ACK flags bit 0)"
            )
        try:
            self.record = FoxgloveRecord(
                self.folder / "session.mcap",
                live.context if live is not None else None,
                self.folder / "truth.jsonl" if self.embedded else None,
            )
        except Exception as err:  # the SDK's own error type: the folder takes no file
            self.writes.fail("session.mcap", err)
        else:
            link.add_wire_listener(self.record.wire)
            self._demand_channel = self.record.json_channel(
                "/pilot", "PilotDemand", {"sticks": {"type": "object"}}
            )
            self.record.describe(
                "session",
                {
                    "name": options.name,
                    "kind": "flown by hand (scamp-station pilot)",
                    "port": options.port or "embedded scamp-sim",
                    "scamp_station": package_version(),
                    "protocol_version": p.PROTOCOL_VERSION,
                },
            )
        if live is not None:  # its channels made: a client that connects now finds them all
            self.say(f"Foxglove live view: connect to {live.url}")
        pace = "lockstep" if link.engaged else f"real time x{info.time_scale}"
        self.say(
            f"vehicle {info.firmware_id!r} on {link.port}: tick {info.tick_hz} Hz, "
            f"watchdog {info.watchdog_ms} ms, {pace}"
        )
        return link

    def _vehicle_words(self) -> list[str]:
        options = self.options
        return embedded_vehicle_words(
            options.clock == "lockstep",
            options.time_scale,
            options.seed,
            self.folder,
            options.sim_args,
            options.key.words() if options.key else (),
        )

    async def _fly(self, link: VehicleLink, source: InputSource) -> str:
        options = self.options
        info = link.info
        assert info is not None
        if info.simulator:
            await link.expect_ok(p.SimReset())
        mixer = Mixer(
            Calibration(info.rot_units_per_rad_s, info.trans_units_per_m_s), options.profile
        )
        if mixer.calibration != self.book.calibration:  # not the spec's: cycles worked anew
            self.book = CycleBook(mixer.calibration, options.period_s, options.lag_s)
            await asyncio.to_thread(self.book.prepare)
        await link.set_rates(STATUS_MS, POSE_MS)
        self._outputs = SessionOutputs(self.folder, self.writes, plot=False)
        streamer = CommandStreamer(link, STREAM_HZ)
        stream: asyncio.Task[None] | None = None
        feeding: asyncio.Task[None] | None = None
        faults: asyncio.Task[None] | None = None
        try:
            self.flight = flight = HandFlight(mixer, self.book)
            link.add_listener(self._heard)
            # the stream runs before the vehicle is armed (HEARTBEAT, nothing to command yet),
            # so that its watchdog is fed from the moment it is
            streamer.hand(self._source)
            stream = asyncio.create_task(streamer.run(), name="scamp-pilot-stream")
            await link.arm()
            self._t_armed = link.clock.now()
            for line in flight.describe():
                self.say(line)
            self.board = self.dashboard()
            self._armed.set()
            faults = asyncio.create_task(self._inject_faults(link), name="scamp-pilot-faults")
            feeding = asyncio.create_task(self._feed(source), name="scamp-pilot-input")
            ended = await self._follow_input(link)
            if ended.startswith("input lost"):
                await self._let_watchdog_trip(link, streamer)
            return ended
        finally:
            for task in (feeding, faults):
                if task is not None:
                    task.cancel()
                    with contextlib.suppress(asyncio.CancelledError, Exception):
                        await task
            self._alive = False
            await self._stand_down(link, streamer, stream)

    async def _feed(self, source: InputSource) -> None:
        try:
            await source.feed(self)
        except asyncio.CancelledError:
            raise
        except Exception as err:  # the device's own failure: the input is lost
            self.put(InputLost(f"{type(err).__name__}: {err}"))
            return
        self.put(InputLost("the input device stopped"))

    async def _follow_input(self, link: VehicleLink) -> str:
        """The pilot's input, event by event, until a Quit or a lost device."""
        failed = asyncio.ensure_future(link.closed.wait())
        try:
            while True:
                get = asyncio.ensure_future(self._inputs.get())
                await asyncio.wait({get, failed}, return_when=asyncio.FIRST_COMPLETED)
                if not get.done():
                    get.cancel()
                    raise link.error or p.LinkError("the link closed")
                ended = await self._take(link, get.result())
                if ended is not None:
                    return ended
        finally:
            failed.cancel()

    async def _take(self, link: VehicleLink, event: PilotInput) -> str | None:
        """One input event; how the flight ended, if it did."""
        flight = self.flight
        assert flight is not None
        t = self.now()
        if isinstance(event, Sticks):
            flight.set_sticks(event)
            self._log_demand(t, "sticks", force=True)
            if self._failsafe_at is not None and event.centred:
                await self._rearm(link)
            return None
        if isinstance(event, AllStop):
            flight.all_stop()
            link.send(p.MotorCmd((0,) * 6))  # at once, not at the next deadline
            self._log_demand(t, "all stop", force=True)
            self.say("all stop: every command zeroed")
            return None
        flight.all_stop()
        if isinstance(event, Quit):
            self._log_demand(t, "quit", force=True)
            self.say("the pilot quit")
            return "quit"
        self._alive = False
        link.send(p.MotorCmd((0,) * 6))
        self._log_demand(t, "input lost", force=True)
        self.say(f"input lost ({event.why}): commands stopped, the watchdog no longer fed")
        return f"input lost ({event.why})"

    def _source(self, t: float) -> tuple[float, ...] | None:
        """The stream's source: the flight's command at each deadline while the input is
        alive; nothing at all (not even HEARTBEAT) once it is not."""
        self._deadlines += 1
        if self._deadlines % BOARD_EVERY == 0 and self._armed.is_set():
            self.board = self.dashboard()
        flight = self.flight
        if (
            flight is None
            or not self._armed.is_set()
            or not self._alive
            or self._failsafe_at is not None
        ):
            return None  # HEARTBEAT only: not armed yet, or tripped until the pilot centres
        command = flight.next_command(t)
        self._log_demand(t, "flying")
        return command

    async def _let_watchdog_trip(self, link: VehicleLink, streamer: CommandStreamer) -> None:
        """With the input lost the stream stops; the vehicle's watchdog trips (its props
        stop on their own); the station then disarms as it always does."""
        streamer.stop()
        deadline = link.clock.now() + LOST_WAIT_S
        while self._failsafe_at is None and link.clock.now() < deadline and link.error is None:
            await link.clock.sleep(0.05)
        if self._failsafe_at is not None:
            self.say(f"the vehicle's watchdog tripped at t={self._failsafe_at:.2f} s")

    async def _rearm(self, link: VehicleLink) -> None:
        assert self.flight is not None
        self.flight.all_stop()
        await link.arm()
        self._failsafe_at = None
        self.say("re-armed with the sticks centred")

    def _heard(self, message: p.Message, vt: float) -> None:
        flight = self.flight
        if flight is None:
            return
        if isinstance(message, p.Status):
            self._status = message
            if message.mode is p.Mode.FAILSAFE and self._failsafe_at is None:
                self._failsafe_at = vt
                if self._alive:
                    self.say(
                        "the vehicle's watchdog tripped (props stopped): centre the sticks "
                        "to re-arm"
                    )
            for line in flight.set_health(message.prop_ok):
                self.say(line)
        elif isinstance(message, p.Pose):
            x = pose_matrix(message)
            flight.pose(x, message.time_ms / 1000.0)
            if self._outputs is not None:
                self._outputs.pose(
                    message, _Progress(flight.prop_ok), tuple(round(c) for c in flight.command)
                )

    async def _inject_faults(self, link: VehicleLink) -> None:
        for fault in sorted(self.options.faults, key=lambda f: f.at or 0.0):
            if fault.at:
                await link.clock.sleep_until(self._t_armed + fault.at)
            for prop in fault.props:
                self.say(f"injecting {fault.kind.name} on prop {prop}")
                await link.expect_ok(p.SimFault(prop, fault.kind, fault.value))
                self._faults_done.append(
                    {"t": round(link.clock.now(), 3), "prop": prop, "kind": fault.kind.name}
                )

    async def _stand_down(
        self, link: VehicleLink, streamer: CommandStreamer, stream: asyncio.Task[None] | None
    ) -> None:
        """Stop the stream, zero the props, disarm, turn the vehicle's streams off."""
        streamer.stop()
        if stream is not None:
            with contextlib.suppress(asyncio.CancelledError, Exception):
                async with asyncio.timeout(2.0):
                    await stream
        if link.error is None and link.info is not None:
            with contextlib.suppress(p.ScampError, OSError, TimeoutError):
                link.send(p.MotorCmd((0,) * 6))
                await link.disarm()
                self.say("props zeroed, vehicle disarmed")
                await link.set_rates(0, 0)
        self._vehicle_s = round(link.clock.now(), 3) if link.clock.synced else None

    # ------------------------------------------------------------------ recording
    def say(self, text: str) -> None:
        t = self.now()
        line = f"t={t:7.2f}s {text}" if self.link is not None and self.link.clock.synced else text
        self.events.append(line)
        if self._say_out is not None:
            self._say_out(line)
        if self.record is not None:
            self.record.event(t, line)

    def _log_demand(self, t: float, why: str, force: bool = False) -> None:
        """The pilot's demand on session.mcap's /pilot channel: at each input event, and
        every DEMAND_LOG_S while flying."""
        flight = self.flight
        if flight is None:
            return
        if not force and t - self._last_demand_log < DEMAND_LOG_S:
            return
        self._last_demand_log = t
        if force:
            self._demands += 1
        if self._demand_channel is None:
            return
        demanded = flight.demanded()
        record = {
            "vehicle_t": round(t, 4),
            "event": why,
            "sticks": {a: getattr(flight.sticks, a) for a in AXES},
            "demanded": {
                a: round(in_axis_units(a, float(v)), 4) for a, v in zip(AXES, demanded, strict=True)
            },
            "measured": {
                a: round(in_axis_units(a, float(v)), 4)
                for a, v in zip(AXES, flight.measured, strict=True)
            },
            "by_brackets": flight.flying_by_brackets,
            "command": [round(c, 2) for c in flight.command],
        }
        self._demand_channel.log(t, record)

    def _close_record(self) -> None:
        if self.record is not None:
            try:
                self.record.close()
            except Exception as err:
                self.writes.fail("session.mcap", err)

    def _close(self, link: VehicleLink, ended: str) -> PilotResult:
        status = {
            "quit": EXIT_PASSED,
            "link failed": EXIT_LINK_FAILED,
            "interrupted": EXIT_INTERRUPTED,
        }.get(ended, EXIT_FAILED)
        flight = self.flight
        summary: dict[str, Any] = {
            "session": self.options.name,
            "kind": "flown by hand",
            "passed": status == EXIT_PASSED,
            "ended": ended,
            "port": link.port,
            "vehicle_s": getattr(self, "_vehicle_s", None),
            "t_armed": round(self._t_armed, 6),
            "input_events": self._demands,
            "faults": self._faults_done,
            "bracketed": [a.line() for a in flight.assisted()] if flight else [],
            "level_failed": list(flight.level_failed) if flight else [],
            "link": link.counters(),
            "versions": {"station": package_version()},
        }
        verdict = "PASS" if summary["passed"] else "FAIL"
        lines = [f"session {self.options.name}: {verdict} (flown by hand, {ended})"]
        if summary["vehicle_s"] is not None:
            lines.append(
                f"{summary['vehicle_s'] - self._t_armed:.1f} s of vehicle time armed, "
                f"{self._demands} input events"
            )
        lines += [f"bracket assist: {b}" for b in summary["bracketed"]]
        lines += [f"levelling did not bring back: {b}" for b in summary["level_failed"]]
        lines.append("link: " + ", ".join(f"{k} {v}" for k, v in summary["link"].items()))
        if self._outputs is not None:
            self._outputs._close_csv()
        try:
            (self.folder / "summary.json").write_text(json.dumps(summary, indent=2, default=str))
            (self.folder / "summary.txt").write_text("\n".join(lines) + "\n")
            if self.options.plot and self._outputs is not None and self._outputs.poses:
                with contextlib.suppress(ImportError):
                    SessionFolder.read(self.folder, checked=False).draw()
        except OSError as err:
            lines.append(f"the folder took no summary: {err.strerror or err}")
        if self.writes.error is not None:
            lines.append(f"note: {self.writes.error}")
        return PilotResult(self.folder, ended, status, tuple(lines))


@dataclass(frozen=True)
class _Progress:
    """What telemetry.csv's rows say of a hand flight: no maneuver, the props' health."""

    prop_ok: int
    maneuver_index: int = 0
