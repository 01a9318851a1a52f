"""A campaign's answers: `report/` with the plots a reader looks at before the numbers, and
`report.md`, which lists the worst runs, each with the one command that reruns it alone."""

from __future__ import annotations

import math
import re
import shlex
from pathlib import Path
from typing import Any

import numpy as np

from scamp_cli.json_documents import JsonValue

from ..session.spec.config import Session
from ..session.spec.overrides import assignment
from .metrics import Row
from .spec import Campaign, session_of

WORST = 10
BINS = 8

#: what a varied key is, for the plots' axes (a key not here is shown as it is written)
KEY_WORDS = {
    "sim.lag": "the vehicle's prop lag, sim.lag (s)",
    "sim.delay": "the vehicle's prop delay, sim.delay (s)",
    "vehicle.lag": "the lag the station believes, vehicle.lag (s)",
    "vehicle.delay": "the delay the station believes, vehicle.delay (s)",
    "current.speed_mm_s": "water current, current.speed_mm_s (mm/s)",
    "current.heading_deg": "current's heading, current.heading_deg (deg)",
    "sim.pose_noise_mm": "tracking noise, sim.pose_noise_mm (mm)",
    "sim.ber": "bit error rate, sim.ber",
}
#: each metric's unit, for its axis (its words are metrics.METRICS')
UNITS = {
    "position_error_mm": "mm",
    "attitude_error_deg": "deg",
    "net_yaw_deg": "deg",
}


def key_words(key: str) -> str:
    if key in KEY_WORDS:
        return KEY_WORDS[key]
    fault = re.fullmatch(r"fault\[(\d+)\]\.(at|props?)", key)
    if fault:
        what = "time after the first leg (s)" if fault.group(2) == "at" else "prop(s)"
        return f"fault {fault.group(1)}'s {what}, {key}"
    return key


def metric_words(metric: str) -> str:
    from .metrics import METRICS

    words = METRICS.get(metric, metric)
    return f"{words} ({UNITS[metric]})" if metric in UNITS else words


def _rows(table: Any) -> list[Row]:
    rows: list[Row] = table.to_pylist()
    return rows


def run_passed(row: Row) -> bool:
    """The run passed, as its campaign decides."""
    return row.get("passed") is True


def run_index(row: Row) -> int:
    """The run's index in its campaign."""
    index = row["index"]
    if not isinstance(index, int):
        raise TypeError(f"a run's index is {index!r}, not an integer")
    return index


def _float(value: JsonValue) -> float:
    """A numeric cell as a float for a plot (NaN where it is none)."""
    return float(value) if isinstance(value, int | float) else math.nan


def rerun_command(campaign: Campaign, row: Row) -> str:
    """The command that flies the row's run alone: the values the campaign drew for it, as
    drawn (the table keeps every number as a float and a list as JSON text, which a session
    key taking a whole number or a list refuses)."""
    parts = ["scamp-station", "run", campaign.base_name, "--seed", str(row["seed"])]
    index = row["index"]
    runs = campaign.runs
    drawn = dict(runs[index].values) if isinstance(index, int) and 0 <= index < len(runs) else {}
    for key in campaign.keys:
        parts += ["--set", assignment(key, drawn[key] if key in drawn else row[key])]
    return shlex.join(parts)


def _badness(row: Row) -> tuple[int, float]:
    err = row.get("position_error_mm")
    miss = err if isinstance(err, float) and math.isfinite(err) else math.inf
    return (0 if run_passed(row) else 1, miss)


def worst_runs(rows: list[Row], n: int = WORST) -> list[Row]:
    """The failed runs first, then the largest final position errors."""
    return sorted(rows, key=_badness, reverse=True)[:n]


def _numeric(rows: list[Row], key: str) -> bool:
    return all(isinstance(r.get(key), float) for r in rows)


def _safe(name: str) -> str:
    return re.sub(r"[^A-Za-z0-9_.-]+", "_", name).strip("_")


def _save(fig: Any, path: Path) -> None:
    """Each of the report's plots is written, and closed, here."""
    import matplotlib.pyplot as plt

    fig.tight_layout()
    fig.savefig(path, dpi=100)
    plt.close(fig)


