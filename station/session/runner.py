"""Runs one session against a vehicle: connect, arm, fly the maneuvers with Level 1 and
Level 2 control, inject the faults, check the outcome, and write the session folder."""

from __future__ import annotations

import asyncio
import contextlib
import json
import math
import multiprocessing as mp
import os
import shutil
import time
import traceback
from concurrent.futures import BrokenExecutor, Executor, ProcessPoolExecutor
from dataclasses import dataclass, field, replace
from pathlib import Path

import numpy as np

import protocol as p
from protocol.cli_support import package_version

from ..identify.props_seen import props_seen
from ..lifetime import planning_worker_init
from ..planning import se3
from ..planning.actuators import PropModel, VehiclePlan
from ..planning.authority import Authority, controllability
from ..planning.errors import PlanningError
from ..planning.planner import leg_target
from ..runtime.frame_log import FrameLog
from ..runtime.link import CLOCK_CHOICES, VehicleLink
from ..runtime.streamer import CommandStreamer
from ..sim_process import SimProcess
from .authority_left import authority_left
from .checks import evaluate
from .config import MAX_POSE_SAMPLES, Maneuver, Session, SessionError
from .current import StillWaterCurrent
from .folder_writes import FolderWrites
from .foxglove_record import FoxgloveRecord
from .leg_planner import LegError, best_leg, preferred_script
from .live_view import LiveView
from .outputs import SessionOutputs
from .poses import errors, mean_pose, relative_gamma, target_matrix
from .stuck import stuck_push
from .view import SessionView

CURRENT_SETTLE_TAUS = 3.0  # lag time constants after the props read 0 before drift is measured
MIN_LEAD_S = 1.0  # vehicle seconds from a measured pose to the start of a flight, at least
PLAN_BUDGET_FACTOR = 1.5  # times what the last planning took
FINAL_HELLO_TIMEOUT_S = 0.3  # wall seconds a try of the closing handshake waits
MAX_WATCHDOG_REARMS = 3  # a fourth trip in one session stops it
# of the Level 1 tolerance: the shortest correction predicted to land this close is taken
GOOD_ENOUGH_SHARE = 0.2


INTERRUPTED = "interrupted by the operator (Ctrl-C)"


class SessionAbort(p.ScampError):
    """The session cannot go on (uncontrollable after a failure, link lost): motors zeroed."""


@dataclass
class Switch:
    time_s: float
    reason: str
    old: str
    new: str
    fault_time_s: float | None = None


@dataclass
class RunState:
    authority: Authority
    prop_ok: int = p.ALL_PROPS_OK
    health_changed: asyncio.Event = field(default_factory=asyncio.Event)
    switches: list[Switch] = field(default_factory=list)
    fault_times: list[tuple[float, int, str]] = field(default_factory=list)
    maneuver_index: int = 0
    target: np.ndarray | None = None
    phase: str = "starting"
    maneuvers: int = 0  # in the session
    legs: int = 0  # in all its maneuvers
    legs_done: int = 0
    flight: tuple[float, float] | None = None  # (vehicle start, t_f) of the flight under way
    plans: list[dict[str, object]] = field(default_factory=list)
    # vehicle time the vehicle was seen in FAILSAFE (not yet re-armed)
    failsafe: float | None = None
    watchdog_trips: list[float] = field(default_factory=list)  # session times, each re-armed
    rearmed_at: float = -1.0  # vehicle time of the last re-ARM: older FAILSAFE reports are stale
    planned_ok: int = p.ALL_PROPS_OK  # the prop health the current authority was derived from
    first_leg: asyncio.Event = field(default_factory=asyncio.Event)
    corrections: int = 0  # Level 1's, at the ends of maneuvers
    faults_done: int = 0  # faults of the session file injected (or begun), in time order
    faults_not_done: list[dict[str, object]] = field(default_factory=list)
    level1_stops: list[dict[str, object]] = field(default_factory=list)  # short of tolerance


