"""A campaign's answers: `report/` with the plots a reader looks at before the numbers, and
`report.md`, which lists the worst runs, each with the one command that reruns it alone."""

from __future__ import annotations

import math
import re
import shlex
from pathlib import Path
from typing import Any

import numpy as np

from ..session.overrides import assignment
from .spec import Campaign

WORST = 10
BINS = 8


def _rows(table: Any) -> list[dict[str, Any]]:
    rows: list[dict[str, Any]] = table.to_pylist()
    return rows


def rerun_command(campaign: Campaign, row: dict[str, Any]) -> str:
    parts = ["scamp-station", "run", campaign.base_name, "--seed", str(row["seed"])]
    for key in campaign.keys:
        parts += ["--set", assignment(key, row[key])]
    return shlex.join(parts)


def _badness(row: dict[str, Any]) -> tuple[int, float]:
    err = row.get("position_error_mm")
    miss = err if isinstance(err, float) and math.isfinite(err) else math.inf
    return (0 if row["passed"] else 1, miss)


def worst_runs(rows: list[dict[str, Any]], n: int = WORST) -> list[dict[str, Any]]:
    """The failed runs first, then the largest final position errors."""
    return sorted(rows, key=_badness, reverse=True)[:n]


def _numeric(rows: list[dict[str, Any]], key: str) -> bool:
    return all(isinstance(r.get(key), float) for r in rows)


def _safe(name: str) -> str:
    return re.sub(r"[^A-Za-z0-9_.-]+", "_", name).strip("_")


def _pass_rate_plot(rows: list[dict[str, Any]], key: str, path: Path) -> None:
    import matplotlib.pyplot as plt

    fig, ax = plt.subplots(figsize=(6, 3.6))
    if _numeric(rows, key) and len({r[key] for r in rows}) > BINS:
        x = np.array([r[key] for r in rows])
        edges = np.linspace(x.min(), x.max(), BINS + 1)
        which = np.clip(np.digitize(x, edges) - 1, 0, BINS - 1)
        centres = (edges[:-1] + edges[1:]) / 2
        rates = [np.mean([rows[i]["passed"] for i in np.flatnonzero(which == b)] or [np.nan])
                 for b in range(BINS)]  # fmt: skip
        counts = [int(np.sum(which == b)) for b in range(BINS)]
        ax.bar(centres, rates, width=0.9 * (edges[1] - edges[0]), color="C0")
        labels = [f"{c}" for c in counts]
    else:
        values = sorted({str(r[key]) for r in rows})
        rates = [np.mean([r["passed"] for r in rows if str(r[key]) == v]) for v in values]
        counts = [sum(str(r[key]) == v for r in rows) for v in values]
        centres = np.arange(len(values), dtype=float)
        ax.bar(centres, rates, color="C0")
        ax.set_xticks(centres, values, rotation=30 if len(values) > 6 else 0)
        labels = [f"{c}" for c in counts]
    for x, rate, label in zip(centres, rates, labels, strict=True):
        if not math.isnan(rate):
            ax.annotate(f"n={label}", (x, rate), ha="center", va="bottom", fontsize="small")
    ax.set_ylim(0, 1.15)
    ax.set_xlabel(key)
    ax.set_ylabel("share of runs that passed")
    ax.set_title(f"pass rate against {key}")
    fig.tight_layout()
    fig.savefig(path, dpi=100)
    plt.close(fig)


def _error_plot(rows: list[dict[str, Any]], path: Path) -> None:
    import matplotlib.pyplot as plt

    fig, axes = plt.subplots(1, 2, figsize=(9, 3.6))
    for ax, key, unit in zip(
        axes, ("position_error_mm", "attitude_error_deg"), ("mm", "degrees"), strict=True
    ):
        x = np.array([r.get(key, math.nan) for r in rows], dtype=float)
        x = x[np.isfinite(x)]
        if len(x):
            ax.hist(x, bins=30, color="C1")
        ax.set_xlabel(f"final {key.split('_')[0]} error ({unit})")
        ax.set_ylabel("runs")
    fig.suptitle("final errors against the target, every run that reached its end")
    fig.tight_layout()
    fig.savefig(path, dpi=100)
    plt.close(fig)