def _pass_rate_plot(rows: list[Row], key: str, path: Path) -> None:
    """Runs passed (green) and failed (red) in each bin or value of `key`: a bar is never
    empty where there were runs, even when none of them passed."""
    import matplotlib.pyplot as plt

    fig, ax = plt.subplots(figsize=(6.5, 3.8))
    if _numeric(rows, key) and len({r[key] for r in rows}) > BINS:
        x = np.array([r[key] for r in rows])
        edges = np.linspace(x.min(), x.max(), BINS + 1)
        which = np.clip(np.digitize(x, edges) - 1, 0, BINS - 1)
        centres = (edges[:-1] + edges[1:]) / 2
        groups = [[rows[i] for i in np.flatnonzero(which == b)] for b in range(BINS)]
        width = 0.9 * (edges[1] - edges[0])
    else:
        values = sorted({str(r[key]) for r in rows})
        groups = [[r for r in rows if str(r[key]) == v] for v in values]
        centres = np.arange(len(values), dtype=float)
        width = 0.8
        ax.set_xticks(centres, values, rotation=30 if len(values) > 6 else 0)
    passed = np.array([sum(run_passed(r) for r in g) for g in groups], dtype=float)
    failed = np.array([len(g) for g in groups], dtype=float) - passed
    ax.bar(centres, passed, width=width, color="tab:green", label="passed")
    ax.bar(centres, failed, width=width, bottom=passed, color="tab:red", label="failed")
    for x, p, f in zip(centres, passed, failed, strict=True):
        if p + f:
            ax.annotate(f"{int(p)}/{int(p + f)}", (x, p + f), ha="center", va="bottom",
                        fontsize="small")  # fmt: skip
    ax.set_ylim(0, max(1.0, float((passed + failed).max())) * 1.18)
    ax.set_xlabel(key_words(key))
    ax.set_ylabel("runs")
    ax.legend(loc="upper left", bbox_to_anchor=(1.01, 1.0), fontsize="small")
    ax.set_title(f"runs passed against {key}")
    _save(fig, path)


def _error_plot(rows: list[Row], path: Path, rotation_only: bool = False) -> None:
    """Histograms of the final errors; the attitude's alone for a campaign of rotations only
    (its vehicle does not move, so no position is aimed for)."""
    import matplotlib.pyplot as plt

    keys = (("attitude_error_deg", "degrees"),) if rotation_only else (
        ("position_error_mm", "mm"), ("attitude_error_deg", "degrees"))  # fmt: skip
    fig, axes = plt.subplots(1, len(keys), figsize=(4.5 * len(keys), 3.6), squeeze=False)
    for ax, (key, unit) in zip(axes[0], keys, strict=True):
        x = np.array([r.get(key, math.nan) for r in rows], dtype=float)
        x = x[np.isfinite(x)]
        if len(x):
            ax.hist(x, bins=30, color="C1")
        ax.set_xlabel(f"final {key.split('_')[0]} error ({unit})")
        ax.set_ylabel("runs")
    fig.suptitle("final errors against the target, every run that reached its end")
    _save(fig, path)


def _metric_plot(
    rows: list[Row],
    key: str,
    metric: str,
    path: Path,
    goal: tuple[float, float, str] | None = None,
) -> None:
    """A metric against a varied key, a point a run, green where it passed; `goal`: the
    check the metric is judged by (expected, tolerance, its name), drawn as a line and a
    band."""
    import matplotlib.pyplot as plt

    fig, ax = plt.subplots(figsize=(7, 3.8))
    xs = [_float(r.get(key)) for r in rows]
    ys = [_float(r.get(metric)) for r in rows]
    if goal is not None:
        expected, tolerance, name = goal
        ax.axhspan(expected - tolerance, expected + tolerance, color="tab:green", alpha=0.12,
                   label=f"{name}: {expected:g} +- {tolerance:g}")  # fmt: skip
        ax.axhline(expected, color="tab:green", linewidth=1.0)
    ax.scatter(xs, ys, c=["C2" if run_passed(r) else "C3" for r in rows], s=16)
    ax.set_xlabel(key_words(key))
    ax.set_ylabel(metric_words(metric))
    if goal is not None:
        ax.legend(loc="upper left", bbox_to_anchor=(1.01, 1.0), fontsize="small")
    ax.set_title(f"{metric} against {key} (green: passed, red: failed)")
    _save(fig, path)


def _fault_map(rows: list[Row], at: str, prop: str, path: Path) -> None:
    """Level 2 at a glance: when the fault came (x) and which prop (y), passed or not."""
    import matplotlib.pyplot as plt

    fig, ax = plt.subplots(figsize=(7, 3.8))
    # props = [5, 6] (stored as text) or prop = 5: each a row of the map, in order
    labels = sorted({str(r[prop]) for r in rows}, key=lambda v: (len(v), v))
    height = {v: i for i, v in enumerate(labels)}
    for passed, colour, label in ((True, "C2", "passed"), (False, "C3", "failed")):
        pts = [(r[at], height[str(r[prop])]) for r in rows if r["passed"] == passed]
        if pts:
            xs, ys = zip(*pts, strict=True)
            ax.scatter(xs, ys, c=colour, s=14, label=label, alpha=0.7)
    ax.set_yticks(range(len(labels)), labels)
    ax.set_xlabel(f"{at}: fault time after the first leg starts (s)")
    ax.set_ylabel(f"{prop}: what fails")
    ax.legend(loc="upper left", bbox_to_anchor=(1.01, 1.0), fontsize="small")  # off the data
    ax.set_title("Level 2: fault time against prop")
    _save(fig, path)


#: the check kind each metric is judged by, where one is
METRIC_CHECKS = {"net_yaw_deg": "yaw_deg"}


def _goal(session: Session | None, metric: str) -> tuple[float, float, str] | None:
    """The base session's check of `metric` (as a campaign's first run has it): its
    expected value, tolerance and name."""
    kind = METRIC_CHECKS.get(metric)
    if session is None or kind is None:
        return None
    for check in session.checks:
        if check.kind == kind and check.expected is not None:
            return check.expected, check.tolerance or 0.0, check.name or kind
    return None


