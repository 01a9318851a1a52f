"""Session files (TOML): what to connect to, what to do, what to inject, what to check.

Every problem is one SessionError naming the key, e.g.
    park.toml: maneuver[1].tf: must be a positive number, got 'ten'
"""

from __future__ import annotations

import math
import tomllib
from collections.abc import Sequence
from dataclasses import dataclass, field
from importlib import resources
from pathlib import Path
from typing import Any

import protocol as p
from protocol import FaultKind, ScampError
from protocol.vehicle import DEFAULT_BAUD, N_PROPS, line_rate_bytes_per_s
from scamp_cli.json_documents import JsonObject

from ...planning.body_response import BodyResponse, BodyResponseError
from ...planning.planner import SCRIPT_NAMES
from ...planning.prop_specs import VehicleProfile, VehicleProfileError
from . import overrides as ov
from .checks import CHECKS, Check


class SessionError(ScampError, ValueError):
    """A session file that cannot be run as written."""


@dataclass(frozen=True)
class Maneuver:
    script: str = "general"
    gamma: tuple[float, ...] | None = None  # relative to where the maneuver starts
    target: tuple[float, float, float, float] | None = None  # x, y, z (m), yaw (deg), world
    tf: float = 20.0
    eps: float | None = None
    m: float | None = None
    refine: bool = True
    legs: int = 1


@dataclass(frozen=True)
class Fault:
    at: float  # vehicle seconds after the first maneuver starts
    prop: int
    kind: FaultKind
    value: int = 0
    more: tuple[int, ...] = ()  # further props failing the same way at the same time

    @property
    def props(self) -> tuple[int, ...]:
        return (self.prop, *self.more)


MAX_POSE_SAMPLES = 50  # POSEs averaged for one measurement, at most
MAX_SESSION_S = 3600.0  # vehicle seconds: a maneuver's tf, a fault's time, at most


@dataclass(frozen=True)
class Level1Settings:
    enabled: bool = True
    tolerance_mm: float = 1.0
    tolerance_deg: float = 0.2
    max_corrections: int = 3
    correction_tf: float = 12.0
    # POSEs averaged for each measurement (a noisy tracker); None ("auto"): as many as the
    # tracking noise measured so far needs
    pose_samples: int | None = 1


@dataclass(frozen=True)
class Session:
    name: str
    path: Path
    description: str = ""
    baud: int = DEFAULT_BAUD
    stream_hz: float = 50.0
    status_ms: int = 50
    pose_ms: int = 100
    lag: float = 0.3
    delay: float = 0.1
    compensate: bool = True
    profile: VehicleProfile | None = None  # [vehicle] profile: each prop as measured
    # [vehicle] response: the vehicle as a body in water (planning/body_response.py)
    response: BodyResponse | None = None
    identify: bool = False  # [vehicle] identify: measure the vehicle before flying
    authority: str = "full"
    # the water current as the file gives it (world frame); flown as `current_mm_s`
    current_asked_mm_s: tuple[float, float, float] = (0.0, 0.0, 0.0)
    sim_time_scale: int = 1
    sim_args: tuple[str, ...] = ()
    # [link] key: a signed session under this key file (docs/protocol.md), its key_id
    key_file: str | None = None
    key_id: int = 1
    seed: int = 0  # every random draw of the embedded vehicle (line noise, tracking noise)
    plan_s: float = 0.5  # vehicle seconds each plan costs in lockstep
    maneuvers: tuple[Maneuver, ...] = ()
    faults: tuple[Fault, ...] = ()
    checks: tuple[Check, ...] = ()
    level1: Level1Settings = field(default_factory=Level1Settings)
    # [level2] fly: after a switch, "declared" flies the session's authority as the props
    # leave it (the paper's scripts where it is one of its examples); "fastest" what the
    # props left push, a lost direction as its bracket's cycles (the verdict's own)
    level2_fly: str = "declared"
    # the file's tables as read, --set values applied: what the session folder keeps
    tables: JsonObject = field(default_factory=dict, compare=False, repr=False)

    @property
    def current_mm_s(self) -> tuple[int, int, int]:
        """The current as SIM_CURRENT carries it, whole mm/s on each axis (the spec's
        3 x i16); where that is not the one asked, the session says so as it starts."""
        return whole_mm_s(self.current_asked_mm_s)


