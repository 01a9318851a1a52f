"""se(3)/SE(3): the paper's basis and brackets, exp/log, Wei-Norman coordinates, exact flow."""

import warnings

import numpy as np
import pytest
from scipy.integrate import solve_ivp
from scipy.linalg import expm

from station.planning import se3
from station.planning.flow import exact_flow
from station.planning.paper_scripts import park_b, script_a, yaw

E = np.eye(6)


def test_brackets_of_the_paper() -> None:
    assert np.array_equal(se3.bracket(E[2], E[3]), E[4])  # [A3, A4] = A5
    assert np.array_equal(se3.bracket(E[3], E[1]), E[5])  # [A4, A2] = A6
    assert np.array_equal(se3.bracket(E[0], E[1]), E[2])  # [A1, A2] = A3
    for i in range(6):
        for j in range(6):
            m = se3.A[i] @ se3.A[j] - se3.A[j] @ se3.A[i]
            assert np.allclose(se3.hat(se3.bracket(E[i], E[j])), m)


def test_exp_is_exact_and_log_inverts_it() -> None:
    rng = np.random.default_rng(0)
    for _ in range(50):
        xi = rng.normal(size=6) * rng.uniform(0.01, 1.0)
        x = se3.exp(xi)
        assert np.abs(x - expm(se3.hat(xi))).max() < 1e-13
        assert np.abs(se3.log(x) - xi).max() < 1e-11
    near_pi = np.array([np.pi - 1e-9, 0, 0, 0.1, 0.2, 0.3])
    assert np.allclose(se3.exp(se3.log(se3.exp(near_pi))), se3.exp(near_pi), atol=1e-9)
    tiny = np.array([1e-9, -2e-9, 0, 0.1, 0, 0])
    assert np.abs(se3.log(se3.exp(tiny)) - tiny).max() < 1e-15


def test_a_stack_of_exponentials_is_each_one_exact() -> None:
    """exp of a stack (the bracket cycles' flow takes thousands at once) is expm of each,
    small rotations among them, on both sides of each series' threshold (|w| = 1e-6, 0.01),
    where a closed form loses digits to cancellation."""
    rng = np.random.default_rng(1)
    xi = rng.normal(size=(4, 25, 6)) * rng.uniform(1e-6, 1.0, size=(4, 25, 1))
    xi[0, :, :3] *= np.geomspace(1e-7, 3e-2, 25)[:, None] / np.linalg.norm(
        xi[0, :, :3], axis=-1, keepdims=True
    )
    xi[1, 0, :3], xi[1, 1, :3] = (np.pi, 0.0, 0.0), (0.0, 0.0, 0.0)  # a half turn, none
    with warnings.catch_warnings():
        warnings.simplefilter("error")  # no branch of it divides by zero
        stacked = se3.exp(xi)
    assert stacked.shape == (4, 25, 4, 4)
    for i, j in np.ndindex(4, 25):
        assert np.abs(stacked[i, j] - expm(se3.hat(xi[i, j]))).max() < 1e-13


def test_wei_norman_coordinates_round_trip() -> None:
    rng = np.random.default_rng(1)
    for _ in range(50):
        g = rng.uniform(-1, 1, 6) * np.array([3, 1.4, 3, 2, 2, 2])
        x = se3.from_gamma(g)
        assert np.abs(se3.gamma(x) - g).max() < 1e-12
        prod = np.eye(4)
        for i in range(6):
            prod = prod @ expm(g[i] * se3.A[i])
        assert np.abs(prod - x).max() < 1e-12


@pytest.mark.parametrize(
    "script",
    [
        yaw([0, 0, 0.2, 0, 0, 0], 22, 0.1, 10),
        park_b([0, 0, 0, 0, 0.05, 0], 16, 0.14, 3),
        script_a([0.1, -0.1, 0.1, 0.1, 0.1, -0.1], 20, 0.1, 4),
    ],
    ids=lambda s: s.name,
)
def test_exact_flow_is_accurate_to_1e_10(script) -> None:
    x = exact_flow(script)  # the default step, 0.02 s
    assert np.abs(x - exact_flow(script, max_step=0.0005)).max() < 1e-10
    # the Wei-Norman ODE (8), integrated segment by segment, agrees
    g = np.zeros(6)
    for a, b in zip(script.breaks, script.breaks[1:], strict=False):
        sol = solve_ivp(
            lambda t, y: se3.wei_norman_rhs(y, script.twist(t)[0]),
            (a, b),
            g,
            rtol=1e-12,
            atol=1e-13,
            method="DOP853",
        )
        g = sol.y[:, -1]
    assert np.abs(g - se3.gamma(x)).max() < 1e-10
    r = x[:3, :3]
    assert np.abs(r.T @ r - np.eye(3)).max() < 1e-13  # on the group
