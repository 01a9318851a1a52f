"""Campaign files (TOML): a base session, the session keys to vary, how many runs.

    base = "park"              # a bundled session, or a path (relative to this file)
    seed = 2026                # every draw, and each run's vehicle seed, come from it
    runs = 100                 # runs per cell of the grid (all of them, without a grid)

    [[param]]                  # a grid: every value, each a cell
    key = "vehicle.lag"
    values = [0.0, 0.3, 0.6]

    [[param]]                  # a draw, afresh for each run
    key = "fault[1].at"
    uniform = [0.0, 16.0]      # also normal = [mean, sd], loguniform = [lo, hi],
                               # choice = [...], and round = true for whole numbers

    [[param]]                  # keys drawn together: one choice sets them all
    keys = ["fault[1].kind", "fault[1].value"]
    choice = [["DEAD", 0], ["STUCK", 4]]

    plot = ["net_yaw_deg"]     # metrics drawn against each varied key in the report
    decide = ["net yaw"]       # the checks (by name, or kind) that decide whether a run
                               # passed; by default all of the base session's

Run i (0, 1, ...) draws from numpy's generator seeded with (seed, i) and flies with the
vehicle seed drawn there too, so any run can be repeated alone. Every run's session is read
(the base with its values set) before anything runs: a bad key, value or distribution is
one line naming it.
"""

from __future__ import annotations

import itertools
import math
import tomllib
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from protocol import ScampError

from ..session.spec.bundled_files import resolve
from ..session.spec.config import Session, SessionError, load
from ..session.spec.overrides import OverrideError, split_key

DRAWS = ("uniform", "normal", "loguniform", "choice")


class CampaignError(ScampError, ValueError):
    """A campaign file that cannot be run as written."""


@dataclass(frozen=True)
class Param:
    key: str
    values: tuple[Any, ...] | None = None  # a grid
    draw: str | None = None  # or a draw: one of DRAWS
    args: tuple[Any, ...] = ()
    whole: bool = False  # round a drawn number to an integer
    also: tuple[str, ...] = ()  # keys a choice sets together with `key` (each choice a list)

    @property
    def keys(self) -> tuple[str, ...]:
        return (self.key, *self.also)

    def pairs(self, value: Any) -> list[tuple[str, Any]]:
        """(key, value) for each key the param sets: a joint choice, one per key."""
        if not self.also:
            return [(self.key, value)]
        return list(zip(self.keys, value, strict=True))

    def sample(self, rng: np.random.Generator) -> Any:
        assert self.draw is not None
        if self.draw == "choice":
            value: Any = self.args[int(rng.integers(len(self.args)))]
        elif self.draw == "uniform":
            value = float(rng.uniform(*self.args))
        elif self.draw == "normal":
            value = float(rng.normal(*self.args))
        else:
            lo, hi = self.args
            value = float(math.exp(rng.uniform(math.log(lo), math.log(hi))))
        return round(value) if self.whole and isinstance(value, float) else value


@dataclass(frozen=True)
class Run:
    index: int
    seed: int  # the vehicle's
    values: tuple[tuple[str, Any], ...]  # (key, value) set on the base session


@dataclass(frozen=True)
class Campaign:
    name: str
    path: Path
    base: Path
    base_name: str  # as the file names it: what a rerun command says
    seed: int
    runs_per_cell: int
    params: tuple[Param, ...]
    metrics: tuple[str, ...] = ()
    description: str = ""
    plot: tuple[str, ...] = ()  # metrics drawn against each varied key in the report
    decide: tuple[str, ...] = ()  # the checks that decide a run's pass (empty: all)
    _runs: tuple[Run, ...] = field(default=(), repr=False)

    @property
    def runs(self) -> tuple[Run, ...]:
        return self._runs

    @property
    def keys(self) -> tuple[str, ...]:
        return tuple(k for p in self.params for k in p.keys)

    def first(self, n: int) -> Campaign:
        """The same campaign, its first n runs only."""
        from dataclasses import replace

        return replace(self, _runs=self._runs[:n])


def _fail(file: str, where: str, problem: str) -> CampaignError:
    return CampaignError(f"{file}: {where}: {problem}")


