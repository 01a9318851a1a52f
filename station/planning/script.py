"""Motion scripts: open-loop controls eps*u_i(t) built from sinusoidal segments.

Every script of the paper (and every synthesized one) is a sum of terms
    a_k * f(m_k * omega * (t - origin_k))   on  [t0_k, t1_k],   f = sin or cos,
each pushing one direction of the authority. The controls are linear in the amplitudes
a_k, which is what makes Newton refinement on them cheap.
"""

from __future__ import annotations

from dataclasses import dataclass, field, replace

import numpy as np

from .se3 import Array

TWIST_NAMES = ("roll", "pitch", "yaw", "surge", "sway", "heave")


@dataclass(frozen=True, slots=True)
class Term:
    """One sinusoidal segment of one control: amplitude * f(mult * omega * (t - origin))."""

    control: int  # index into the script's directions
    t0: float
    t1: float
    func: str  # "sin" or "cos"
    mult: float  # frequency as a multiple of the script's omega
    origin: float
    name: str  # the amplitude's name, e.g. "alpha2" (shared names share one amplitude)
    scale: float = 1.0  # fixed factor, e.g. omega or 1/2 gamma_f omega

    def basis(self, t: Array, omega: float) -> Array:
        """The term with unit amplitude at times t (zero outside [t0, t1))."""
        phase = self.mult * omega * (t - self.origin)
        wave = np.sin(phase) if self.func == "sin" else np.cos(phase)
        inside = (t >= self.t0) & (t < self.t1)
        return np.where(inside, self.scale * wave, 0.0)


@dataclass(frozen=True)
class MotionScript:
    """Controls for an authority: directions (m x 6 twists), terms, and their amplitudes."""

    name: str
    directions: Array  # (m, 6): control j pushes the body twist directions[j] per unit
    direction_names: tuple[str, ...]
    terms: tuple[Term, ...]
    amplitudes: dict[str, float]
    t_f: float
    omega: float
    params: dict[str, float] = field(default_factory=dict)
    gamma_f: tuple[float, ...] = (0.0,) * 6
    notes: tuple[str, ...] = ()
    #: a constant body twist (rad/s, m/s) that moves the vehicle besides its controls (what
    #: a prop stuck spinning leaves): in the script's flow, so that Newton meets gamma_f
    #: with it; None, nothing
    drift: tuple[float, ...] | None = None

    @property
    def period(self) -> float:
        return 2 * np.pi / self.omega

    @property
    def amplitude_names(self) -> list[str]:
        names: list[str] = []
        for term in self.terms:
            if term.name not in names:
                names.append(term.name)
        return names

    @property
    def breaks(self) -> list[float]:
        """Every time where a control may be non-smooth, 0 and t_f included."""
        times = {0.0, self.t_f}
        for term in self.terms:
            times |= {term.t0, term.t1}
        return sorted(t for t in times if 0.0 <= t <= self.t_f)

    def amplitude_vector(self) -> Array:
        return np.array([self.amplitudes[n] for n in self.amplitude_names])

    def with_amplitudes(self, values: Array, **changes: object) -> MotionScript:
        amps = dict(zip(self.amplitude_names, (float(v) for v in values), strict=True))
        return replace(self, amplitudes=amps, **changes)  # type: ignore[arg-type]

    def design(self, t: Array) -> tuple[Array, Array]:
        """(basis, directions): twist(t) = basis @ (amplitudes[:, None] * directions).

        basis is (len(t), n_amplitudes); directions (n_amplitudes, 6): one row per name.
        """
        t = np.asarray(t, dtype=float)
        names = self.amplitude_names
        index = {n: i for i, n in enumerate(names)}
        basis = np.zeros((len(t), len(names)))
        dirs = np.zeros((len(names), 6))
        for term in self.terms:
            i = index[term.name]
            basis[:, i] += term.basis(t, self.omega)
            dirs[i] = self.directions[term.control]
        return basis, dirs

    def twist(self, t: Array | float) -> Array:
        """Body twist eps*u (rad/s, m/s) at time(s) t, as (len(t), 6), with the drift."""
        t_arr = np.atleast_1d(np.asarray(t, dtype=float))
        basis, dirs = self.design(t_arr)
        twist: Array = basis @ (self.amplitude_vector()[:, None] * dirs)
        return twist if self.drift is None else twist + np.asarray(self.drift)

    def controls(self, t: Array | float) -> Array:
        """The authority's controls eps*u_j(t), as (len(t), m)."""
        t_arr = np.atleast_1d(np.asarray(t, dtype=float))
        out = np.zeros((len(t_arr), len(self.directions)))
        amps = self.amplitudes
        for term in self.terms:
            out[:, term.control] += amps[term.name] * term.basis(t_arr, self.omega)
        return out