def new_planning_pool() -> ProcessPoolExecutor:
    """One planning worker process. Planning bursts must not take the CPU from the stream
    (or the emulator): it runs at a lower priority, and ends with the station."""
    return ProcessPoolExecutor(
        max_workers=1,
        mp_context=mp.get_context("spawn"),
        initializer=planning_worker_init,
        initargs=(os.getpid(), 10),
    )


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
    ) -> None:
        """`planner`: a planning worker pool to use (and leave running), as a campaign does
        for its many sessions; by default the session starts its own. `plot`: draw
        session.png. `foxglove_port`: serve the session live to Foxglove on this localhost
        port (0: any free one) while it runs."""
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
        self.foxglove_port = foxglove_port
        self.live: LiveView | None = None
        self.record: FoxgloveRecord | None = None  # session.mcap, once the link is open
        self._lateness_seen = 0  # stream lateness figures already in session.mcap
        self.writes = FolderWrites()  # the first write to the folder that failed, if any
        # what the props were told and what STATUS said they did, for props_seen
        self._sent: tuple[list[float], list[tuple[int, ...]]] = ([], [])
        self._speeds: tuple[list[float], list[tuple[int, ...]], list[int]] = ([], [], [])
        self.seed = session.seed if seed is None else seed
        self.time_scale = time_scale or session.sim_time_scale
        stamp = time.strftime("%Y%m%d-%H%M%S")
        self.folder = Path(out_root) / f"{session.name}-{stamp}"
        self.view = view or SessionView(session.name)
        self.props = PropModel(session.lag, session.delay)
        # re-plans and corrections use the paper's own script for the authority when the
        # session flies paper scripts (Example (a) -> (9), Example (b) -> (10)), else general
        # Level 1's estimate of the water current, from the vehicle's drift with props still
        self.current = StillWaterCurrent(session.delay + CURRENT_SETTLE_TAUS * session.lag)
        self._pose_t = 0.0  # vehicle time of the last measured pose
        self._planned_from_t = 0.0  # ... of the pose the plan being flown started from
        self._start_at = 0.0  # vehicle time the next flight is scheduled to start
        self._plan_s = MIN_LEAD_S  # vehicle seconds the last planning took
        self._cut: VehiclePlan | None = None  # what a watchdog trip left of the last flight
        self._paper_form = any(
            m.script not in ("general", "yaw", "experiment") for m in session.maneuvers
        )

    # ---------------------------------------------------------------------------------
    async def run(self) -> dict[str, object]:
        if self.foxglove_port is not None:
            try:
                self.live = LiveView.start(self.foxglove_port, self.session.name)
            except SessionError:
                self._shutdown_pool()
                raise
        self._make_folder()
        try:
            self._keep_session_file()
        except OSError as err:
            self._shutdown_pool()
            if self.live is not None:
                self.live.stop()
            raise SessionError(
                f"cannot write {self.folder / 'session.toml'}: {err.strerror or err}"
            ) from None
        # the planning worker started with the runner: it imports the planner while the
        # station starts and meets its vehicle, not when the first leg needs it
        warm = asyncio.get_running_loop().run_in_executor(
            self.pool, preferred_script, authority_left(self.session.authority)
        )
        try:
            sim, link = await self._connect()
        except p.LinkError:
            self._shutdown_pool()
            self.view.close()  # a live panel on a terminal gives it back
            if self.live is not None:
                self.live.stop()
            raise
        port = link.port
        self.outputs = SessionOutputs(self.folder, self.writes, plot=self.plot)
        self.link = link
        result: dict[str, object] = {
            "session": self.session.name,
            "port": port,
            "folder": str(self.folder),
            "ok": False,
        }
        self.state = RunState(
            authority_left(self.session.authority),
            maneuvers=len(self.session.maneuvers),
            legs=sum(m.legs for m in self.session.maneuvers),
        )
        streamer: CommandStreamer | None = None
        stream_task: asyncio.Task[None] | None = None
        try:
            if self.live is not None:
                self._say(f"Foxglove live view: connect to {self.live.url}", timed=False)
            info = await link.meet(self.port is None, self.clock_choice, self.session.plan_s)
            self._say(
                f"vehicle {info.firmware_id!r} on {port}: tick {info.tick_hz} Hz, "
                f"watchdog {info.watchdog_ms} ms, time scale {info.time_scale}",
                timed=False,
            )
            self.hello_lost = link.stream.decoder.lost
            if info.simulator:
                await link.expect_ok(p.SimReset())
                if any(self.session.current_mm_s):
                    await link.expect_ok(p.SimCurrent(self.session.current_mm_s))
            await link.expect_ok(p.SetRate(p.MsgType.STATUS, self.session.status_ms))
            await link.expect_ok(p.SetRate(p.MsgType.POSE, self.session.pose_ms))
            link.add_listener(self._on_message)
            await self._fresh_pose()
            streamer = CommandStreamer(link, self.session.stream_hz)
            self.streamer = streamer
            streamer.source = self._hold
            stream_task = asyncio.create_task(streamer.run(), name="scamp-stream")
            await link.arm()
            self.start_pose = await self._fresh_pose()
            self.t_start = link.clock.now()
            faults = asyncio.create_task(self._inject_faults(info.simulator))
            try:
                for i, maneuver in enumerate(self.session.maneuvers, 1):
                    self.state.maneuver_index = i
                    await self._maneuver(maneuver)
            finally:
                faults.cancel()
            self._note_faults_not_injected()
            streamer.source = self._hold
            final = await self._fresh_pose()
            result |= self._final(final)
            result["ok"] = True
        except (p.ScampError, PlanningError) as err:
            result["error"] = str(err)
            # nothing started (no vehicle answered, or not as asked), the link failed, or the
            # session stopped short (a plan refused, an authority left uncontrollable)
            result["ended"] = (
                "not-started"
                if streamer is None
                else "link-failed"
                if link.error is not None
                else "folder-failed"
                if self.writes.error is not None
                else "stopped"
            )
            self._say(f"session stopped: {err}", "error")
        except Exception as err:  # a fault of the station's own: said, and kept in the folder
            with contextlib.suppress(OSError):  # a folder that takes nothing more
                (self.folder / "error.txt").write_text(traceback.format_exc())
            result["error"] = (
                f"internal error ({type(err).__name__}: {err}); the traceback is in "
                f"{self.folder / 'error.txt'}"
            )
            result["ended"] = "stopped"
            self._say(f"session stopped: {result['error']}", "error")
        except asyncio.CancelledError:  # Ctrl-C: asyncio.run cancels the session
            result["error"] = INTERRUPTED
            result["ended"] = "interrupted"
            self._say(f"session stopped: {INTERRUPTED}", "error")
            raise
        finally:
            if streamer is not None:
                streamer.source = self._hold
            await self._finish(link, streamer, stream_task)
            if sim is not None:
                sim.__exit__(None, None, None)
            if self.record is not None:
                try:
                    self.record.close()  # after the vehicle ended: its truth log is whole
                except Exception as err:  # the SDK's own error type, or an OSError
                    self.writes.fail("session.mcap", err)
            if self.live is not None:
                self.live.stop()
            with contextlib.suppress(Exception):
                await warm
            seen = await self._props_seen()
            self._shutdown_pool()
            result |= self._report(streamer, sim)
            if seen is not None:
                result["props_seen"] = seen
            result["t_start"] = getattr(self, "t_start", 0.0)
            checks = evaluate(self.session.checks, result)
            result["checks"] = checks
            result["passed"] = bool(result["ok"]) and all(c["passed"] for c in checks)
            if "ended" not in result:
                result["ended"] = "passed" if result["passed"] else "failed"
            self.outputs.close(result, self.state)
            self.view.close()
        return result

    def _keep_session_file(self) -> None:
        """session.toml in the folder: the session as flown, its --set values applied and
        its seed written in, so that `scamp-station run FOLDER/session.toml` repeats it."""
        import tomli_w

        tables = dict(self.session.tables)
        if self.port is None:
            tables["sim"] = dict(tables.get("sim", {})) | {"seed": self.seed}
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

    async def _connect(self) -> tuple[SimProcess | None, VehicleLink]:
        """The embedded scamp-sim (without --port) and the link, open. A vehicle that cannot
        be started or a port that cannot be opened is the operator's error, found before
        anything is recorded: it is raised as it is, and leaves no session folder."""
        sim = None
        try:
            port = self.port
            if port is None:
                clock = (
                    ("--lockstep",)
                    if self.clock_choice != "real-time"
                    else ("--time-scale", str(self.time_scale))
                )
                sim = SimProcess(
                    *clock,
                    "--seed",
                    str(self.seed),
                    "--truth-log",
                    str(self.folder / "truth.jsonl"),
                    "--summary-json",
                    str(self.folder / "sim-summary.json"),
                    *self.session.sim_args,
                )
                sim.__enter__()
                port = sim.port
            link = VehicleLink(
                port,
                self.session.baud,
                FrameLog(self.folder / "frames.jsonl", self.writes.fail),
                lockstep=self.clock_choice != "real-time",
            )
            try:
                await link.open()
            except p.LinkError:
                link.log.close()
                raise
            try:
                self.record = FoxgloveRecord(
                    self.folder / "session.mcap",
                    self.live.context if self.live is not None else None,
                    self.folder / "truth.jsonl" if sim is not None else None,
                )
            except Exception as err:  # the SDK's own error type: the folder takes no file
                self.writes.fail("session.mcap", err)
            else:
                link.add_wire_listener(self.record.wire)
            link.add_wire_listener(self._note_sent)
        except p.LinkError:
            if sim is not None:
                sim.__exit__(None, None, None)
            shutil.rmtree(self.folder, ignore_errors=True)
            raise
        return sim, link

    # --------------------------------------------------------------------------------- helpers
    def _hold(self, t: float) -> tuple[int, ...] | None:
        return (0,) * 6

    def _say(
        self, text: str, level: str = "info", when: float | None = None, timed: bool = True
    ) -> None:
        """One event of the session, on the operator's view and in session.mcap's log: `when`
        it happened (by default now), in vehicle time, the one time base of the session
        folder. `timed=False` for one said before the vehicle's clock is known."""
        link: VehicleLink | None = getattr(self, "link", None)  # none yet: nothing to time
        clock = link.clock if link is not None else None
        t = when if when is not None else clock.now() if clock and clock.synced else None
        if timed and t is not None:
            text = f"t={t:7.2f}s {text}"
        self.view.event(text)
        if self.record is not None:
            self.record.event(t or 0.0, text, level)

    def _note_sent(
        self, direction: str, seq: int, msg: p.Message | p.Undecodable, vt: float, raw: bytes
    ) -> None:
        if direction == "tx" and isinstance(msg, p.MotorCmd):
            self._sent[0].append(vt)
            self._sent[1].append(msg.commands)

    async def _props_seen(self) -> dict[str, object] | None:
        """One delay and lag fitted to what STATUS said the props did under the commands
        sent, held against the session's [vehicle] lag and delay (in the planning worker,
        which has scipy loaded); with a line when they disagree."""
        if not self._sent[0] or not self._speeds[0]:
            return None
        loop = asyncio.get_running_loop()
        try:
            (sent_t, sent), (status_t, speeds, healthy) = self._sent, self._speeds
            seen = await loop.run_in_executor(
                self.pool, props_seen, sent_t, sent, status_t, speeds, healthy
            )
        except Exception:  # a worker gone (killed), a fit that failed: nothing to say
            return None
        if seen is None:
            return None
        out: dict[str, object] = {
            "delay_s": round(seen.delay_s, 4),
            "delay_sigma": round(seen.delay_sigma, 4),
            "lag_s": round(seen.lag_s, 4),
            "lag_sigma": round(seen.lag_sigma, 4),
            "residual_rms": round(seen.residual_rms, 3),
            "statuses": seen.statuses,
        }
        if seen.disagrees(self.session.delay, self.session.lag):
            out["warning"] = seen.line(self.session.delay, self.session.lag)
        return out

    def _on_message(self, msg: p.Message, vt: float) -> None:
        if isinstance(msg, p.Status):
            t = msg.time_ms / 1000.0
            self._speeds[0].append(t)
            self._speeds[1].append(msg.prop_speeds)
            self._speeds[2].append(msg.prop_ok)
            if (
                msg.mode is p.Mode.FAILSAFE
                and self.state.failsafe is None
                and t > self.state.rearmed_at
            ):
                self.state.failsafe = t
                self.state.health_changed.set()  # wakes the flight, which re-arms
            self.current.status(t, msg.prop_speeds)
            if msg.prop_ok != self.state.prop_ok:
                old = self.state.prop_ok
                self.state.prop_ok = msg.prop_ok
                self.health_old = old
                self.state.health_changed.set()
            sent = self.streamer.last_command if hasattr(self, "streamer") else None
            counters = self.link.counters()
            self.view.status(msg, counters, self.state, sent)
            if self.record is not None:
                lateness = self.streamer.lateness if hasattr(self, "streamer") else []
                self.record.link(vt, counters, lateness[self._lateness_seen :])
                self._lateness_seen = len(lateness)
        elif isinstance(msg, p.Pose):
            self.current.pose(msg.time_ms / 1000.0, np.array(msg.position_m))
            self.outputs.pose(
                msg,
                self.state,
                self.streamer.last_command if hasattr(self, "streamer") else (0,) * 6,
            )
            self.view.pose(msg, self.state)

    async def _fresh_pose(self) -> np.ndarray:
        """Where the vehicle is: the first POSE stamped after now or, with Level 1's
        pose_samples above 1 (a noisy tracking system), the mean of that many in a row,
        taken as measured at their mean time (exact for a vehicle at rest, or drifting at
        a steady speed with the current)."""
        link = self.link
        after = link.clock.now() - 1e-3 if link.clock.synced else -1.0
        poses: list[p.Pose] = []
        for _ in range(self.session.level1.pose_samples):

            def stamped_after(m: p.Message | p.Undecodable, after: float = after) -> bool:
                return isinstance(m, p.Pose) and m.time_ms / 1000.0 >= after

            msg = await link.send_and_wait(
                p.Heartbeat(), stamped_after, timeout_s=5 * self.session.pose_ms / 1000 + 1
            )
            assert isinstance(msg, p.Pose)
            poses.append(msg)
            after = msg.time_ms / 1000.0 + 1e-3
        self._pose_t = sum(m.time_ms for m in poses) / 1000.0 / len(poses)
        return mean_pose(poses)

    async def _inject_faults(self, simulator: bool) -> None:
        """Each fault at its time after the first leg starts (vehicle time), as SIM_FAULT."""
        await self.state.first_leg.wait()
        for fault in sorted(self.session.faults, key=lambda f: f.at):
            await self.link.clock.sleep_until(self.t_start + fault.at)
            if not simulator:
                self._say(f"fault at {fault.at:g} s skipped: the vehicle is not a simulator")
                self.state.faults_not_done.append(
                    {"at": fault.at, "props": list(fault.props), "why": "not a simulator"}
                )
                continue
            self.state.faults_done += 1
            for prop in fault.props:
                t = self.link.clock.now()
                self._say(f"injecting {fault.kind.name} on prop {prop}", "warning", t)
                await self.link.expect_ok(p.SimFault(prop, fault.kind, fault.value))
                self.state.fault_times.append((t, prop, fault.kind.name))

    def _note_faults_not_injected(self) -> None:
        """A fault whose time came after the last maneuver ended was never injected: said,
        and in the summary, so that a session that passes does not pass for a fault it never
        saw."""
        ended = self.link.clock.now() - self.t_start
        tried = self.state.faults_done + len(self.state.faults_not_done)
        for fault in sorted(self.session.faults, key=lambda f: f.at)[tried:]:
            self._say(
                f"fault at {fault.at:g} s on prop(s) {', '.join(map(str, fault.props))} not "
                f"injected: the maneuvers ended {ended:.2f} s after the first leg began",
                "warning",
            )
            self.state.faults_not_done.append(
                {"at": fault.at, "props": list(fault.props), "why": f"ended at {ended:.2f} s"}
            )

    # --------------------------------------------------------------------------------- flying
    async def _maneuver(self, m: Maneuver) -> None:
        self._check_the_folder()
        self._cut = None
        here = await self._fresh_pose()
        if m.target is not None:
            target = target_matrix(*m.target)
        else:
            target = here @ se3.from_gamma(np.asarray(m.gamma))
        self.state.target = target
        self.outputs.target(target)
        if self.record is not None:
            self.record.target(self.link.clock.now(), target)
        legs_left = m.legs
        first = True
        while legs_left > 0:
            # Level 1: where the next intermediate target point is, from where we are now
            leg_goal = here @ se3.from_gamma(leg_target(relative_gamma(here, target), legs_left))
            if self.record is not None and legs_left > 1:
                self.record.target_point(self.link.clock.now(), leg_goal)
            script = m.script if first and m.gamma is not None and m.legs == 1 else "general"
            tf = m.tf / m.legs
            self._schedule()
            aim = (
                self._upstream(here, leg_goal, tf)
                if not first or m.target is not None
                else (relative_gamma(here, leg_goal))
            )
            pl = await self._plan_or_resume(m, script, aim, tf)
            done = await self._fly(pl, "leg")
            first = False
            here = await self._fresh_pose()
            if done:
                legs_left -= 1
                self.state.legs_done += 1
            # after a Level 2 switch the same leg is planned again from the measured pose
        await self._correct(target)

    @property
    def settle_s(self) -> float:
        """Vehicle seconds for the props to spin down once the commands stop."""
        return self.props.settle_s

    @property
    def flight_settle_s(self) -> float:
        """Vehicle seconds a flight waits after its last command: the props' settling and two
        stream periods, for the last command to reach the vehicle and take effect."""
        return self.settle_s + 2 / self.session.stream_hz

    def _schedule(self) -> None:
        """Fix when the flight planned from the pose just measured will start. Under a
        current the vehicle drifts while the planner works, so the start is set ahead by
        what planning last took (and held to): the drift until then is aimed for too."""
        self._planned_from_t = self._pose_t
        budget = max(MIN_LEAD_S, PLAN_BUDGET_FACTOR * self._plan_s)
        self._start_at = self._pose_t + budget if self.drift.any() else 0.0

    def _lead(self) -> float:
        """Vehicle seconds from the measured pose to the scheduled start of the flight."""
        return max(0.0, self._start_at - self._planned_from_t)

    def _drift_span(self, duration: float) -> float:
        """Vehicle seconds the water carries the vehicle from the measured pose to the pose
        that will measure the landing: the lead, half a stream period on average to the
        flight's first deadline, the flight, its settling, and half a POSE period on average
        to the next POSE."""
        return (
            self._lead()
            + 0.5 / self.session.stream_hz
            + duration
            + self.flight_settle_s
            + 0.5 * self.session.pose_ms / 1000
        )

    def _upstream(self, here: np.ndarray, goal: np.ndarray, duration: float) -> np.ndarray:
        """The relative target that lands on `goal` once the estimated water current has
        carried the vehicle until the flight starts, through `duration` and the settle time
        (vehicle seconds)."""
        shifted = goal.copy()
        shifted[:3, 3] -= self.drift * self._drift_span(duration)
        return relative_gamma(here, shifted)

    @property
    def drift(self) -> np.ndarray:
        """The water current as measured so far (world frame, m/s)."""
        return self.current.velocity()

    def _current_mm_s(self) -> list[float]:
        """The current as measured so far, for the summary (world frame, mm/s)."""
        return [round(1000 * float(v), 4) for v in self.drift]

    async def _correct(self, target: np.ndarray) -> None:
        """Level 1 at the end: measure, re-plan from there, until within tolerance. Stopping
        short of it, it says why (and the summary's level1_stops)."""
        lv = self.session.level1
        if not lv.enabled:
            return
        here = await self._fresh_pose()
        self._warn_of_tracking_noise()
        history: list[float] = []  # position error before each correction, mm
        for n in range(lv.max_corrections + 1):
            dp, da = errors(here, target)
            if dp <= lv.tolerance_mm and da <= lv.tolerance_deg:
                return
            history.append(dp)
            if n == lv.max_corrections:
                self._stopped_short(
                    f"out of corrections ({lv.max_corrections}, [level1] max_corrections)",
                    history,
                    da,
                )
                return
            self._say(f"Level 1: {dp:.2f} mm, {da:.3f} deg off target: correction {n + 1}")
            self.state.corrections += 1
            tf = lv.correction_tf
            self._schedule()
            # several durations, each aimed upstream of the current for its own length
            candidates = tuple(
                (d, self._upstream(here, target, d)) for d in (tf, 1.25 * tf, 1.5 * tf, 0.8 * tf)
            )
            gamma = candidates[0][1]
            m = Maneuver(script="general", gamma=tuple(gamma), tf=tf, refine=True)
            # the shortest that is predicted to land well inside the tolerance
            good_enough = GOOD_ENOUGH_SHARE * lv.tolerance_mm / 1000
            pl = await self._plan(m, "general", gamma, tf, candidates, good_enough)
            landing = here @ se3.from_gamma(pl.predicted_gamma)  # where the props take it
            landing[:3, 3] += self.drift * self._drift_span(pl.script.t_f)  # the current
            predicted_mm = 1000 * float(np.linalg.norm(landing[:3, 3] - target[:3, 3]))
            if predicted_mm >= dp and da <= lv.tolerance_deg:
                self._stopped_short(
                    f"the best correction is predicted to land {predicted_mm:.2f} mm off, no "
                    "closer: staying here",
                    history,
                    da,
                )
                return
            await self._fly(pl, "correction")
            here = await self._fresh_pose()

    def _stopped_short(self, reason: str, history: list[float], da: float) -> None:
        """Level 1 ends outside its tolerance: why, with what made it worse and the noise."""
        lv = self.session.level1
        why = [reason]
        if len(history) >= 2 and history[-1] > history[-2]:
            why.append(
                f"the last correction made it worse ({history[-2]:.2f} -> {history[-1]:.2f} mm)"
            )
        off_mm = self._measurement_noise_mm()
        if off_mm > lv.tolerance_mm / 4:
            why.append(
                f"the tracking noise leaves each measurement about {off_mm:.2f} mm off, against "
                f"a {lv.tolerance_mm:g} mm tolerance"
            )
        text = "; ".join(why)
        self._say(
            f"Level 1 stops {history[-1]:.2f} mm, {da:.3f} deg off target (tolerance "
            f"{lv.tolerance_mm:g} mm, {lv.tolerance_deg:g} deg): {text}",
            "warning",
        )
        self.state.level1_stops.append(
            {
                "t": round(self.link.clock.now(), 3),
                "maneuver": self.state.maneuver_index,
                "position_error_mm": round(history[-1], 4),
                "attitude_error_deg": round(da, 4),
                "why": text,
            }
        )

    def _measurement_noise_mm(self) -> float:
        """How far off a measurement (the mean of pose_samples POSEs) is for the tracking
        noise alone: a POSE's scatter on each of 3 axes, averaged over the samples."""
        sigma_mm = 1000 * self.current.tracking_noise()
        return sigma_mm * math.sqrt(3 / self.session.level1.pose_samples)

    def _warn_of_tracking_noise(self) -> None:
        """Say so when the tracking system's noise, as the still POSEs scatter, leaves a
        measurement (the mean of pose_samples POSEs) off by more than half the tolerance:
        Level 1 then chases the noise, and how many POSEs would do."""
        lv = self.session.level1
        sigma_mm = 1000 * self.current.tracking_noise()
        off_mm = self._measurement_noise_mm()
        if off_mm > lv.tolerance_mm / 2:
            needed = math.ceil(12 * (sigma_mm / lv.tolerance_mm) ** 2)
            advice = (
                f"[level1] pose_samples = {needed} would do"
                if needed <= MAX_POSE_SAMPLES
                else f"even {MAX_POSE_SAMPLES} POSEs (the most) need a tolerance of "
                f"{2 * sigma_mm * math.sqrt(3 / MAX_POSE_SAMPLES):.2f} mm"
            )
            self._say(
                f"Level 1: the tracking system's noise ({sigma_mm:.2f} mm a POSE on each axis) "
                f"leaves a measurement of {lv.pose_samples} POSE(s) {off_mm:.2f} mm off, more "
                f"than half the {lv.tolerance_mm:g} mm tolerance: {advice}",
                "warning",
            )

    async def _plan_or_resume(
        self, m: Maneuver, script: str, gamma: np.ndarray, tf: float
    ) -> VehiclePlan:
        """A plan for the leg, from the measured pose. After a watchdog trip on an authority
        that cannot be planned for from anywhere (the tank experiment's roll and pitch pairs
        reach rotations only), the cut script goes on from where the trip cut it instead."""
        cut, self._cut = self._cut, None
        if cut is not None and not controllability(self.state.authority).controllable:
            self._say(
                f"{self.state.authority} cannot be planned for from the measured pose: "
                f"{cut.script.name} goes on from where the watchdog cut it"
            )
            return cut
        return await self._plan(m, script, gamma, tf)

    async def _plan(
        self,
        m: Maneuver,
        script: str,
        gamma: np.ndarray,
        tf: float,
        candidates: tuple[tuple[float, np.ndarray], ...] | None = None,
        good_enough: float = 0.0,
    ) -> VehiclePlan:
        """A script for this leg, fitted to 8 bits and aimed through the station's prop model,
        planned in a worker process while the stream goes on."""
        auth = self.state.authority
        eps, periods = m.eps, m.m
        candidates = candidates or ((tf, gamma),)
        if script == "general" and m.target is None and self._paper_form:
            script = preferred_script(auth)
            eps, periods = None, None  # a substituted paper script takes its own eps and M
        loop = asyncio.get_running_loop()
        try:
            work = loop.run_in_executor(
                self.pool,
                best_leg,
                candidates,
                good_enough,
                script,
                eps,
                periods,
                m.refine,
                auth,
                self.props,
                self.session.stream_hz,
                self.link.calibration,
                self.session.compensate,
            )
            # in lockstep a plan costs a fixed plan_s of vehicle time, whatever the machine
            vp = await self.link.clock.compute(work)
        except (PlanningError, LegError) as err:
            raise SessionAbort(f"planning failed: {err}") from err
        except BrokenExecutor as err:
            raise SessionAbort(
                "the planning worker process died (killed, or out of memory) while it planned"
            ) from err
        # from the measured pose to a plan in hand: the next flight's start is set by it
        self._plan_s = self.link.clock.now() - self._planned_from_t
        self.state.plans.append(
            {
                "t": round(self.link.clock.now(), 3),
                "script": vp.script.name,
                "authority": list(auth.names),
                "t_f": vp.script.t_f,
                "gamma": [float(v) for v in gamma],
                "predicted_gamma": [float(v) for v in vp.predicted_gamma],
                "predicted_miss": vp.predicted_error,
                # the water current the aim allowed for (Level 1's estimate, world frame)
                "current_mm_s": self._current_mm_s(),
            }
        )
        return vp

    async def _fly(self, pl: VehiclePlan, what: str) -> bool:
        """Stream one plan; True when it ran to the end, False when Level 2 cut it short."""
        streamer, clock = self.streamer, self.link.clock
        cmds = pl.commands
        start = streamer.next_deadline(max(self._start_at, clock.now() + 2 * streamer.period))
        rate, n = streamer.rate_hz, len(cmds)

        def source(t: float) -> tuple[int, ...] | None:
            k = round((t - start) * rate)
            return tuple(cmds[k].tolist()) if 0 <= k < n else (0,) * 6

        if self.state.failsafe is not None:  # tripped while this was planned: props at 0
            await self._rearm()
        if self.state.prop_ok != self.state.planned_ok:  # changed while this was planned
            await self._level2()
            return False
        if not self.state.first_leg.is_set():
            self.t_start = start
            self.state.first_leg.set()
        self.state.phase = f"{what}: {pl.script.name}"
        self.state.flight = (start, pl.script.t_f)
        self._say(
            f"{what}: {pl.script.name} on "
            f"{self.state.authority}, {pl.script.t_f:.1f} s, commands "
            f"{int(cmds.min())}..{int(cmds.max())}, predicted miss "
            f"{pl.predicted_error:.2e}",
            when=start,
        )
        self.current.commanding(start, start + pl.script.t_f)
        streamer.source = source
        settle = self.flight_settle_s
        self.state.health_changed.clear()
        finished = asyncio.create_task(clock.sleep_until(start + pl.script.t_f + settle))
        changed = asyncio.create_task(self.state.health_changed.wait())
        lost = asyncio.create_task(self.link.closed.wait())
        unwritable = asyncio.create_task(self.writes.failed.wait())
        waits = {finished, changed, lost, unwritable}
        await asyncio.wait(waits, return_when=asyncio.FIRST_COMPLETED)
        for task in waits:
            task.cancel()
        self.state.flight = None
        if self.link.error is not None:
            raise SessionAbort(f"link lost: {self.link.error}")
        self._check_the_folder()
        if self.state.failsafe is not None:
            cut = min(n, max(0, round((self.state.failsafe - start) * rate)))
            if cut >= n:  # tripped while the props spun down: the script was flown whole
                await self._rearm("the script had been flown whole")  # the props held at 0
                return True
            await self._rearm()
            self._cut = replace(
                pl,
                script=replace(pl.script, t_f=(n - cut) / rate),
                commands=cmds[cut:],
            )
            return False
        if self.state.health_changed.is_set() and self.state.prop_ok != self.state.planned_ok:
            await self._level2()
            return False
        streamer.source = self._hold
        return True

    def _check_the_folder(self) -> None:
        """A folder that stopped taking the record stops the session."""
        if self.writes.error is not None:
            raise SessionAbort(f"{self.writes.error} (in {self.folder})")

    async def _rearm(self, then: str = "planning again from the measured pose") -> None:
        """The vehicle's watchdog tripped: the stream stalled past watchdog_ms (a loaded
        machine at a high time scale, say) and the vehicle went to FAILSAFE with its props
        stopped. ARM again, as an operator would, let the props spin down, and go on: the
        flight it cut short is planned again from the measured pose."""
        t = self.state.failsafe
        assert t is not None
        self.streamer.source = self._hold
        watchdog = self.link.info.watchdog_ms if self.link.info else "?"
        if len(self.state.watchdog_trips) >= MAX_WATCHDOG_REARMS:
            raise SessionAbort(
                f"the vehicle's watchdog tripped {len(self.state.watchdog_trips) + 1} times "
                f"(FAILSAFE at t={t:.2f} s): the command stream keeps stalling "
                f"past {watchdog} ms; session stopped"
            )
        self.state.watchdog_trips.append(t)
        self._say(
            f"the vehicle's watchdog tripped (no command for {watchdog} ms): re-arming, and {then}",
            "warning",
            t,
        )
        await self.link.arm()
        self.state.rearmed_at = self.link.clock.now()
        self.state.failsafe = None
        self.state.health_changed.clear()  # a change of prop health shows as prop_ok
        await self.link.clock.sleep(self.settle_s)

    async def _level2(self) -> None:
        """A prop's health changed: zero everything, derive the authority, carry on."""
        self.streamer.source = self._hold
        self.state.health_changed.clear()
        before = self.health_old
        t = self.link.clock.now()
        old = self.state.authority
        fault_t = max((ft for ft, _, _ in self.state.fault_times if ft <= t), default=None)
        switch = Switch(t, "", str(old), "", fault_t)
        self.state.switches.append(switch)
        ok = self.state.prop_ok
        self._adopt(switch, before, ok)
        # let the props spin down before measuring where the vehicle is; a further change of
        # health meanwhile (the second prop of a pair, say) joins the same switch
        await self.link.clock.sleep(self.settle_s)
        while self.state.prop_ok != ok:
            ok = self.state.prop_ok
            self._adopt(switch, before, ok)
            await self.link.clock.sleep(self.settle_s)
        self._refuse_a_stuck_prop(ok)

    def _refuse_a_stuck_prop(self, ok: int) -> None:
        """Once the healthy props have spun down, a failed prop that still spins is a push
        no drift-free script can be planned around: stop, and say what it pushes."""
        status = self.link.status
        failed = [i + 1 for i in range(6) if not ok >> i & 1]
        push = (
            None
            if status is None
            else stuck_push(status.prop_speeds, failed, self.link.calibration)
        )
        if push is not None:
            raise SessionAbort(
                f"{push}, which no motion script of {self.state.authority} can be planned "
                "around (the planner's scripts assume no drift): session stopped"
            )

    def _adopt(self, switch: Switch, before: int, ok: int) -> None:
        """The authority for prop health `ok`, checked and taken; the switch says why."""
        new = authority_left(self.session.authority, ok)
        failed = [i + 1 for i in range(6) if before >> i & 1 and not ok >> i & 1]
        back = [i + 1 for i in range(6) if ok >> i & 1 and not before >> i & 1]
        switch.reason = ", ".join(
            [f"prop {i} failed" for i in failed] + [f"prop {i} recovered" for i in back]
        )
        switch.new = str(new)
        self._say(
            f"Level 2: {switch.reason}: all commands zeroed; authority {switch.old} -> {new}",
            "warning",
        )
        c = controllability(new)
        if not c.controllable:
            raise SessionAbort(
                f"after {switch.reason} the authority {new} is not "
                f"controllable (never reaches {', '.join(c.unreachable)}): "
                "session stopped"
            )
        self.state.authority = new
        self.state.planned_ok = ok
        self.state.health_changed.clear()

    # --------------------------------------------------------------------------------- ending
    def _final(self, final: np.ndarray) -> dict[str, object]:
        target = self.state.target if self.state.target is not None else final
        dp, da = errors(final, target)
        net = relative_gamma(self.start_pose, final)
        return {
            "final": {
                "position_error_mm": dp,
                "attitude_error_deg": da,
                "position_m": [float(v) for v in final[:3, 3]],
                "target_m": [float(v) for v in target[:3, 3]],
                "pose_time_s": self._pose_t,  # vehicle time of the POSE measured
                "net_gamma": [float(v) for v in net],
                "net_yaw_deg": math.degrees(float(net[2])),
                # Level 1's estimate of the water current at the end (world frame)
                "current_mm_s": self._current_mm_s(),
                # and of the tracking system's noise (a POSE's scatter on each axis)
                "tracking_noise_mm": round(1000 * self.current.tracking_noise(), 4),
            }
        }

    async def _finish(
        self, link: VehicleLink, streamer: CommandStreamer | None, task: asyncio.Task[None] | None
    ) -> None:
        if streamer is not None:
            streamer.stop()
        if task is not None:
            with contextlib.suppress(asyncio.CancelledError, Exception):
                await asyncio.wait_for(task, 2.0)
        disarmed = False
        if link.error is None and link.info is not None:
            with contextlib.suppress(p.ScampError, OSError, TimeoutError):
                link.send(p.MotorCmd((0,) * 6))
                await link.disarm()
                disarmed = True
                await link.expect_ok(p.SetRate(p.MsgType.STATUS, 0))
                await link.expect_ok(p.SetRate(p.MsgType.POSE, 0))
                await link.clock.sleep(0.3)
                # the last frame the vehicle sends: all before it counted. With the streams off
                # the link's silence watchdog is running: a HELLO the line damaged must be sent
                # again well before it fires (0.9 s of wall time in all)
                await link.handshake(timeout_s=FINAL_HELLO_TIMEOUT_S)
        self.lost_between_hellos = link.stream.decoder.lost - getattr(self, "hello_lost", 0)
        # a disarmed vehicle takes no MOTOR_CMD (SPEC: NOT_ARMED); zero it only if need be,
        # also when the link failed: a vehicle that fell silent may still hear
        # the embedded vehicle is left standing still where the session ended (it is stopped
        # next); one on a port goes back to real time
        await link.close(zero_motors=not disarmed, leave_lockstep=self.port is not None)

    def _report(
        self, streamer: CommandStreamer | None, sim: SimProcess | None
    ) -> dict[str, object]:
        link_stats = self.link.counters() | {"lost_since_hello": self.lost_between_hellos}
        if self.link.status is not None:
            link_stats["vehicle_rx_crc_errors"] = self.link.status.rx_crc_errors
            link_stats["vehicle_rx_bad_frames"] = self.link.status.rx_bad_frames
        info = self.link.info
        out: dict[str, object] = {
            "versions": {
                "station": package_version(),
                "vehicle": info.firmware_id if info is not None else None,
            },
            "clock": self.link.clock.describe() | self.link.lockstep_stats(),
            "seed": self.seed if self.port is None else None,
            "link": link_stats,
            "jitter_ms": streamer.jitter_ms() if streamer else {},
            "switches": [s.__dict__ for s in self.state.switches],
            "watchdog_trips": [round(t, 3) for t in self.state.watchdog_trips],
            "corrections": self.state.corrections,
            "level1_stops": self.state.level1_stops,
            "faults_not_injected": self.state.faults_not_done,
            "faults": [{"t": t, "prop": pr, "kind": k} for t, pr, k in self.state.fault_times],
            "plans": self.state.plans,
        }
        sim_summary = self.folder / "sim-summary.json"
        if sim is not None and sim_summary.exists():
            try:
                vehicle = json.loads(sim_summary.read_text())
            except (OSError, ValueError):  # the vehicle could not write it (a full disk)
                vehicle = {"error": "sim-summary.json is not whole"}
            # each late tick is in sim-summary.json; here, how many
            vehicle["late_ticks"] = len(vehicle.get("late_ticks", ()))
            out["vehicle"] = vehicle
        return out