def _param(file: str, i: int, table: object) -> Param:
    where = f"param[{i}]"
    if not isinstance(table, dict):
        raise _fail(file, where, "must be a table")
    unknown = sorted(set(table) - {"key", "keys", "values", "round", *DRAWS})
    if unknown:
        raise _fail(file, f"{where}.{unknown[0]}", "is not a key this table knows")
    if "keys" in table:
        return _joint_param(file, where, table)
    key = table.get("key")
    if not isinstance(key, str):
        raise _fail(file, f"{where}.key", "is required: the session key to vary")
    _check_key(file, f"{where}.key", key)
    given = [d for d in ("values", *DRAWS) if d in table]
    if len(given) != 1:
        raise _fail(
            file, where, f"give one of values (a grid) or {', '.join(DRAWS)} (a draw), not "
            f"{' and '.join(given) or 'none'}"
        )  # fmt: skip
    whole = table.get("round", False)
    if not isinstance(whole, bool):
        raise _fail(file, f"{where}.round", "must be true or false")
    kind = given[0]
    spec = table[kind]
    if not isinstance(spec, list) or not spec:
        raise _fail(file, f"{where}.{kind}", "must be a non-empty list")
    if kind == "values":
        return Param(key, values=tuple(spec), whole=whole)
    if kind == "choice":
        return Param(key, draw=kind, args=tuple(spec), whole=whole)
    if len(spec) != 2 or not all(isinstance(v, (int, float)) and not isinstance(v, bool)
                                 for v in spec):  # fmt: skip
        raise _fail(file, f"{where}.{kind}", f"must be two numbers, got {spec!r}")
    a, b = (float(v) for v in spec)
    if kind in ("uniform", "loguniform") and not a < b:
        raise _fail(file, f"{where}.{kind}", f"needs lo < hi, got {spec!r}")
    if kind == "loguniform" and a <= 0:
        raise _fail(file, f"{where}.{kind}", f"needs 0 < lo, got {spec!r}")
    if kind == "normal" and b < 0:
        raise _fail(file, f"{where}.{kind}", f"needs sd >= 0, got {spec!r}")
    return Param(key, draw=kind, args=(a, b), whole=whole)


def _check_key(file: str, where: str, key: str) -> None:
    try:
        split_key(key)
    except OverrideError as err:
        raise _fail(file, where, str(err).removeprefix("--set ")) from None


def _joint_param(file: str, where: str, table: dict[str, Any]) -> Param:
    """keys = [K1, K2, ...] with choice = [[V1, V2, ...], ...]: keys whose values go
    together (a fault's kind and the value it takes), drawn as one choice."""
    keys = table["keys"]
    if "key" in table:
        raise _fail(file, where, "give key (one) or keys (drawn together), not both")
    if not isinstance(keys, list) or len(keys) < 2 or not all(isinstance(k, str) for k in keys):
        raise _fail(file, f"{where}.keys", "must be a list of two or more session keys")
    for n, key in enumerate(keys, 1):
        _check_key(file, f"{where}.keys[{n}]", key)
    if set(table) - {"keys", "choice"}:
        raise _fail(file, where, "keys drawn together take a choice, and nothing else")
    choice = table.get("choice")
    if not isinstance(choice, list) or not choice:
        raise _fail(file, f"{where}.choice", "must be a non-empty list")
    for n, option in enumerate(choice, 1):
        if not isinstance(option, list) or len(option) != len(keys):
            raise _fail(
                file, f"{where}.choice[{n}]", f"must be a list of {len(keys)} values, one a key"
            )
    return Param(keys[0], draw="choice", args=tuple(tuple(o) for o in choice), also=tuple(keys[1:]))


