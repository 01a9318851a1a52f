"""What a session leaves behind, typed: the runner builds a SessionResult, the checks judge
it, the outputs write it (summary.json is `summary()`), and the CLIs and campaigns read it."""

from __future__ import annotations

from dataclasses import asdict, dataclass, field, replace
from enum import StrEnum
from pathlib import Path
from typing import TYPE_CHECKING

from scamp_cli.json_documents import JsonObject

from ...runtime.clock import ClockRecord

if TYPE_CHECKING:
    from ...planning.feasibility import Verdict


class Ending(StrEnum):
    """How a session ended; each console script maps it to one exit status."""

    PASSED = "passed"  # flown to the end, every check passed
    FAILED = "failed"  # flown to the end, a check failed
    STOPPED = "stopped"  # stopped short: a plan refused, an authority left uncontrollable
    NOT_STARTED = "not-started"  # no vehicle answered, or not as asked
    LINK_FAILED = "link-failed"  # the link to the vehicle failed
    FOLDER_FAILED = "folder-failed"  # the session folder stopped taking the record
    INTERRUPTED = "interrupted"  # Ctrl-C, SIGTERM or SIGHUP
    INFEASIBLE = "infeasible"  # physics forbids the run (planning.feasibility): not a failure


@dataclass(frozen=True, slots=True)
class FinalPose:
    """The final pose against the last maneuver's target: the last measurement, or where
    the vehicle drifts at rest, that measurement referred back to the landing's time."""

    position_error_mm: float
    attitude_error_deg: float
    position_m: list[float]
    target_m: list[float]
    pose_time_s: float  # vehicle time of the POSE measured
    net_gamma: list[float]  # from the pose at the start to this one
    net_yaw_deg: float
    current_mm_s: list[float]  # Level 1's estimate of the water current (world frame)
    tracking_noise_mm: float  # ... and of a POSE's scatter on each axis
    # vehicle seconds the final measurement was referred back along the vehicle's drift at
    # rest, to when the last flight's landing was measured (0: not referred)
    referred_back_s: float = 0.0


@dataclass(frozen=True, slots=True)
class Switch:
    """One Level 2 switch: when, why, from which authority to which."""

    time_s: float
    reason: str
    old: str
    new: str
    fault_time_s: float | None = None  # the injected fault it answers, if any


@dataclass(frozen=True, slots=True)
class PlanRecord:
    """One plan the station flew (or meant to): what it aimed for and what it forecast."""

    t: float
    script: str
    authority: list[str]
    t_f: float
    gamma: list[float]
    predicted_gamma: list[float]
    predicted_miss: float
    current_mm_s: list[float]  # the water current the aim allowed for


@dataclass(frozen=True, slots=True)
class Level1Stop:
    """Level 1 stopped outside its tolerance, and why."""

    t: float
    maneuver: int
    position_error_mm: float
    attitude_error_deg: float
    why: str


@dataclass(frozen=True, slots=True)
class FaultRecord:
    t: float
    prop: int
    kind: str


@dataclass(frozen=True, slots=True)
class FaultNotInjected:
    at: float
    props: list[int]
    why: str


@dataclass(frozen=True, slots=True)
class CheckOutcome:
    name: str
    kind: str
    observed: float | None
    limit: str
    passed: bool


@dataclass(frozen=True, slots=True)
class PropSeen:
    """One prop's delay and lag fitted to what STATUS said it did (a vehicle profile's)."""

    prop: int
    delay_s: float
    lag_s: float
    lag_sigma: float


@dataclass(frozen=True, slots=True)
class PropsSeen:
    """One delay and lag fitted to what STATUS said the props did under the commands sent,
    with a line when it disagrees with what the plans assumed."""

    delay_s: float
    delay_sigma: float | None  # None where the fit gives none (JSON has no inf)
    lag_s: float
    lag_sigma: float | None
    residual_rms: float
    statuses: int
    each: tuple[PropSeen | None, ...] | None = None  # a vehicle profile: each prop's own
    warning: str | None = None

    def summary(self) -> JsonObject:
        out: JsonObject = {
            "delay_s": self.delay_s,
            "delay_sigma": self.delay_sigma,
            "lag_s": self.lag_s,
            "lag_sigma": self.lag_sigma,
            "residual_rms": self.residual_rms,
            "statuses": self.statuses,
        }
        if self.each is not None:
            out["each"] = [None if e is None else asdict(e) for e in self.each]
        if self.warning is not None:
            out["warning"] = self.warning
        return out