def _metric_plot(rows: list[dict[str, Any]], key: str, metric: str, path: Path) -> None:
    """A metric against a varied key, a point a run (coloured by another grid key, if any)."""
    import matplotlib.pyplot as plt

    fig, ax = plt.subplots(figsize=(6, 3.6))
    xs = [r[key] for r in rows]
    ys = [r.get(metric, math.nan) for r in rows]
    ax.scatter(xs, ys, c=["C2" if r["passed"] else "C3" for r in rows], s=16)
    ax.set_xlabel(key)
    ax.set_ylabel(metric)
    ax.set_title(f"{metric} against {key} (green: passed, red: failed)")
    fig.tight_layout()
    fig.savefig(path, dpi=100)
    plt.close(fig)


def _fault_map(rows: list[dict[str, Any]], at: str, prop: str, path: Path) -> None:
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
    fig.tight_layout()
    fig.savefig(path, dpi=100)
    plt.close(fig)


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
        for metric in campaign.plot:
            for key in campaign.keys:
                if _numeric(rows, key):
                    name = f"{_safe(metric)}-against-{_safe(key)}.png"
                    _metric_plot(rows, key, metric, folder / name)
                    plots.append(name)
        _error_plot(rows, folder / "errors.png")
        plots.append("errors.png")
        ats = [k for k in campaign.keys if re.fullmatch(r"fault\[\d+\]\.at", k)]
        props = [k for k in campaign.keys if re.fullmatch(r"fault\[\d+\]\.props?", k)]
        if ats and props:
            _fault_map(rows, ats[0], props[0], folder / "fault-map.png")
            plots.append("fault-map.png")
    except ImportError:
        plots = []
    passed = sum(r["passed"] for r in rows)
    lines = [
        f"# Campaign {campaign.name}",
        "",
        campaign.description,
        "",
        f"Base session `{campaign.base_name}`, seed {campaign.seed}: **{passed} of "
        f"{len(rows)} runs passed** ({100 * passed / max(1, len(rows)):.1f}%).",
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
        lines += [f"### {key}", "", "| value | runs | passed |", "|---|---|---|"]
        if _numeric(rows, key) and len({r[key] for r in rows}) > BINS:
            x = np.array([r[key] for r in rows])
            edges = np.linspace(x.min(), x.max(), BINS + 1)
            which = np.clip(np.digitize(x, edges) - 1, 0, BINS - 1)
            for b in range(BINS):
                members = [rows[i] for i in np.flatnonzero(which == b)]
                share = sum(m["passed"] for m in members)
                lines.append(f"| {edges[b]:.4g} .. {edges[b + 1]:.4g} | {len(members)} | {share} |")
        else:
            for value in sorted({str(r[key]) for r in rows}):
                members = [r for r in rows if str(r[key]) == value]
                share = sum(m["passed"] for m in members)
                lines.append(f"| {value} | {len(members)} | {share} |")
        lines.append("")
    lines += ["## The worst runs", "", "Failed runs first, then the largest final position errors.",
              ""]  # fmt: skip
    for r in worst_runs(rows):
        err = r.get("position_error_mm")
        miss = f"{err:.3f} mm" if isinstance(err, float) and math.isfinite(err) else "no end pose"
        values = ", ".join(f"{k} = {r[k]!r}" for k in campaign.keys)
        failing = r.get("failed_checks") or ""
        lines += [
            f"- run {r['index']} ({'PASS' if r['passed'] else 'FAIL'}, {miss}; {values})"
            + (f": {r['error']}" if r["error"] else "")
            + (f"; failed: {failing}" if failing else ""),
            f"  - rerun alone: `{rerun_command(campaign, r)}`",
            f"  - session folder: `{r['folder']}`" if r["folder"] else "  - no session folder",
        ]
    path = out / "report.md"
    path.write_text("\n".join(lines) + "\n")
    return path