class _Reader:
    """Typed access to one table of the file, naming the key in every error."""

    def __init__(self, file: str, where: str, table: JsonObject) -> None:
        self.file, self.where, self.table = file, where, table
        self.used: set[str] = set()

    def _fail(self, key: str, problem: str) -> SessionError:
        return SessionError(f"{self.file}: {self.where}{key}: {problem}")

    def get(
        self, key: str, kind: type | tuple[type, ...], default: Any = None, required: bool = False
    ) -> Any:
        self.used.add(key)
        if key not in self.table:
            if required:
                raise self._fail(key, "is required")
            return default
        value = self.table[key]
        if (
            isinstance(value, bool)
            and kind is not bool
            and bool not in (kind if isinstance(kind, tuple) else (kind,))
        ):
            raise self._fail(key, f"must be {_kind_name(kind)}, got {value!r}")
        if not isinstance(value, kind):
            raise self._fail(key, f"must be {_kind_name(kind)}, got {value!r}")
        return value

    def number(
        self,
        key: str,
        default: float | None = None,
        positive: bool = False,
        required: bool = False,
        most: float | None = None,
    ) -> float | None:
        """A finite number (NaN and infinity mean nothing in a session file), positive
        if asked, and at most `most`."""
        value = self.get(key, (int, float), default, required)
        if value is None:
            return None
        if not math.isfinite(value):
            raise self._fail(key, f"must be a finite number, got {value!r}")
        if positive and not value > 0:
            raise self._fail(key, f"must be a positive number, got {value!r}")
        if most is not None and value > most:
            raise self._fail(key, f"must be at most {most:g}, got {value!r}")
        return float(value)

    def value(
        self, key: str, default: float, positive: bool = False, most: float | None = None
    ) -> float:
        """number() for a key with a default: the default when the key is absent."""
        value = self.number(key, default, positive=positive, most=most)
        return default if value is None else value

    def numbers(self, key: str, n: int, default: Any = None) -> tuple[float, ...] | None:
        value = self.get(key, list, default)
        if value is default:
            return None if default is None else tuple(default)
        if len(value) != n or not all(
            isinstance(v, (int, float)) and not isinstance(v, bool) for v in value
        ):
            raise self._fail(key, f"must be a list of {n} numbers, got {value!r}")
        if not all(math.isfinite(v) for v in value):
            raise self._fail(key, f"must be a list of {n} finite numbers, got {value!r}")
        return tuple(float(v) for v in value)

    def done(self) -> None:
        unknown = sorted(set(self.table) - self.used)
        if unknown:
            raise self._fail(unknown[0], "is not a key this table knows")

    def sub(self, key: str) -> _Reader:
        return _Reader(self.file, f"{self.where}{key}.", self.get(key, dict, {}))


def _check_link_budget(file: str, session: Session) -> None:
    """Both directions of the line must carry what the session asks of them: the command
    stream one way, STATUS and POSE the other (each with its share of the line, as the
    stream: the rest is for requests and their answers)."""
    from ...runtime.streamer import LINK_SHARE, rate_refusal

    tag = p.TAG_BYTES if session.key_file is not None else 0
    refusal = rate_refusal(session.stream_hz, session.baud, tag)
    if refusal is not None:
        raise SessionError(f"{file}: vehicle.stream_hz: {refusal}")
    line = line_rate_bytes_per_s(session.baud)
    status = (p.OVERHEAD + tag + p.Status.STRUCT.size) * 1000 / session.status_ms
    pose = (p.OVERHEAD + tag + p.Pose.STRUCT.size) * 1000 / session.pose_ms
    if status + pose > LINK_SHARE * line:
        raise SessionError(
            f"{file}: vehicle.status_ms/pose_ms: STATUS every {session.status_ms} ms and POSE "
            f"every {session.pose_ms} ms need {status + pose:.0f} bytes/s from the vehicle; "
            f"at {session.baud} baud the line carries {line:.0f}"
        )