@dataclass(frozen=True, slots=True)
class PropModel:
    """The props as the session's plans modelled them: its declared lag and delay, and the
    vehicle profile's figures where it had one."""

    lag_s: float
    delay_s: float
    source: str
    props: str | None = None  # the profile's one line: delays, lags and gains
    figure11_rot_units_per_rad_s: float | None = None
    figure11_trans_units_per_m_s: float | None = None

    def summary(self) -> JsonObject:
        out: JsonObject = {"lag_s": self.lag_s, "delay_s": self.delay_s, "source": self.source}
        if self.props is not None:
            out |= {
                "props": self.props,
                "figure11_rot_units_per_rad_s": self.figure11_rot_units_per_rad_s,
                "figure11_trans_units_per_m_s": self.figure11_trans_units_per_m_s,
            }
        return out


@dataclass(frozen=True, slots=True)
class FlightReport:
    """What flying the session came to: flown to the end, with the final pose measured; or
    stopped short, with why and how it ended."""

    ok: bool = False
    final: FinalPose | None = None
    error: str | None = None
    ending: Ending | None = None


@dataclass(frozen=True, slots=True)
class SessionResult:
    """One session's outcome. `ok`: flown to the end (the checks may still fail)."""

    session: str
    port: str
    folder: Path
    ok: bool = False
    error: str | None = None
    ending: Ending | None = None  # set by `judged` when the session did not stop early
    final: FinalPose | None = None
    versions: dict[str, str | None] = field(default_factory=dict)
    clock: ClockRecord | None = None
    seed: int | None = None
    link: dict[str, int] = field(default_factory=dict)
    jitter_ms: dict[str, float] = field(default_factory=dict)
    switches: tuple[Switch, ...] = ()
    watchdog_trips: tuple[float, ...] = ()
    corrections: int = 0
    correction_times: tuple[float, ...] = ()  # vehicle time each Level 1 correction began
    level1_stops: tuple[Level1Stop, ...] = ()
    faults_not_injected: tuple[FaultNotInjected, ...] = ()
    faults: tuple[FaultRecord, ...] = ()
    plans: tuple[PlanRecord, ...] = ()
    vehicle: JsonObject | None = None  # the embedded vehicle's own summary (sim-summary.json)
    props_seen: PropsSeen | None = None
    prop_model: PropModel | None = None  # the props as the plans modelled them
    t_start: float = 0.0  # vehicle time the first leg began: fault times count from it
    verdict: Verdict | None = None  # the feasibility verdict: the last one made
    checks: tuple[CheckOutcome, ...] = ()
    # each phase the session entered (station/session/control/phases.py), with its vehicle time
    phases: tuple[tuple[float, str], ...] = ()
    summary_lines: tuple[str, ...] = ()  # summary.txt, also printed by the CLIs

    @property
    def passed(self) -> bool:
        return self.ok and all(c.passed for c in self.checks)

    @property
    def ended(self) -> Ending:
        if self.ending is not None:
            return self.ending
        return Ending.PASSED if self.passed else Ending.FAILED

    def judged(self, checks: tuple[CheckOutcome, ...]) -> SessionResult:
        return replace(self, checks=checks)

    def summary(self) -> JsonObject:
        """summary.json: every field but the printed lines, with `passed` and `ended`."""
        out: JsonObject = {
            "session": self.session,
            "port": self.port,
            "folder": str(self.folder),
            "ok": self.ok,
        }
        if self.error is not None:
            out["error"] = self.error
        if self.final is not None:
            out["final"] = asdict(self.final)
        out |= {
            "versions": self.versions,
            "clock": self.clock.summary() if self.clock is not None else {},
            "seed": self.seed,
            "link": self.link,
            "jitter_ms": self.jitter_ms,
            "switches": [asdict(s) for s in self.switches],
            "watchdog_trips": list(self.watchdog_trips),
            "corrections": self.corrections,
            "correction_times": list(self.correction_times),
            "level1_stops": [asdict(s) for s in self.level1_stops],
            "faults_not_injected": [asdict(f) for f in self.faults_not_injected],
            "faults": [asdict(f) for f in self.faults],
            "plans": [asdict(pl) for pl in self.plans],
        }
        if self.vehicle is not None:
            out["vehicle"] = self.vehicle
        if self.props_seen is not None:
            out["props_seen"] = self.props_seen.summary()
        if self.prop_model is not None:
            out["prop_model"] = self.prop_model.summary()
        if self.verdict is not None:
            out["verdict"] = self.verdict.summary()
        out |= {
            "t_start": self.t_start,
            "checks": [asdict(c) for c in self.checks],
            "phases": [{"t": round(t, 4), "phase": phase} for t, phase in self.phases],
            "passed": self.passed,
            "ended": str(self.ended),
        }
        return out