def _rotation_only(session: Session) -> bool:
    """Every maneuver a rotation, with no translation aimed for (the tank experiments)."""
    return all(
        m.target is None and m.gamma is not None and not any(m.gamma[3:]) for m in session.maneuvers
    )


def _counts(members: list[Row]) -> str:
    """'runs | feasible | passed' for a table row."""
    feasible = sum(m.get("verdict", "feasible") != "infeasible" for m in members)
    return f"{len(members)} | {feasible} | {sum(run_passed(m) for m in members)}"


def write_report(campaign: Campaign, out: Path, table: Any) -> Path:
    """report/ (plots) and report.md in `out`; returns report.md's path."""
    rows = _rows(table)
    folder = out / "report"
    folder.mkdir(exist_ok=True)
    plots: list[str] = []
    try:
        import matplotlib

        matplotlib.use("Agg")
        for key in campaign.keys:
            name = f"pass-rate-{_safe(key)}.png"
            _pass_rate_plot(rows, key, folder / name)
            plots.append(name)
        base = session_of(campaign, campaign.runs[0]) if campaign.runs else None
        for metric in campaign.plot:
            for key in campaign.keys:
                if _numeric(rows, key):
                    name = f"{_safe(metric)}-against-{_safe(key)}.png"
                    _metric_plot(rows, key, metric, folder / name, _goal(base, metric))
                    plots.append(name)
        _error_plot(rows, folder / "errors.png", base is not None and _rotation_only(base))
        plots.append("errors.png")
        ats = [k for k in campaign.keys if re.fullmatch(r"fault\[\d+\]\.at", k)]
        props = [k for k in campaign.keys if re.fullmatch(r"fault\[\d+\]\.props?", k)]
        if ats and props:
            _fault_map(rows, ats[0], props[0], folder / "fault-map.png")
            plots.append("fault-map.png")
    except ImportError:
        plots = []
    passed = sum(run_passed(r) for r in rows)
    feasible = [r for r in rows if r.get("verdict", "feasible") != "infeasible"]
    feasible_passed = sum(run_passed(r) for r in feasible)
    lines = [
        f"# Campaign {campaign.name}",
        "",
        campaign.description,
        "",
        f"Base session `{campaign.base_name}`, seed {campaign.seed}: **{passed} of "
        f"{len(rows)} runs passed** ({100 * passed / max(1, len(rows)):.1f}%). "
        f"{len(feasible)} were feasible, {len(rows) - len(feasible)} infeasible (physics "
        "forbade them: docs/station.md, 'Feasibility'); of the feasible ones "
        f"**{feasible_passed} passed** ({100 * feasible_passed / max(1, len(feasible)):.1f}%).",
        "",
        "A run passes when it flew to its end and "
        + (
            "these checks passed: " + ", ".join(f"`{name}`" for name in campaign.decide)
            if campaign.decide
            else "every check of the base session passed"
        )
        + ".",
        "",
    ]
    if not plots:
        lines += ["(No plots: matplotlib is not installed; `pip install '.[plot]'`.)", ""]
    for name in plots:
        lines += [f"![{name}](report/{name})", ""]
    lines += ["## Each varied key", ""]
    for key in campaign.keys:
        lines += [
            f"### {key}",
            "",
            "| value | runs | feasible | passed |",
            "|---|---|---|---|",
        ]
        if _numeric(rows, key) and len({r[key] for r in rows}) > BINS:
            x = np.array([r[key] for r in rows])
            edges = np.linspace(x.min(), x.max(), BINS + 1)
            which = np.clip(np.digitize(x, edges) - 1, 0, BINS - 1)
            for b in range(BINS):
                members = [rows[i] for i in np.flatnonzero(which == b)]
                lines.append(f"| {edges[b]:.4g} .. {edges[b + 1]:.4g} | {_counts(members)} |")
        else:
            for value in sorted({str(r[key]) for r in rows}):
                members = [r for r in rows if str(r[key]) == value]
                lines.append(f"| {value} | {_counts(members)} |")
        lines.append("")
    lines += ["## The worst runs", "", "Failed runs first, then the largest final position errors.",
              ""]  # fmt: skip
    for r in worst_runs(rows):
        err = r.get("position_error_mm")
        miss = f"{err:.3f} mm" if isinstance(err, float) and math.isfinite(err) else "no end pose"
        values = ", ".join(f"{k} = {r[k]!r}" for k in campaign.keys)
        failing = r.get("failed_checks") or ""
        lines += [
            f"- run {r['index']} ({'PASS' if run_passed(r) else 'FAIL'}, {miss}; {values})"
            + (f": {r['error']}" if r["error"] else "")
            + (f"; failed: {failing}" if failing else ""),
            f"  - rerun alone: `{rerun_command(campaign, r)}`",
            f"  - session folder: `{r['folder']}`" if r["folder"] else "  - no session folder",
        ]
    path = out / "report.md"
    path.write_text("\n".join(lines) + "\n")
    return path