# scamp-sim options the station sets itself: a session that named them would be overridden
STATION_SIM_OPTIONS = {
    "--seed": "[sim] seed",
    "--time-scale": "[sim] time_scale",
    "--lockstep": "the station's clock (scamp-station run --clock)",
    "--truth-log": "the session folder",
    "--summary-json": "the session folder",
    "--key": "[link] key (or scamp-station run --key)",
    "--key-id": "[link] key_id (or scamp-station run --key-id)",
}


#: the longest prop lag or delay the station models (its settle time is 5 lags)
MAX_PROP_SECONDS = 10.0
MAX_PLAN_S = 60.0  # vehicle seconds a plan may be said to cost in lockstep

# [sim] keys for the emulated vehicle as it is (what the station believes is [vehicle]'s):
# key -> (scamp-sim option, lowest value, highest value or None)
VEHICLE_OPTIONS: dict[str, tuple[str, float, float | None]] = {
    "lag": ("--lag", 0.0, 3600.0),  # as scamp-sim takes them
    "delay": ("--delay", 0.0, 3600.0),
    "pendulum_tau": ("--pendulum-tau", 0.0, 3600.0),
    "pose_noise_mm": ("--pose-noise-mm", 0.0, None),
    "pose_noise_deg": ("--pose-noise-deg", 0.0, None),
    "ber": ("--ber", 0.0, 0.5),
    "drop": ("--drop", 0.0, 0.5),
}


def _vehicle_options(sim: _Reader) -> tuple[str, ...]:
    args: list[str] = []
    for key, (option, lo, hi) in VEHICLE_OPTIONS.items():
        value = sim.number(key)
        if value is None:
            continue
        if not (lo <= value and (hi is None or value <= hi)) or not math.isfinite(value):
            allowed = f"{lo:g}..{hi:g}" if hi is not None else f"{lo:g} or more"
            raise sim._fail(key, f"must be {allowed}, got {value!r}")
        args += [option, repr(value)]
    return tuple(args)


def _profile(vehicle: _Reader, session_path: Path, identify: bool) -> VehicleProfile | None:
    """[vehicle] profile = "vehicle.toml" (what `scamp-station identify` wrote), relative to
    the session file; `identify = true` instead measures the vehicle first. The tables keep
    the path resolved, so that the session folder's copy finds it from anywhere."""
    name = vehicle.get("profile", str, None)
    if name is None:
        return None
    if identify:
        raise vehicle._fail("identify", "give profile or identify = true, not both")
    try:
        profile = VehicleProfile.load(session_path.parent / name)
    except VehicleProfileError as err:
        raise vehicle._fail("profile", str(err)) from None
    vehicle.table["profile"] = profile.source
    return profile


def _response(vehicle: _Reader, session_path: Path) -> BodyResponse | None:
    """[vehicle] response = "response.toml": the vehicle as a body in water, as the station
    is to plan for it (over a profile's own [response]), relative to the session file and
    kept resolved, as profile is; or a bundled body's by its name ("scamp")."""
    name = vehicle.get("response", str, None)
    if name is None:
        return None
    path = (session_path.parent / name).resolve()
    bundled = resources.files("station") / "bundled" / "vehicles" / f"{name}-response.toml"
    if not path.exists() and not Path(name).suffix and bundled.is_file():
        path = Path(str(bundled))  # a bundled body's, by its name: "scamp"
    try:
        response = BodyResponse.load(path)
    except BodyResponseError as err:
        raise vehicle._fail("response", str(err)) from None
    vehicle.table["response"] = str(path)
    return response


def _sim_prop_profile(sim: _Reader, session_path: Path) -> tuple[str, ...]:
    """[sim] prop_profile = "file": the embedded vehicle's props (scamp-sim --prop-profile),
    relative to the session file."""
    name = sim.get("prop_profile", str, None)
    if name is None:
        return ()
    path = (session_path.parent / name).resolve()
    if not path.is_file():
        raise sim._fail("prop_profile", f"no such file: {path}")
    sim.table["prop_profile"] = str(path)  # as for [vehicle] profile
    return ("--prop-profile", str(path))


