"""Figures 3-8 of the paper regenerated, and the accuracy of scripts (a) and (b) against eps."""

from __future__ import annotations

import math
from collections.abc import Callable
from pathlib import Path
from typing import Any

import numpy as np

from . import se3
from .flow import exact_flow, trajectory
from .paper_scripts import park_a, park_b, script_a, script_b, yaw
from .script import MotionScript

GAMMA_LABELS = [f"$\\gamma_{i}$" for i in range(1, 7)]


def _pyplot() -> Any:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    return plt


def _times(script: MotionScript, n: int = 800) -> np.ndarray:
    return np.linspace(0.0, script.t_f, n)


#: line styles, one a direction: where two directions' controls coincide (A1 and A4 in
#: Example (b)), the later one's dashes show over the earlier one's wider line
STYLES = (
    ("-", 2.6),
    ("--", 1.6),
    (":", 2.0),
    ("-.", 1.4),
    ((0, (5, 1, 1, 1)), 1.2),
    ((0, (1, 1)), 1.2),
)


def _legend_outside(ax: Any) -> None:
    """The legend to the right of the axes, off the data."""
    ax.legend(loc="upper left", bbox_to_anchor=(1.01, 1.0), fontsize="small")


def _unit(name: str) -> str:
    """rad/s for a rotation (A1..A3), m/s for a translation (A4..A6), both for a mix."""
    rot = any(f"A{k}" in name for k in (1, 2, 3))
    trans = any(f"A{k}" in name for k in (4, 5, 6))
    return "rad/s" if rot and not trans else "m/s" if trans and not rot else "rad/s, m/s"


def plot_controls(script: MotionScript, ax) -> None:  # type: ignore[no-untyped-def]
    t = _times(script)
    u = script.controls(t)
    for j, name in enumerate(script.direction_names):
        style, width = STYLES[j % len(STYLES)]
        ax.plot(t, u[:, j], linestyle=style, linewidth=width,
                label=f"$\\epsilon u_{j + 1}$ along {name} ({_unit(name)})")  # fmt: skip
    ax.set_xlabel("time t (s)")
    ax.set_ylabel("control $\\epsilon u_i(t)$: body rate commanded")
    _legend_outside(ax)
    ax.grid(alpha=0.3)


def plot_gamma(script: MotionScript, ax) -> None:  # type: ignore[no-untyped-def]
    t = _times(script, 300)
    g = trajectory(script, t)
    colors = [f"C{i}" for i in range(6)]
    units = ("rad",) * 3 + ("m",) * 3
    for i in range(6):
        ax.plot(t, g[:, i], color=colors[i], label=f"{GAMMA_LABELS[i]} ({units[i]})")
        ax.axhline(script.gamma_f[i], color=colors[i], linestyle="--", linewidth=0.8)
    ax.set_xlabel("time t (s)")
    ax.set_ylabel("Wei-Norman coordinates $\\gamma_i(t)$ (dashed: the targets)")
    _legend_outside(ax)
    ax.grid(alpha=0.3)


def plot_script(script: MotionScript, path: str | Path) -> None:
    plt = _pyplot()
    fig, (a1, a2) = plt.subplots(2, 1, figsize=(8, 7), sharex=True)
    plot_controls(script, a1)
    plot_gamma(script, a2)
    a1.set_title(f"script {script.name}: controls, and gamma(t) against its targets (dashed)")
    fig.savefig(path, dpi=110, bbox_inches="tight")
    plt.close(fig)


