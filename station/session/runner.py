"""Runs one session against a vehicle, in the phases of `phases.py`: start (the folder, the
embedded vehicle, the link), meet the vehicle, arm, fly the maneuvers (the LinkPilot, with
Level 1 and Level 2), hold, and finish (disarm, close, judge, write the folder). Whatever
ends it, the vehicle is left disarmed at zero and the folder says how it ended."""

from __future__ import annotations

import asyncio
import contextlib
import json
import math
import shutil
import signal
import time
import traceback
from collections.abc import Mapping
from concurrent.futures import BrokenExecutor, Executor
from concurrent.futures.process import BrokenProcessPool
from contextlib import AsyncExitStack
from dataclasses import dataclass, replace
from pathlib import Path
from typing import Any

import numpy as np

import protocol as p
from scamp_cli import package_version, stop_signal, stop_words
from scamp_cli.json_documents import JsonObject
from scamp_cli.keys import KeyFileError, SigningKey, read_key

from ..identify.props_seen import load_the_props_fit, props_seen, props_seen_each
from ..planning.errors import PlanningError
from ..planning.poses import errors, relative_gamma
from ..planning.prop_specs import VehicleProfile
from ..runtime.frame_log import FILE_NAME as FRAME_LOG
from ..runtime.frame_log import FrameLog
from ..runtime.link import CLOCK_CHOICES, VehicleLink
from ..runtime.ports import in_process_url
from ..runtime.sim_process import SimProcess, embedded_vehicle_words
from ..runtime.streamer import CommandStreamer
from .control.authority_left import authority_left
from .control.errors import Infeasible, SessionAbort
from .control.leg_planner import preferred_script
from .control.phases import Phase, Phases
from .control.pilot import LinkPilot
from .control.planning_pool import PLANNING_NICENESS, new_planning_pool, yield_to_stream
from .records.folder import draw_pictures, load_the_pictures_library
from .records.folder_writes import FolderWrites
from .records.foxglove_record import FoxgloveRecord
from .records.live_view import LiveView
from .records.outputs import SessionOutputs
from .records.view import SessionView
from .spec.checks import evaluate
from .spec.config import Session, SessionError
from .spec.result import (
    Ending,
    FinalPose,
    FlightReport,
    PropModel,
    PropSeen,
    PropsSeen,
    SessionResult,
)

__all__ = ["SessionAbort", "SessionRunner", "interrupted_why"]

FINAL_HELLO_TIMEOUT_S = 0.3  # wall seconds a try of the closing handshake waits


def interrupted_why() -> str:
    """Why a session cancelled by a stop signal stopped, naming the signal."""
    sig = stop_signal()
    return (
        "interrupted by the operator (Ctrl-C)"
        if sig == signal.SIGINT
        else f"{stop_words(sig)} (props zeroed, vehicle disarmed)"
    )


def _session_key(session: Session) -> SigningKey | None:
    """The session file's [link] key, read (the file was checked as the session loaded)."""
    if session.key_file is None:
        return None
    try:
        return SigningKey(read_key(session.key_file), session.key_id, session.key_file)
    except KeyFileError as err:  # changed since: still the operator's to fix, in one line
        raise SessionError(str(err)) from None