def _sim_body(sim: _Reader, session_path: Path) -> tuple[str, ...]:
    """[sim] body = "scamp" (a body the vehicle bundles) or "file.toml" (relative to the
    session file): the embedded vehicle as a body in water (scamp-sim --body). A name is the
    vehicle's to know; a path (with a suffix or a folder) is checked here."""
    name = sim.get("body", str, None)
    if name is None:
        return ()
    if Path(name).suffix or "/" in name:
        path = (session_path.parent / name).resolve()
        if not path.is_file():
            raise sim._fail("body", f"no such file: {path}")
        name = str(path)
        sim.table["body"] = name  # as for prop_profile
    return ("--body", name)


MAX_BODY_FACTOR = 10.0  # [sim.body_change] factors: 0..this times the body file's
MAX_MISALIGN_DEG = 30.0  # ... and a prop's thrust line tilted at most this far


def _sim_body_change(sim: _Reader) -> tuple[str, ...]:
    """[sim.body_change]: the embedded body with coefficients changed from its file, as a
    campaign draws a body known only roughly (scamp-sim --body-change): `added_mass`,
    `drag` and `pendulum` factors, and `misalign_deg.N`, prop N's thrust line tilted."""
    if "body_change" not in sim.table:
        return ()
    change = sim.sub("body_change")
    if "body" not in sim.table:
        raise sim._fail("body_change", "changes a body: give sim.body too")
    args: list[str] = []
    for key in ("added_mass", "drag", "pendulum"):
        value = change.number(key)
        if value is None:
            continue
        if not 0 <= value <= MAX_BODY_FACTOR:
            raise change._fail(key, f"must be a factor 0..{MAX_BODY_FACTOR:g}, got {value!r}")
        args += ["--body-change", f"{key}={value!r}"]
    tilts = change.sub("misalign_deg")
    for prop in sorted(tilts.table):
        if prop not in {str(n) for n in range(1, N_PROPS + 1)}:
            raise tilts._fail(prop, f"props are numbered 1..{N_PROPS}")
        degrees = tilts.number(prop, required=True)
        assert degrees is not None
        if abs(degrees) > MAX_MISALIGN_DEG:
            raise tilts._fail(
                prop, f"must be -{MAX_MISALIGN_DEG:g}..{MAX_MISALIGN_DEG:g} deg, got {degrees!r}"
            )
        args += ["--body-change", f"misalign_deg.{prop}={degrees!r}"]
    tilts.done()
    change.done()
    return tuple(args)


def _link_key(link: _Reader, session_path: Path) -> tuple[str | None, int]:
    """[link] key = "FILE" (relative to the session file) and key_id: fly signed. The file
    is checked here (its mode and length), its key never kept: the tables keep the path."""
    from scamp_cli.keys import KeyFileError, read_key

    name = link.get("key", str, None)
    key_id = link.get("key_id", int, 1)
    if not 0 <= key_id <= 255:
        raise link._fail("key_id", f"must be 0..255, got {key_id!r}")
    if name is None:
        return None, key_id
    path = str((session_path.parent / name).resolve())
    try:
        read_key(path)
    except KeyFileError as err:
        raise link._fail("key", str(err)) from None
    link.table["key"] = path
    return path, key_id


def _sim_args(sim: _Reader) -> tuple[str, ...]:
    args = sim.get("args", list, [])
    keyed = {option: key for key, (option, _, _) in VEHICLE_OPTIONS.items()}
    keyed["--prop-profile"] = "prop_profile"
    keyed["--body"] = "body"
    keyed["--body-change"] = "body_change"
    for a in args:
        if not isinstance(a, str):
            raise sim._fail("args", f"must be a list of strings, got {a!r}")
        option = a.split("=", 1)[0]
        if option in STATION_SIM_OPTIONS:
            raise sim._fail("args", f"{option} is set by {STATION_SIM_OPTIONS[option]}")
        if option in keyed and keyed[option] in sim.table:
            raise sim._fail("args", f"{option} is set by sim.{keyed[option]} too")
    return tuple(args)