PAPER_FIGURES: dict[int, tuple[str, Callable[[], MotionScript], str]] = {
    3: ("yaw maneuver: controls", lambda: yaw([0, 0, 0.2, 0, 0, 0], 22, 0.1, 10), "controls"),
    4: ("yaw maneuver: gamma(t)", lambda: yaw([0, 0, 0.2, 0, 0, 0], 22, 0.1, 10), "gamma"),
    5: (
        "park, Example (a) authority: controls",
        lambda: park_a([0, 0, 0, 0, 0.05, 0], 16, 0.05, 7),
        "controls",
    ),
    6: (
        "park, Example (a) authority: gamma(t)",
        lambda: park_a([0, 0, 0, 0, 0.05, 0], 16, 0.05, 7),
        "gamma",
    ),
    7: (
        "park, Example (b) authority: controls",
        lambda: park_b([0, 0, 0, 0, 0.05, 0], 16, 0.14, 3),
        "controls",
    ),
    8: (
        "park, Example (b) authority: gamma(t)",
        lambda: park_b([0, 0, 0, 0, 0.05, 0], 16, 0.14, 3),
        "gamma",
    ),
}


def paper_figures(folder: str | Path) -> list[Path]:
    """Figures 3-8 as PNG files in folder."""
    plt = _pyplot()
    out = Path(folder)
    out.mkdir(parents=True, exist_ok=True)
    paths = []
    for number, (title, build, kind) in PAPER_FIGURES.items():
        script = build()
        fig, ax = plt.subplots(figsize=(8, 4.5))
        (plot_controls if kind == "controls" else plot_gamma)(script, ax)
        ax.set_title(f"Figure {number}: {title}")
        path = out / f"figure{number}.png"
        fig.savefig(path, dpi=110, bbox_inches="tight")  # the legend beside the axes too
        plt.close(fig)
        paths.append(path)
    return paths


# accuracy against eps -----------------------------------------------------------------------

SHAPE_A = np.array([0.2, -0.2, 0.3, 0.5, 0.4, -0.3])  # gamma_f = eps * SHAPE_A
SHAPE_B = np.array([0.2, -0.2, 0.3, 0.5, 0.4, -0.3])  # gamma_f = eps^2 * SHAPE_B
EPSILONS = (0.02, 0.04, 0.08, 0.16, 0.32)
PERIOD = 2.0


def accuracy_table(epsilons: tuple[float, ...] = EPSILONS) -> dict[str, list[tuple[float, float]]]:
    """Terminal error of (a) with gamma_f = eps*shape and of (b) with eps^2*shape, with
    M = ceil(1/(pi eps)) periods of T = 2 s: the paper's O(eps^2) and O(eps^3)."""
    rows: dict[str, list[tuple[float, float]]] = {"a": [], "b": []}
    for eps in epsilons:
        m = math.ceil(1 / (math.pi * eps))
        sa = script_a((eps * SHAPE_A).tolist(), PERIOD * (m + 1.5), eps, m)
        sb = script_b((eps**2 * SHAPE_B).tolist(), PERIOD * (3 * (m + 1) + 0.5), eps, m)
        for key, s in (("a", sa), ("b", sb)):
            err = float(np.linalg.norm(se3.gamma(exact_flow(s)) - np.array(s.gamma_f)))
            rows[key].append((eps, err))
    return rows


def slope(rows: list[tuple[float, float]]) -> float:
    x = np.log([r[0] for r in rows])
    y = np.log([r[1] for r in rows])
    return float(np.polyfit(x, y, 1)[0])


def plot_accuracy(rows: dict[str, list[tuple[float, float]]], path: str | Path) -> None:
    plt = _pyplot()
    fig, ax = plt.subplots(figsize=(6.5, 5))
    for key, q in (("a", 2), ("b", 3)):
        e = np.array([r[0] for r in rows[key]])
        err = np.array([r[1] for r in rows[key]])
        ax.loglog(e, err, "o-", label=f"script ({key}): slope {slope(rows[key]):.2f}")
        ax.loglog(e, err[-1] * (e / e[-1]) ** q, ":", color="gray")
        ax.text(e[0], err[-1] * (e[0] / e[-1]) ** q, f"  eps^{q}", color="gray")
    ax.set_xlabel("eps")
    ax.set_ylabel("terminal error |gamma(t_f) - gamma_f|")
    ax.set_title("Accuracy of the paper's scripts against eps")
    ax.legend()
    ax.grid(alpha=0.3, which="both")
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)