class SessionRunner:
    def __init__(
        self,
        session: Session,
        port: str | None = None,
        out_root: str | Path = "results",
        time_scale: int | None = None,
        view: SessionView | None = None,
        clock: str = "auto",
        seed: int | None = None,
        planner: Executor | None = None,
        plot: bool = True,
        foxglove_port: int | None = None,
        record: bool = True,
        sim_pty: bool = False,
        key: SigningKey | None = None,
        foxglove_host: str = "127.0.0.1",
    ) -> None:
        """`planner`: a planning worker pool to use (and leave running), as a campaign does
        for its many sessions; by default the session starts its own. `plot`: draw
        session.png. `foxglove_port`: serve the session live to Foxglove on this localhost
        port (0: any free one) while it runs. `record`: write session.mcap (a campaign's
        runs do without it: each is flown again exactly by its rerun command). `sim_pty`:
        the embedded vehicle is scamp-sim in its own process on a pty, in lockstep, as a
        vehicle on a port is reached (by default, in lockstep, it is the emulator in this
        process: the same truth log, without a second process and the pty between)."""
        if clock not in CLOCK_CHOICES:
            raise ValueError(f"clock must be one of {', '.join(CLOCK_CHOICES)}, got {clock!r}")
        if time_scale is not None and clock == "auto":
            clock = "real-time"  # a time scale is a paced run's
        if time_scale is not None and (clock == "lockstep" or port is not None):
            raise ValueError("a time scale is for the embedded vehicle in real time")
        self.session = session
        self.port = port
        self.clock_choice = clock
        self._own_pool = planner is None
        self.pool = planner if planner is not None else new_planning_pool()
        self.plot = plot
        self.sim_pty = sim_pty
        self.record_mcap = record
        self.foxglove_port = foxglove_port
        self.foxglove_host = foxglove_host
        self.key = key or _session_key(session)
        self.seed = session.seed if seed is None else seed
        self.time_scale = time_scale or session.sim_time_scale
        stamp = time.strftime("%Y%m%d-%H%M%S")
        self.folder = Path(out_root) / f"{session.name}-{stamp}"
        self.view = view or SessionView(session.name)
        self.phases = Phases()
        self.writes = FolderWrites()  # the first write to the folder that failed, if any
        self.live: LiveView | None = None
        self.link: VehicleLink | None = None  # once open
        self.record: FoxgloveRecord | None = None  # session.mcap, once the link is open
        self.pilot: LinkPilot | None = None  # once the vehicle is met
        self.start_pose: np.ndarray | None = None  # measured once armed
        self._hello_lost = 0  # frames lost (by SEQ) before the first handshake's answer
        self._closed = Closed()  # what closing the vehicle came to (nothing, until it is)
        self._vehicle_refused: int | None = None  # STATUS rx_bad_frames when first seen
        self._strangers_said = False

    # ----------------------------------------------------------------------- the session
    async def run(self) -> SessionResult:
        """The session, start to end. Raises SessionError (bad input) or LinkError (no
        vehicle to fly) before anything is recorded; otherwise returns the result, also
        when the session stopped short. Ctrl-C (cancellation) writes the folder, then is
        raised again."""
        async with AsyncExitStack() as station:
            station.callback(self.view.close)  # a live panel on a terminal gives it back
            station.callback(self._shutdown_pool)
            if self.foxglove_port is not None:
                self.live = LiveView.start(
                    self.foxglove_port, self.session.name, self.foxglove_host
                )
                station.callback(self.live.stop)
            self._make_folder()
            try:
                self._keep_session_file()
            except OSError as err:
                raise SessionError(
                    f"cannot write {self.folder / 'session.toml'}: {err.strerror or err}"
                ) from None
            # the planning worker starts with the runner: it imports the planner while the
            # station starts and meets its vehicle, not when the first leg needs it
            with contextlib.suppress(BrokenProcessPool):  # the worker died already: the
                # first plan says so, as it would of a worker that died later
                warm = asyncio.get_running_loop().run_in_executor(
                    self.pool, preferred_script, authority_left(self.session.authority)
                )
                station.push_async_callback(_settled, warm)
            vehicle = AsyncExitStack()
            link = await self._connect(vehicle)
            try:
                outputs = SessionOutputs(self.folder, self.writes, plot=self.plot)
            except OSError as err:  # the folder took session.toml and nothing more
                await vehicle.aclose()
                raise SessionError(
                    f"cannot write {self.folder / 'telemetry.csv'}: {err.strerror or err}"
                ) from None
            report = FlightReport()
            interrupted: asyncio.CancelledError | None = None
            try:
                async with vehicle:
                    try:
                        report = await self._fly(link, outputs)
                    finally:
                        self.phases.go(Phase.FINISHING, link.clock.now())
            except (p.ScampError, PlanningError) as err:
                report = self._stopped(err, self._ending_of(link, err))
            except Exception as err:  # a fault of the station's own: said, and kept
                with contextlib.suppress(OSError):  # a folder that takes nothing more
                    (self.folder / "error.txt").write_text(traceback.format_exc())
                why = (
                    f"internal error ({type(err).__name__}: {err}); the traceback is in "
                    f"{self.folder / 'error.txt'}"
                )
                report = self._stopped(why, Ending.STOPPED)
            except asyncio.CancelledError as err:  # Ctrl-C: asyncio.run cancels the session
                report = self._stopped(interrupted_why(), Ending.INTERRUPTED)
                interrupted = err
            result = await self._result(link, report)
            result = replace(result, summary_lines=await outputs.close(result, self._draw))
            self.phases.go(Phase.ENDED, link.clock.now())
        if interrupted is not None:
            raise interrupted
        return result

    def _yield_planning_to_stream(self) -> None:
        """In real time the stream must not lose the CPU to a planning burst: this station's
        own worker process runs PLANNING_NICENESS below it from now on (the request goes
        ahead of any plan: the pool has one worker, which takes its work in order). A pool
        handed in (a campaign worker's thread, in lockstep) is left as it is."""
        if self._own_pool:
            self.pool.submit(yield_to_stream, PLANNING_NICENESS)

    async def _fly(self, link: VehicleLink, outputs: SessionOutputs) -> FlightReport:
        """Meet the vehicle, arm, fly every maneuver, hold and measure the final pose."""
        met = await self._meet(link)
        streamer = CommandStreamer(link, self.session.stream_hz)
        pilot = LinkPilot(
            session=self.session,
            link=link,
            streamer=streamer,
            pool=self.pool,
            phases=self.phases,
            outputs=outputs,
            writes=self.writes,
            record=self.record,
            view=self.view,
            say=self._say,
            profile=met.profile,
            preload=(load_the_props_fit, load_the_pictures_library)
            if self.plot
            else (load_the_props_fit,),
        )
        self.pilot = pilot
        await pilot.measure()
        stream = asyncio.create_task(streamer.run(), name="scamp-stream")
        try:
            await self._arm(link, pilot)
            await self._fly_maneuvers(pilot, met.info.simulator)
            return await self._hold(pilot)
        finally:
            pilot.flight.hold()
            # entered before the link lets the vehicle's clock go: its time is the vehicle's
            self.phases.go(Phase.FINISHING, link.clock.now())
            self._closed = await self._finish(link, streamer, stream)

    async def _meet(self, link: VehicleLink) -> Met:
        """The handshake and the clock (lockstep or real time), the vehicle said; identified
        if the session asks; a simulator reset and given the session's current; the rates."""
        self.phases.go(Phase.MEETING)
        if self.live is not None:
            self._say(f"Foxglove live view: connect to {self.live.url}", timed=False)
        info = await link.meet(self.port is None, self.clock_choice, self.session.plan_s)
        if not link.engaged:
            self._yield_planning_to_stream()
        pace = (
            "lockstep (its clock moves only as the station grants it time)"
            if link.engaged
            else f"real time x{info.time_scale}"
        )
        self._say(
            f"vehicle {info.firmware_id!r} on {link.port}: tick {info.tick_hz} Hz, "
            f"watchdog {info.watchdog_ms} ms, {pace}",
            timed=False,
        )
        self._hello_lost = link.stream.decoder.lost
        if self.record is not None:
            self.record.describe("vehicle", _hello_fields(info))
        profile = self.session.profile
        if self.session.identify:
            profile = await self._identify(link)
        if profile is not None:
            self._say(f"the props as measured ({profile.source}): {profile.describe()}")
        if info.simulator:
            await link.expect_ok(p.SimReset())
            sent, asked = self.session.current_mm_s, self.session.current_asked_mm_s
            if sent != asked:
                self._say(
                    f"the current ({', '.join(f'{v:.2f}' for v in asked)}) mm/s is flown as "
                    f"({', '.join(map(str, sent))}) mm/s: SIM_CURRENT carries whole mm/s "
                    "(docs/protocol.md)",
                    "warning",
                )
            if any(sent):
                await link.expect_ok(p.SimCurrent(sent))
        await link.set_rates(self.session.status_ms, self.session.pose_ms)
        return Met(info, profile)

    async def _arm(self, link: VehicleLink, pilot: LinkPilot) -> None:
        """ARM, the start pose measured, and the props' health judged before the flight."""
        self.phases.go(Phase.ARMING, link.clock.now())
        await link.arm()
        pilot.armed(link.clock.now())
        self.start_pose, _ = await pilot.measure()
        pilot.level2.judge_health(pilot.health.prop_ok, "before the flight")

    async def _fly_maneuvers(self, pilot: LinkPilot, simulator: bool) -> None:
        """Each maneuver through Level 1, the session's faults injected meanwhile."""
        faults = asyncio.create_task(
            pilot.faults.run(pilot.first_leg, lambda: pilot.t_start, simulator)
        )
        try:
            for i, maneuver in enumerate(self.session.maneuvers, 1):
                pilot.begin_maneuver()
                await pilot.level1.maneuver(maneuver, i)
        finally:
            faults.cancel()
        pilot.faults.note_the_rest(pilot.now() - pilot.t_start)

    async def _hold(self, pilot: LinkPilot) -> FlightReport:
        """Every maneuver flown: props at zero, the final pose measured and judged."""
        self.phases.go(Phase.HOLDING, pilot.now())
        pilot.activity = "holding"
        final, pose_t, back = await pilot.measure_landing(pilot.level1.samples())
        if pilot.maneuver_target is not None:
            pilot.level1.held(final, pilot.maneuver_target, pose_t, back)
        return FlightReport(ok=True, final=self._final(final, pose_t, back))

    async def _identify(self, link: VehicleLink) -> VehicleProfile:
        """`[vehicle] identify = true`: the experiments of `scamp-station identify` on the
        vehicle as it is, their vehicle.toml and vehicle.png in the folder, and the props as
        they measured them for the session's plans."""
        from ..identify.identification import identify_on, write

        self._say("identifying the vehicle (scamp-station identify's experiments)")
        found = await identify_on(link)
        try:
            write(found, self.folder / "vehicle.toml")
        except OSError as err:
            self.writes.fail("vehicle.toml", err)
        for line in found.lines():
            self._say(line)
        return VehicleProfile.from_tables(found.tables(), "identified by the session")

    def _stopped(self, err: Exception | str, ending: Ending) -> FlightReport:
        """The session stopped short: why, said and kept."""
        self._say(f"session stopped: {err}", "error")
        return FlightReport(ok=False, error=str(err), ending=ending)

    def _ending_of(self, link: VehicleLink, err: Exception) -> Ending:
        """Why a ScampError stopped the session: nothing started (no vehicle answered, or
        not as asked), the link failed, the folder failed, or the session stopped short (a
        plan refused, an authority left uncontrollable)."""
        if self.pilot is None:
            return Ending.NOT_STARTED
        if isinstance(err, Infeasible):
            return Ending.INFEASIBLE
        if link.error is not None:
            return Ending.LINK_FAILED
        if self.writes.error is not None:
            return Ending.FOLDER_FAILED
        return Ending.STOPPED

    # ----------------------------------------------------------------------- starting
    def _keep_session_file(self) -> None:
        """session.toml in the folder: the session as flown, its --set values applied and
        its seed written in, so that `scamp-station run FOLDER/session.toml` repeats it."""
        import tomli_w

        tables = dict(self.session.tables)
        if self.port is None:
            sim = tables.get("sim")
            tables["sim"] = (dict(sim) if isinstance(sim, Mapping) else {}) | {"seed": self.seed}
        head = (
            f"# {self.session.name} as flown by scamp-station {package_version()} on "
            f"{time.strftime('%Y-%m-%d %H:%M:%S')}, from {self.session.path}\n"
        )
        (self.folder / "session.toml").write_text(head + tomli_w.dumps(tables))

    def _shutdown_pool(self) -> None:
        if self._own_pool:
            self.pool.shutdown(cancel_futures=True)

    def _make_folder(self) -> None:
        """A folder of the session's own: a second run started in the same second (a
        campaign, say) gets name-stamp-2, not the first one's files."""
        base, n = self.folder, 1
        while True:
            try:
                self.folder.mkdir(parents=True)
                return
            except FileExistsError:
                n += 1
                self.folder = base.with_name(f"{base.name}-{n}")

    def _vehicle_words(self) -> list[str]:
        """The embedded vehicle's scamp-sim options: its clock, seed, the folder's truth log
        and summary, and the session's [sim] args."""
        return embedded_vehicle_words(
            self.clock_choice != "real-time",
            self.time_scale,
            self.seed,
            self.folder,
            self.session.sim_args,
            self.key.words() if self.key else (),
        )

    async def _connect(self, vehicle: AsyncExitStack) -> VehicleLink:
        """The embedded vehicle (without --port) and the link, open, each left by `vehicle`
        when the session ends (the record after the vehicle, so that its truth log is
        whole). In lockstep the embedded vehicle is the emulator in this process, reached
        through its port URL (`sim://`, ports.in_process_url); with `sim_pty`, or in real
        time, it is scamp-sim in its own process on a pty. A vehicle that cannot be started
        or a port that cannot be opened is the operator's error, found before anything is
        recorded: it is raised as it is, and leaves no session folder."""
        vehicle.callback(self._close_record)  # left last: after the vehicle has ended
        try:
            port = self.port
            if port is None and self.clock_choice != "real-time" and not self.sim_pty:
                port = in_process_url(self._vehicle_words())
            elif port is None:
                port = vehicle.enter_context(SimProcess(*self._vehicle_words())).port
            link = VehicleLink(
                port,
                self.session.baud,
                FrameLog(self.folder / FRAME_LOG, self.writes.fail),
                lockstep=self.clock_choice != "real-time",
                key=self.key,
            )
            try:
                await link.open()
            except p.LinkError:
                link.log.close()
                raise
            vehicle.push_async_callback(self._close_link, link)
        except (p.LinkError, asyncio.CancelledError):
            # no vehicle to fly, or stopped (Ctrl-C, SIGTERM) while meeting it: nothing
            # started, and no folder is left half made
            await vehicle.aclose()
            shutil.rmtree(self.folder, ignore_errors=True)
            raise
        self.link = link
        if self.key is not None:
            link.add_listener(self._watch_strangers)
        if not self.record_mcap and self.live is None:
            return link
        try:
            self.record = FoxgloveRecord(
                self.folder / "session.mcap",
                self.live.context if self.live is not None else None,
                self.folder / "truth.jsonl" if self.port is None else None,
            )
        except Exception as err:  # the SDK's own error type: the folder takes no file
            self.writes.fail("session.mcap", err)
        else:
            link.add_wire_listener(self.record.wire)
            self._describe_session(self.record)
        return link

    def _watch_strangers(self, message: p.Message, _received_at: float) -> None:
        """In a signed session the vehicle refuses what does not verify, and counts it in
        STATUS rx_bad_frames: said once, as it first grows (someone else is on the line)."""
        if not isinstance(message, p.Status) or self._strangers_said:
            return
        if self._vehicle_refused is None:
            self._vehicle_refused = message.rx_bad_frames
        elif message.rx_bad_frames > self._vehicle_refused:
            self._strangers_said = True
            self._say(
                f"the vehicle refused {message.rx_bad_frames - self._vehicle_refused} "
                "frame(s) that did not verify: someone else is on the line",
                "warning",
            )

    def _describe_session(self, record: FoxgloveRecord) -> None:
        """session.mcap's metadata (what was flown, from where, by what) and the session
        file as flown, attached: a recording that says what it is without its folder."""
        record.describe(
            "session",
            {
                "name": self.session.name,
                "file": self.session.path,
                "seed": self.seed if self.port is None else "the vehicle's own",
                "port": self.port or "embedded scamp-sim",
                "start_unix_ns": record.start_ns,
                "scamp_station": package_version(),
                "protocol_version": p.PROTOCOL_VERSION,
            },
        )
        with contextlib.suppress(OSError):
            record.attach(
                "session.toml", "application/toml", (self.folder / "session.toml").read_bytes()
            )

    async def _close_link(self, link: VehicleLink) -> None:
        """A link the session did not get as far as flying on is closed here, the props
        zeroed; one it flew on was closed by `_finish` (closing it again does nothing)."""
        await link.close(zero_motors=True, leave_lockstep=self.port is not None)

    def _close_record(self) -> None:
        if self.record is not None:
            try:
                self.record.close()
            except Exception as err:  # the SDK's own error type, or an OSError
                self.writes.fail("session.mcap", err)

    # ----------------------------------------------------------------------- telling
    def _say(
        self, text: str, level: str = "info", when: float | None = None, timed: bool = True
    ) -> None:
        """One event of the session, on the operator's view and in session.mcap's log: `when`
        it happened (by default now), in vehicle time, the one time base of the session
        folder. `timed=False` for one said before the vehicle's clock is known."""
        clock = self.link.clock if self.link is not None else None
        t = when if when is not None else clock.now() if clock and clock.synced else None
        if timed and t is not None:
            text = f"t={t:7.2f}s {text}"
        self.view.event(text)
        if self.record is not None:
            self.record.event(t or 0.0, text, level)

    # ----------------------------------------------------------------------- ending
    def _final(self, final: np.ndarray, pose_t: float, referred_back_s: float) -> FinalPose:
        assert self.pilot is not None and self.start_pose is not None
        pilot = self.pilot
        target = pilot.maneuver_target if pilot.maneuver_target is not None else final
        dp, da = errors(final, target)
        net = relative_gamma(self.start_pose, final)
        return FinalPose(
            position_error_mm=dp,
            attitude_error_deg=da,
            position_m=[float(v) for v in final[:3, 3]],
            target_m=[float(v) for v in target[:3, 3]],
            pose_time_s=pose_t,
            net_gamma=[float(v) for v in net],
            net_yaw_deg=float(np.degrees(net[2])),
            current_mm_s=pilot.aim.current_mm_s(),
            tracking_noise_mm=round(1000 * pilot.current.tracking_noise(), 4),
            referred_back_s=round(referred_back_s, 3),
        )

    async def _finish(
        self, link: VehicleLink, streamer: CommandStreamer, task: asyncio.Task[None]
    ) -> Closed:
        """Stop the stream, disarm at zero, turn the vehicle's streams off, and close."""
        streamer.stop()
        with contextlib.suppress(asyncio.CancelledError, Exception):
            async with asyncio.timeout(2.0):
                await task
        disarmed = False
        if link.error is None and link.info is not None:
            with contextlib.suppress(p.ScampError, OSError, TimeoutError):
                link.send(p.MotorCmd((0,) * 6))
                await link.disarm()
                disarmed = True
                await link.set_rates(0, 0)
                await link.clock.sleep(0.3)
                # the last frame the vehicle sends: all before it counted. With the streams off
                # the link's silence watchdog is running: a HELLO the line damaged must be sent
                # again well before it fires (0.9 s of wall time in all)
                await link.handshake(timeout_s=FINAL_HELLO_TIMEOUT_S)
        closed = Closed(
            lost_since_hello=link.stream.decoder.lost - self._hello_lost,
            # vehicle seconds flown, read before the link lets go
            vehicle_s=round(link.clock.now(), 3) if link.clock.synced else None,
        )
        # a disarmed vehicle takes no MOTOR_CMD (NOT_ARMED); zero it only if need be,
        # also when the link failed: a vehicle that fell silent may still hear. The embedded
        # vehicle is left standing still where the session ended (it is stopped next); one
        # on a port goes back to real time
        await link.close(zero_motors=not disarmed, leave_lockstep=self.port is not None)
        return closed

    async def _result(self, link: VehicleLink, report: FlightReport) -> SessionResult:
        """The session's result, judged by its checks, once the vehicle and link are closed."""
        pilot, closed = self.pilot, self._closed
        link_stats: dict[str, Any] = link.counters() | {"lost_since_hello": closed.lost_since_hello}
        if link.status is not None:
            link_stats["vehicle_rx_crc_errors"] = link.status.rx_crc_errors
            link_stats["vehicle_rx_bad_frames"] = link.status.rx_bad_frames
        info = link.info
        result = SessionResult(
            session=self.session.name,
            port=link.port,
            folder=self.folder,
            versions={
                "station": package_version(),
                "vehicle": info.firmware_id if info is not None else None,
            },
            clock=replace(
                link.clock.describe(), lockstep=link.lockstep_stats(), vehicle_s=closed.vehicle_s
            ),
            seed=self.seed if self.port is None else None,
            link=link_stats,
            vehicle=self._vehicle_summary(),
            phases=tuple((t, str(phase)) for t, phase in self.phases.history),
            ok=report.ok,
            error=report.error,
            ending=report.ending,
            final=report.final,
        )
        if pilot is not None:
            result = _with_pilot(result, pilot, await self._props_seen(pilot))
        return result.judged(evaluate(self.session.checks, result))

    async def _draw(self, folder: Path) -> None:
        """The pictures, in the session's own planning worker (idle at the end, it loaded
        matplotlib while the session flew); here, with a pool handed in (a campaign's) or a
        worker that is gone."""
        if self._own_pool:
            with contextlib.suppress(BrokenExecutor):
                await asyncio.get_running_loop().run_in_executor(self.pool, draw_pictures, folder)
                return
        draw_pictures(folder)

    def _vehicle_summary(self) -> JsonObject | None:
        path = self.folder / "sim-summary.json"
        if self.port is not None or not path.exists():
            return None
        try:
            vehicle = json.loads(path.read_text())
        except (OSError, ValueError):  # the vehicle could not write it (a full disk)
            vehicle = None
        if not isinstance(vehicle, dict):
            return {"error": "sim-summary.json is not whole", "late_ticks": 0}
        # each late tick is in sim-summary.json; here, how many
        late = vehicle.get("late_ticks")
        vehicle["late_ticks"] = len(late) if isinstance(late, list) else 0
        return vehicle

    async def _props_seen(self, pilot: LinkPilot) -> PropsSeen | None:
        """One delay and lag fitted to what STATUS said the props did under the commands
        sent, held against the session's [vehicle] lag and delay (in the planning worker,
        which has scipy loaded); with a line when they disagree."""
        if not pilot.sent[0] or not pilot.speeds[0]:
            return None
        loop = asyncio.get_running_loop()
        try:
            (sent_t, sent), (status_t, speeds, healthy) = pilot.sent, pilot.speeds
            seen = await loop.run_in_executor(
                self.pool, props_seen, sent_t, sent, status_t, speeds, healthy
            )
        except Exception:  # a worker gone (killed), a fit that failed: nothing to say
            return None
        if seen is None:
            return None
        out = PropsSeen(
            delay_s=round(seen.delay_s, 4),
            delay_sigma=_finite(seen.delay_sigma),
            lag_s=round(seen.lag_s, 4),
            lag_sigma=_finite(seen.lag_sigma),
            residual_rms=round(seen.residual_rms, 3),
            statuses=seen.statuses,
        )
        believed = pilot.props
        untold = seen.cannot_tell()
        if untold is not None:  # nothing to hold against what the session declares
            return replace(out, warning=untold)
        if believed.props is None:  # one lag and one delay, as declared
            if seen.disagrees(believed.delay_s, believed.lag_s):
                return replace(out, warning=seen.line(believed.delay_s, believed.lag_s))
            return out
        # a vehicle profile: each prop against its own line in it
        try:
            curves = [spec.speed_of for spec in believed.props]
            each = await loop.run_in_executor(
                self.pool, props_seen_each, sent_t, sent, status_t, speeds, healthy, curves
            )
        except Exception:  # as above: nothing to say
            return out
        out = replace(
            out,
            each=tuple(
                None
                if f is None
                else PropSeen(n, round(f.delay_s, 4), round(f.lag_s, 4), round(f.lag_sigma, 4))
                for n, f in enumerate(each, 1)
            ),
        )
        off = [
            f.prop_line(n, spec.delay_s, spec.lag_forward_s, spec.lag_reverse_s)
            for n, (f, spec) in enumerate(zip(each, believed.props, strict=True), 1)
            if f is not None and f.disagrees(spec.delay_s, spec.lag_forward_s, spec.lag_reverse_s)
        ]
        if off:
            out = replace(
                out,
                warning="; ".join(off) + ": the vehicle profile is not this vehicle's, and the "
                "forecasts are off by that; scamp-station identify measures it again",
            )
        return out


