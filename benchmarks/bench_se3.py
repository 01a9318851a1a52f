"""The SE(3) exponential of a stack of twists (the bracket cycles' exact flow takes 15,360 at
once, 120 times before a hand flight): `se3.exp`, written entry by entry, against the way it
was written before (Rodrigues with stacked 3x3 products), in the same run; and the bracket
cycles' tables (`CycleBook.prepare`), which are mostly that.

    python3 benchmarks/bench_se3.py [--rounds N]
"""

from __future__ import annotations

import argparse
import statistics
import sys
import time
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parent.parent))

import numpy as np
from scipy.linalg import expm

from benchmarks.machine import describe
from protocol.vehicle import Calibration
from station.hand.flight import CycleBook
from station.planning import se3


def exp_before(xi: np.ndarray) -> np.ndarray:
    """se3.exp as it was: Rodrigues and the V matrix through stacked 3x3 products."""
    w, v = xi[..., :3], xi[..., 3:]
    th2 = np.sum(w * w, axis=-1)
    small = th2 < 1e-8
    safe = np.where(small, 1.0, np.sqrt(th2))
    a = np.where(small, 1.0 - th2 / 6.0, np.sin(safe) / safe)
    b = np.where(small, 0.5 - th2 / 24.0, (1.0 - np.cos(safe)) / safe**2)
    c = np.where(small, 1.0 / 6.0 - th2 / 120.0, (safe - np.sin(safe)) / safe**3)
    k = np.zeros((*w.shape[:-1], 3, 3))
    k[..., 0, 1], k[..., 0, 2] = -w[..., 2], w[..., 1]
    k[..., 1, 0], k[..., 1, 2] = w[..., 2], -w[..., 0]
    k[..., 2, 0], k[..., 2, 1] = -w[..., 1], w[..., 0]
    k2 = k @ k
    eye = np.eye(3)
    out = np.zeros((*xi.shape[:-1], 4, 4))
    out[..., :3, :3] = eye + a[..., None, None] * k + b[..., None, None] * k2
    vmat = eye + b[..., None, None] * k + c[..., None, None] * k2
    out[..., :3, 3] = np.einsum("...ij,...j->...i", vmat, v)
    out[..., 3, 3] = 1.0
    return out


def best_of(rounds: int, work) -> float:
    times = []
    for _ in range(rounds):
        t = time.perf_counter()
        work()
        times.append(time.perf_counter() - t)
    return statistics.median(times)


def worst_error(exp, xi: np.ndarray) -> float:
    got = exp(xi)
    return max(float(np.abs(got[i] - expm(se3.hat(xi[i]))).max()) for i in range(len(xi)))


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--rounds", type=int, default=20, help="timed rounds of each")
    args = ap.parse_args()
    rng = np.random.default_rng(0)
    stack = rng.normal(size=(32, 480, 6)) * 0.05  # the size of one cycle table's flow
    before = best_of(args.rounds, lambda: exp_before(stack))
    now = best_of(args.rounds, lambda: se3.exp(stack))
    # small rotations, where a closed form loses digits: 200 twists, |w| from 1e-7 to 0.03
    small = rng.normal(size=(200, 6))
    small[:, :3] *= (np.geomspace(1e-7, 3e-2, 200) / np.linalg.norm(small[:, :3], axis=1))[:, None]
    print(f"machine: {describe()}")
    print(f"exp of 15,360 twists: before {1e3 * before:.2f} ms, now {1e3 * now:.2f} ms "
          f"(x{before / now:.1f})")  # fmt: skip
    errs = worst_error(exp_before, small), worst_error(se3.exp, small)
    print(
        f"worst error against scipy's expm, |w| 1e-7..0.03: before {errs[0]:.1e}, now {errs[1]:.1e}"
    )
    book = CycleBook(Calibration(), 4.0, 0.3)
    t = time.perf_counter()
    book.prepare()
    print(f"CycleBook.prepare (the six single-pair losses): {time.perf_counter() - t:.2f} s")


if __name__ == "__main__":
    main()