def expand(campaign: Campaign) -> tuple[Run, ...]:
    """Every run: the grid's cells in order, runs_per_cell each, the draws of run i from
    the generator seeded with (campaign seed, i)."""
    grid = [p for p in campaign.params if p.values is not None]
    cells = list(itertools.product(*(p.values or () for p in grid))) if grid else [()]
    runs: list[Run] = []
    for cell in cells:
        for _ in range(campaign.runs_per_cell):
            index = len(runs)
            rng = np.random.default_rng([campaign.seed, index])
            vehicle_seed = int(rng.integers(2**31))
            chosen = dict(zip((p.key for p in grid), cell, strict=True))
            values = []
            for p in campaign.params:
                value = chosen[p.key] if p.values is not None else p.sample(rng)
                values += p.pairs(value)
            runs.append(Run(index, vehicle_seed, tuple(values)))
    return tuple(runs)


def session_of(campaign: Campaign, run: Run) -> Session:
    return load(campaign.base, run.values)


def load_campaign(path: str | Path) -> Campaign:
    path = Path(path)
    file = path.name
    try:
        data = tomllib.loads(path.read_text(encoding="utf-8"))
    except OSError as err:
        raise CampaignError(f"{path}: cannot read: {err.strerror}") from err
    except UnicodeDecodeError:
        raise CampaignError(f"{path}: is not a text file (a campaign file is TOML)") from None
    except tomllib.TOMLDecodeError as err:
        raise CampaignError(f"{file}: not valid TOML: {err}") from err
    known = {"name", "description", "base", "seed", "runs", "param", "metrics", "plot", "decide"}
    unknown = sorted(set(data) - known)
    if unknown:
        raise _fail(file, unknown[0], "is not a key a campaign file knows")
    base_name = data.get("base")
    if not isinstance(base_name, str):
        raise _fail(file, "base", "is required: a bundled session's name, or a session file")
    local = path.parent / base_name
    try:
        base = local if local.is_file() else resolve(base_name)
    except SessionError as err:
        raise _fail(file, "base", str(err)) from None
    seed, runs = data.get("seed", 0), data.get("runs", 1)
    for key, value in (("seed", seed), ("runs", runs)):
        if isinstance(value, bool) or not isinstance(value, int) or value < (key == "runs"):
            raise _fail(file, key, f"must be a whole number of {int(key == 'runs')} or more")
    params = data.get("param", [])
    if not isinstance(params, list):
        raise _fail(file, "param", "must be [[param]] tables")
    metrics = data.get("metrics", [])
    plot = data.get("plot", [])
    decide = data.get("decide", [])
    for key, names in (("metrics", metrics), ("plot", plot), ("decide", decide)):
        if not isinstance(names, list) or not all(isinstance(m, str) for m in names):
            what = "check names" if key == "decide" else "metric names"
            raise _fail(file, key, f"must be a list of {what}")
    campaign = Campaign(
        name=str(data.get("name", path.stem)),
        path=path,
        base=base,
        base_name=base_name if not local.is_file() else str(local),
        seed=seed,
        runs_per_cell=runs,
        params=tuple(_param(file, i, t) for i, t in enumerate(params, 1)),
        metrics=tuple(metrics),
        description=str(data.get("description", "")),
        plot=tuple(plot),
        decide=tuple(decide),
    )
    keys = campaign.keys
    if len(set(keys)) != len(keys):
        dup = next(k for k in keys if keys.count(k) > 1)
        raise _fail(file, "param", f"{dup} is varied twice")
    from .metrics import METRICS

    for key, names in (("metrics", campaign.metrics), ("plot", campaign.plot)):
        for m in names:
            if m not in METRICS and not m.startswith("check."):
                raise _fail(file, key, f"unknown metric {m!r}; one of {', '.join(METRICS)}")
    checks = load(base).checks
    named = {c.name for c in checks} | {c.kind for c in checks}
    for name in campaign.decide:
        if name not in named:
            raise _fail(file, "decide", f"{name!r} is not a check of {base_name} (its checks: "
                        f"{', '.join(repr(c.name) for c in checks) or 'none'})")  # fmt: skip
    all_runs = expand(campaign)
    for run in all_runs:  # every session it will fly, read now: a bad value is named first
        try:
            session_of(campaign, run)
        except SessionError as err:
            values = ", ".join(f"{k} = {v!r}" for k, v in run.values)
            raise CampaignError(f"{file}: run {run.index} ({values}): {err}") from None
    object.__setattr__(campaign, "_runs", all_runs)
    return campaign