def _with_pilot(result: SessionResult, pilot: LinkPilot, seen: PropsSeen | None) -> SessionResult:
    """What the flight recorded: plans, switches, trips, corrections, faults, the stream."""
    return replace(
        result,
        jitter_ms=pilot.streamer.jitter_ms(),
        switches=tuple(pilot.level2.switches),
        watchdog_trips=tuple(round(t, 3) for t in pilot.watchdog_trips),
        corrections=pilot.level1.corrections,
        correction_times=tuple(pilot.level1.correction_times),
        level1_stops=tuple(pilot.level1.stops),
        faults_not_injected=tuple(pilot.faults.not_injected),
        faults=tuple(pilot.faults.injected),
        plans=tuple(pilot.plans),
        verdict=pilot.level2.verdict,
        props_seen=seen,
        prop_model=_prop_model(pilot),
        t_start=pilot.t_start,
    )


def _prop_model(pilot: LinkPilot) -> PropModel:
    """The props as the session's plans modelled them."""
    props, profile = pilot.props, pilot.profile
    if profile is None:
        return PropModel(props.lag_s, props.delay_s, "declared ([vehicle] lag and delay)")
    return PropModel(
        props.lag_s,
        props.delay_s,
        profile.source,
        props=profile.describe(),
        figure11_rot_units_per_rad_s=profile.rot_units_per_rad_s,
        figure11_trans_units_per_m_s=profile.trans_units_per_m_s,
    )