def _current(current: _Reader) -> tuple[float, float, float]:
    """[current] mm_s = [x, y, z] (world frame), or speed_mm_s and heading_deg (horizontal,
    heading from the world x axis towards y)."""
    speed = current.number("speed_mm_s")
    heading = current.number("heading_deg")
    if speed is None and heading is None:
        mm_s = current.numbers("mm_s", 3, (0, 0, 0))
        assert mm_s is not None
        return (float(mm_s[0]), float(mm_s[1]), float(mm_s[2]))
    if "mm_s" in current.table:
        raise current._fail("mm_s", "give mm_s or speed_mm_s and heading_deg, not both")
    if speed is None or heading is None or speed < 0:
        raise current._fail("speed_mm_s", "needs heading_deg too, and must be 0 or more")
    h = math.radians(heading)
    return (speed * math.cos(h), speed * math.sin(h), 0.0)


def whole_mm_s(current: tuple[float, float, float]) -> tuple[int, int, int]:
    """The current as SIM_CURRENT carries it: whole mm/s on each axis (the spec's 3 x i16)."""
    return (round(current[0]), round(current[1]), round(current[2]))


def _seed(sim: _Reader) -> int:
    seed = sim.get("seed", int, 0)
    if not 0 <= seed < 2**63:
        raise sim._fail("seed", f"must be 0 or more, got {seed!r}")
    return int(seed)


def _max_corrections(level1: _Reader) -> int:
    n = level1.get("max_corrections", int, _LEVEL1.max_corrections)
    if not 0 <= n <= 100:
        raise level1._fail("max_corrections", f"must be 0..100, got {n!r}")
    return int(n)


def _pose_samples(level1: _Reader) -> int | None:
    n = level1.get("pose_samples", (int, float, str), _LEVEL1.pose_samples or "auto")
    if n == "auto":
        return None
    if not isinstance(n, int) or not 1 <= n <= MAX_POSE_SAMPLES:
        raise level1._fail("pose_samples", f'must be "auto" or 1..{MAX_POSE_SAMPLES}, got {n!r}')
    return int(n)


def _kind_name(kind: type | tuple[type, ...]) -> str:
    names = {
        int: "an integer",
        float: "a number",
        str: "a string",
        bool: "true or false",
        list: "a list",
        dict: "a table",
    }
    kinds = kind if isinstance(kind, tuple) else (kind,)
    if set(kinds) == {int, float}:
        return "a number"
    return " or ".join(dict.fromkeys(names.get(k, k.__name__) for k in kinds))


def load(path: str | Path, overrides: Sequence[tuple[str, Any]] = ()) -> Session:
    """The session in `path`, with each (key, value) of `overrides` set first (--set)."""
    path = Path(path)
    try:
        text = path.read_text(encoding="utf-8")
    except OSError as err:
        raise SessionError(f"{path}: cannot read: {err.strerror}") from err
    except UnicodeDecodeError:
        raise SessionError(f"{path}: is not a text file (a session file is TOML)") from None
    return loads(text, path, overrides)


#: each session key's default, written once: in the dataclasses above
_SESSION = Session(name="", path=Path())
_LEVEL1 = Level1Settings()


