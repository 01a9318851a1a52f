"""`scamp-station plan`: a script's parameters, its 8-bit command range and its exact end point."""

from __future__ import annotations

import argparse
import csv
import json
import math
import sys
from typing import cast

import numpy as np

from scamp_cli import number, output_file, whole_number

from ..planning.errors import PlanningError
from ..planning.planner import SCRIPT_NAMES, Plan, plan

EPS = number(0, 1, above=True)
TF_S = number(0, 3600, above=True)


def add_arguments(p: argparse.ArgumentParser) -> None:
    p.add_argument(
        "script",
        choices=SCRIPT_NAMES,
        help="a (eq. 9), b (10), yaw (11), "
        "experiment (12), park-a, park-b, or general (any authority)",
    )
    p.add_argument(
        "--gamma",
        type=_gamma,
        help="target Wei-Norman coordinates g1..g6, comma separated (default: the paper's example)",
    )
    p.add_argument("--eps", type=EPS, help="the small parameter eps (above 0, at most 1)")
    p.add_argument("--tf", type=TF_S, help="maneuver time t_f in seconds (up to an hour)")
    p.add_argument(
        "--M", type=number(0, 10_000, above=True), dest="m",
        help="number of periods (>= 1/(pi eps))",
    )  # fmt: skip
    p.add_argument("--authority", help="for general: A1,A2,A4 or B1=A1+A2,B2=A2+A5 or a/b/c")
    p.add_argument(
        "--refine",
        action="store_true",
        help="Newton-refine the script on the exact flow (error below 1e-9)",
    )
    p.add_argument(
        "--stretch",
        action="store_true",
        help="lengthen t_f as needed so that no prop command saturates",
    )
    p.add_argument(
        "--ignore-limits",
        action="store_true",
        help="report a saturating script instead of refusing it",
    )
    p.add_argument(
        "--legs",
        type=whole_number(1, 100),
        default=1,
        metavar="N",
        help="go through N-1 intermediate target points on the geodesic to gamma: "
        "N equal legs, each the same script over t_f/N",
    )
    p.add_argument(
        "--rate",
        type=number(0, 1000, above=True),
        default=50.0,
        help="command stream rate for --samples and the quantization error (Hz)",
    )
    p.add_argument(
        "--samples",
        metavar="FILE",
        type=output_file,
        help="write the controls eps*u_i as CSV "
        "(t,u1..u6: body velocities in rad/s and m/s) sampled at --rate",
    )
    p.add_argument(
        "--plot", metavar="PNG", type=output_file, help="plot controls and gamma(t) against targets"
    )
    p.add_argument("--json", action="store_true", help="print one JSON object")


def _gamma(text: str) -> tuple[float, ...]:
    try:
        values = tuple(float(v) for v in text.split(","))
    except ValueError:
        raise argparse.ArgumentTypeError(f"gamma must be 6 numbers, got {text!r}") from None
    if not all(math.isfinite(v) for v in values):
        raise argparse.ArgumentTypeError(f"gamma must be 6 finite numbers, got {text!r}")
    if len(values) != 6:
        raise argparse.ArgumentTypeError(f"gamma must be 6 numbers, got {len(values)}")
    return values


def as_dict(p: Plan, rate: float) -> dict[str, object]:
    s = p.script
    return {
        "script": s.name,
        "authority": list(p.authority.names),
        "controllability": p.controllability.kind,
        "T": s.params.get("T"),
        "omega": s.omega,
        "M": s.params.get("M"),
        "eps": s.params.get("eps"),
        "t_f": s.t_f,
        "segment_times": {k: v for k, v in s.params.items() if k[0] in "ts" and k[1:].isdigit()},
        "amplitudes": {k: float(v) for k, v in s.amplitudes.items()},
        "legs": p.legs,
        "gamma_target": list(p.gamma_total or s.gamma_f),
        "gamma_final": [float(v) for v in p.gamma_final],
        "error": p.error,
        "newton_steps": p.newton_steps,
        "commands": {
            "min": p.commands.low,
            "max": p.commands.high,
            "fits": p.commands.fits,
            "peak_prop": p.commands.prop,
        },
        "quantization_error": {"rate_hz": rate, "error": p.quantization_error(rate)},
        "notes": p.notes,
    }


def print_text(d: dict[str, object]) -> None:
    print(
        f"script {d['script']}  authority {{{', '.join(d['authority'])}}}  "  # type: ignore[arg-type]
        f"({d['controllability']})"
    )
    print(
        f"T = {d['T']:.6g} s  omega = {d['omega']:.6g} rad/s  M = {d['M']:g}  eps = {d['eps']}  "
        f"t_f = {d['t_f']:.6g} s"
    )
    times = cast("dict[str, float] | None", d["segment_times"])
    if times:
        print("segments: " + "  ".join(f"{k} = {v:.4g}" for k, v in times.items()))
    amps = cast("dict[str, float]", d["amplitudes"])
    print("amplitudes: " + "  ".join(f"{k} = {v:+.6g}" for k, v in amps.items()))
    c = cast("dict[str, float]", d["commands"])
    print(
        f"8-bit commands: {c['min']:.1f} .. {c['max']:.1f} ({'fits' if c['fits'] else 'SATURATES'})"
    )
    g = ", ".join(f"{v:+.6g}" for v in cast("list[float]", d["gamma_final"]))
    print(f"gamma(t_f), exact flow: ({g})")
    print(
        f"terminal error |gamma(t_f) - gamma_f| = {d['error']:.3e}"
        + (f" after {d['newton_steps']} Newton steps" if d["newton_steps"] is not None else "")
    )
    q = cast("dict[str, float]", d["quantization_error"])
    print(f"8-bit quantization at {q['rate_hz']:g} Hz moves the end point by {q['error']:.3e}")
    for note in cast("list[str]", d["notes"]):
        print(f"note: {note}")


def write_samples(path: str, p: Plan, rate: float) -> str:
    """The script's controls sampled at `rate` as CSV; returns what was written, in words."""
    n = max(1, round(p.script.t_f * rate))
    t = np.arange(n + 1) / rate
    twist = p.script.twist(t)
    with open(path, "w", newline="") as f:
        w = csv.writer(f)
        w.writerow(["t", "u1", "u2", "u3", "u4", "u5", "u6"])
        for ti, row in zip(t, twist, strict=True):
            w.writerow([f"{ti:.6f}", *(f"{v:.9g}" for v in row)])
    return (
        f"wrote {n + 1} samples of t, u1..u6 (the controls, before the prop mixing) at "
        f"{rate:g} Hz, t = 0 .. {t[-1]:g} s, to {path}"
    )


def run(args: argparse.Namespace) -> int:
    try:
        p = plan(
            args.script,
            args.gamma,
            args.tf,
            args.eps,
            args.m,
            args.authority,
            refined=args.refine,
            stretch=args.stretch,
            ignore_limits=args.ignore_limits,
            legs=args.legs,
        )
        d = as_dict(p, args.rate)
        wrote = write_samples(args.samples, p, args.rate) if args.samples else None
        if args.plot:
            from ..planning.figures import plot_script

            plot_script(p.script, args.plot)
    except PlanningError as err:
        print(f"scamp-station plan: {err}", file=sys.stderr)
        return 2
    except OSError as err:
        print(f"scamp-station plan: cannot write {err.filename}: {err.strerror}", file=sys.stderr)
        return 2
    if args.json:
        print(json.dumps(d))
    else:
        print_text(d)
    if wrote is not None:  # on stderr: --json keeps stdout a JSON document
        print(wrote, file=sys.stderr)
    return 0