@dataclass(frozen=True, slots=True)
class Met:
    """The meeting's outcome: what the vehicle said of itself, and the props as measured
    (the session's profile, or identify's), if any."""

    info: p.HelloAck
    profile: VehicleProfile | None


@dataclass(frozen=True, slots=True)
class Closed:
    """The closing's outcome: the frames lost (by SEQ) between the first handshake's answer
    and the closing one's, and the vehicle seconds flown (None: the clock never knew them)."""

    lost_since_hello: int = 0
    vehicle_s: float | None = None


def _hello_fields(info: p.HelloAck) -> dict[str, object]:
    """What the vehicle's HELLO_ACK said of it, for session.mcap's metadata."""
    return {
        "firmware_id": info.firmware_id,
        "protocol_version": info.protocol_version,
        "props": info.n_props,
        "tick_hz": info.tick_hz,
        "watchdog_ms": info.watchdog_ms,
        "rot_units_per_rad_s": info.rot_units_per_rad_s,
        "trans_units_per_m_s": info.trans_units_per_m_s,
        "time_scale": info.time_scale,
        "simulator": info.simulator,
        "lockstep": info.lockstep,
    }


def _finite(sigma: float) -> float | None:
    """An uncertainty for summary.json: None where the fit gives none (JSON has no inf)."""
    return round(sigma, 4) if math.isfinite(sigma) else None


async def _settled(work: asyncio.Future[Any]) -> None:
    """Wait for a piece of work in the pool to end, whatever it ended with."""
    with contextlib.suppress(Exception):
        await work