def loads(text: str, path: Path, overrides: Sequence[tuple[str, Any]] = ()) -> Session:
    file = path.name
    try:
        data = tomllib.loads(text)
    except tomllib.TOMLDecodeError as err:
        raise SessionError(f"{file}: not valid TOML: {err}") from err
    for key, value in overrides:
        try:
            ov.apply(data, key, value)
        except ov.OverrideError as err:
            raise SessionError(f"{file}: {err}") from None
    top = _Reader(file, "", data)
    vehicle = top.sub("vehicle")
    sim = top.sub("sim")
    current = top.sub("current")
    level1 = top.sub("level1")
    level2 = top.sub("level2")
    lockstep = top.sub("lockstep")
    link = top.sub("link")
    key_file, key_id = _link_key(link, path)
    identify = vehicle.get("identify", bool, _SESSION.identify)
    session = Session(
        name=top.get("name", str, path.stem),
        path=path,
        description=top.get("description", str, ""),
        authority=top.get("authority", str, _SESSION.authority),
        baud=int(vehicle.value("baud", _SESSION.baud, positive=True)),
        stream_hz=vehicle.value("stream_hz", _SESSION.stream_hz, positive=True),
        status_ms=int(vehicle.value("status_ms", _SESSION.status_ms, positive=True)),
        pose_ms=int(vehicle.value("pose_ms", _SESSION.pose_ms, positive=True)),
        lag=vehicle.value("lag", _SESSION.lag),
        delay=vehicle.value("delay", _SESSION.delay),
        compensate=vehicle.get("compensate", bool, _SESSION.compensate),
        identify=identify,
        profile=_profile(vehicle, path, identify),
        response=_response(vehicle, path),
        current_asked_mm_s=_current(current),
        sim_time_scale=int(sim.value("time_scale", _SESSION.sim_time_scale, positive=True)),
        sim_args=(
            _vehicle_options(sim)
            + _sim_prop_profile(sim, path)
            + _sim_body(sim, path)
            + _sim_body_change(sim)
            + _sim_args(sim)
        ),
        key_file=key_file,
        key_id=key_id,
        seed=_seed(sim),
        plan_s=lockstep.value("plan_s", _SESSION.plan_s, positive=True, most=MAX_PLAN_S),
        maneuvers=tuple(
            _maneuver(file, i, t) for i, t in enumerate(top.get("maneuver", list, []), 1)
        ),
        faults=tuple(_fault(file, i, t) for i, t in enumerate(top.get("fault", list, []), 1)),
        checks=tuple(_check(file, i, t) for i, t in enumerate(top.get("check", list, []), 1)),
        tables=data,
        level1=Level1Settings(
            enabled=level1.get("enabled", bool, _LEVEL1.enabled),
            tolerance_mm=level1.value("tolerance_mm", _LEVEL1.tolerance_mm, positive=True),
            tolerance_deg=level1.value("tolerance_deg", _LEVEL1.tolerance_deg, positive=True),
            max_corrections=_max_corrections(level1),
            correction_tf=level1.value("correction_tf", _LEVEL1.correction_tf, positive=True),
            pose_samples=_pose_samples(level1),
        ),
        level2_fly=_level2_fly(level2),
    )
    for reader in (top, vehicle, sim, current, level1, level2, lockstep, link):
        reader.done()
    if not session.maneuvers:
        raise SessionError(f"{file}: maneuver: a session needs at least one [[maneuver]]")
    for key in ("lag", "delay"):
        value = getattr(session, key)
        if not 0 <= value <= MAX_PROP_SECONDS:  # NaN too
            raise SessionError(
                f"{file}: vehicle.{key}: must be 0..{MAX_PROP_SECONDS:g} s (the props as the "
                f"station models them), got {value!r}"
            )
    _check_link_budget(file, session)
    from ...planning.authority import Authority
    from ...planning.errors import PlanningError

    if session.authority != "props":
        try:
            Authority.parse(session.authority)
        except PlanningError as err:
            raise SessionError(f"{file}: authority: {err}") from None
    return session


LEVEL2_FLY = ("declared", "fastest")


def _level2_fly(level2: _Reader) -> str:
    fly = level2.get("fly", str, _SESSION.level2_fly)
    if fly not in LEVEL2_FLY:
        raise level2._fail("fly", f"must be {' or '.join(map(repr, LEVEL2_FLY))}, got {fly!r}")
    return str(fly)


def _table(file: str, where: str, t: object) -> _Reader:
    if not isinstance(t, dict):
        raise SessionError(f"{file}: {where}: must be a table")
    return _Reader(file, f"{where}.", t)


def _maneuver(file: str, i: int, t: object) -> Maneuver:
    r = _table(file, f"maneuver[{i}]", t)
    script = r.get("script", str, "general")
    if script not in SCRIPT_NAMES:
        raise r._fail("script", f"unknown script {script!r}; one of {', '.join(SCRIPT_NAMES)}")
    gamma = r.numbers("gamma", 6)
    target = r.numbers("target", 4)
    if (gamma is None) == (target is None):
        raise r._fail(
            "gamma",
            "give either gamma (6 numbers, relative) or target "
            "(x, y, z in m and yaw in degrees, world frame), not both or neither",
        )
    if target is not None and script != "general":
        raise r._fail("target", 'an absolute target goes with script = "general"')
    m = Maneuver(
        script=script,
        gamma=gamma,
        target=target,  # type: ignore[arg-type]
        tf=_tf(r),
        eps=r.number("eps", None, positive=True, most=1.0),
        m=r.number("M", None, positive=True),
        refine=r.get("refine", bool, True),
        legs=int(r.number("legs", 1, positive=True) or 1),
    )
    r.done()
    return m


def _tf(r: _Reader) -> float:
    tf = r.number("tf", 20.0, positive=True) or 20.0
    if not tf <= MAX_SESSION_S:  # also inf and nan
        raise r._fail("tf", f"must be at most {MAX_SESSION_S:g} s, got {tf!r}")
    return tf


def _fault(file: str, i: int, t: object) -> Fault:
    r = _table(file, f"fault[{i}]", t)
    kind = r.get("kind", str, required=True)
    try:
        fault_kind = FaultKind[kind.upper()]
    except KeyError:
        raise r._fail("kind", f"must be DEAD, STUCK, WEAK or RECOVER, got {kind!r}") from None
    props = _fault_props(r)
    at = r.number("at", required=True) or 0.0
    if not 0 <= at < MAX_SESSION_S:
        raise r._fail("at", f"must be 0..{MAX_SESSION_S:g} s after the first leg, got {at!r}")
    f = Fault(at=at, prop=props[0], kind=fault_kind, value=_fault_value(r, fault_kind),
              more=props[1:])  # fmt: skip
    r.done()
    return f


def _fault_value(r: _Reader, kind: FaultKind) -> int:
    """What the vehicle will take (docs/protocol.md's SIM_FAULT): WEAK a thrust of 0..100%, STUCK a
    speed that fits an i8; DEAD and RECOVER take none. A fault that the vehicle would refuse,
    or that would mean something else than it says, is refused here, before anything runs."""
    value = r.get("value", (int, float))
    if kind is FaultKind.WEAK:
        if value is None or not isinstance(value, int) or not 0 <= value <= 100:
            raise r._fail("value", f"WEAK needs the thrust left, 0..100 (%), got {value!r}")
    elif kind is FaultKind.STUCK:
        if value is None or not isinstance(value, int) or not -128 <= value <= 127:
            raise r._fail("value", f"STUCK needs the speed held, -128..127, got {value!r}")
    elif value not in (None, 0):
        raise r._fail("value", f"{kind.name} takes no value, got {value!r}")
    return int(value or 0)


def _fault_props(r: _Reader) -> tuple[int, ...]:
    """prop = N, or props = [N, ...]: the props that fail together."""
    if ("prop" in r.table) == ("props" in r.table):
        raise r._fail("prop", "give prop (one prop) or props (a list of them), not both or neither")
    if "prop" in r.table:
        raw: list[object] = [r.get("prop", int)]
    else:
        raw = r.get("props", list)
    props = tuple(raw)
    if not props or not all(isinstance(v, int) and not isinstance(v, bool) and 1 <= v <= 6
                            for v in props):  # fmt: skip
        raise r._fail("props" if "props" in r.table else "prop", f"must be 1..6, got {raw!r}")
    if len(set(props)) != len(props):
        raise r._fail("props", f"names a prop twice: {raw!r}")
    return props  # type: ignore[return-value]


def _check(file: str, i: int, t: object) -> Check:
    r = _table(file, f"check[{i}]", t)
    kind = r.get("kind", str, required=True)
    if kind not in CHECKS:
        raise r._fail("kind", f"unknown check {kind!r}; one of {', '.join(CHECKS)}")
    c = Check(
        kind=kind,
        max=r.number("max"),
        expected=r.number("expected"),
        tolerance=r.number("tolerance"),
        name=r.get("name", str, kind),
    )
    if CHECKS[kind].limit == "max" and c.max is None:
        raise r._fail("max", "is required for this check")
    if CHECKS[kind].limit == "expected" and c.expected is None:
        raise r._fail("expected", "is required for this check")
    r.done()
    return c
