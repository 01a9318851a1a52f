"""se(3) and SE(3) in the paper's coordinates (equation 1).

A twist is a 6-vector xi = (Omega1, Omega2, Omega3, v1, v2, v3), the coefficients of the
basis A1..A6 (A1..A3 rotations about b1..b3, A4..A6 translations along them). Functions
take a single twist of shape (6,) or a stack of shape (..., 6).
"""

from __future__ import annotations

import numpy as np
from numpy.typing import ArrayLike, NDArray

Array = NDArray[np.float64]


def hat(xi: ArrayLike) -> Array:
    """Twist(s) -> 4x4 matrix(es) of se(3)."""
    xi = np.asarray(xi, dtype=float)
    out = np.zeros((*xi.shape[:-1], 4, 4))
    wx, wy, wz, vx, vy, vz = np.moveaxis(xi, -1, 0)
    out[..., 0, 1], out[..., 0, 2], out[..., 0, 3] = -wz, wy, vx
    out[..., 1, 0], out[..., 1, 2], out[..., 1, 3] = wz, -wx, vy
    out[..., 2, 0], out[..., 2, 1], out[..., 2, 3] = -wy, wx, vz
    return out


def vee(m: ArrayLike) -> Array:
    """4x4 se(3) matrix(es) -> twist(s)."""
    m = np.asarray(m, dtype=float)
    return np.stack(
        [m[..., 2, 1], m[..., 0, 2], m[..., 1, 0], m[..., 0, 3], m[..., 1, 3], m[..., 2, 3]],
        axis=-1,
    )


#: the paper's basis A1..A6 as 4x4 matrices, A[i] for A_{i+1}
A: Array = hat(np.eye(6))


def bracket(x: ArrayLike, y: ArrayLike) -> Array:
    """[X, Y] = XY - YX in twist coordinates: (w1 x w2, w1 x v2 - w2 x v1)."""
    x = np.asarray(x, dtype=float)
    y = np.asarray(y, dtype=float)
    w1, v1 = x[..., :3], x[..., 3:]
    w2, v2 = y[..., :3], y[..., 3:]
    return np.concatenate([_cross(w1, w2), _cross(w1, v2) - _cross(w2, v1)], axis=-1)


def _cross(a: Array, b: Array) -> Array:
    """np.cross of stacks of 3-vectors, the same arithmetic in the same order (so the same
    bits) without its axis handling, which costs more than the products on short stacks."""
    a0, a1, a2 = a[..., 0], a[..., 1], a[..., 2]
    b0, b1, b2 = b[..., 0], b[..., 1], b[..., 2]
    return np.stack([a1 * b2 - a2 * b1, a2 * b0 - a0 * b2, a0 * b1 - a1 * b0], axis=-1)


def _skew(w: Array) -> Array:
    out = np.zeros((*w.shape[:-1], 3, 3))
    out[..., 0, 1], out[..., 0, 2] = -w[..., 2], w[..., 1]
    out[..., 1, 0], out[..., 1, 2] = w[..., 2], -w[..., 0]
    out[..., 2, 0], out[..., 2, 1] = -w[..., 1], w[..., 0]
    return out


def exp(xi: ArrayLike) -> Array:
    """Exact exponential e^{hat(xi)}, stacked or single: Rodrigues' R = I + a K + b K^2 and
    the SE(3) V = I + b K + c K^2, written out entry by entry (K^2 = w w^T - |w|^2 I), so that
    a stack of them is a few dozen array operations rather than stacked 3x3 products."""
    xi = np.asarray(xi, dtype=float)
    w0, w1, w2, v0, v1, v2 = (xi[..., k] for k in range(6))
    s00, s11, s22 = w0 * w0, w1 * w1, w2 * w2
    th2 = s00 + s11 + s22
    # (1 - cos)/th^2 loses digits to cancellation for a small rotation: there it is the
    # equal (sin/th)^2 / (1 + cos); (th - sin)/th^3 does below th = 0.01, where its series
    # (to th^6) is exact to the last bit
    tiny, small = th2 < 1e-12, th2 < 1e-4
    th = np.sqrt(np.where(tiny, 1.0, th2))
    sin, cos = np.sin(th), np.cos(th)
    a = np.where(tiny, 1.0 - th2 / 6.0, sin / th)  # sin/th
    near = a * a / (1.0 + np.maximum(cos, 0.0))  # (1-cos)/th^2 where cos > 0
    b = np.where(tiny, 0.5 - th2 / 24.0, np.where(cos > 0, near, (1.0 - cos) / (th * th)))
    series = 1.0 / 6.0 - th2 * (1.0 / 120.0 - th2 * (1.0 / 5040.0 - th2 / 362880.0))
    c = np.where(small, series, (th - sin) / (th * th * th))  # (th-sin)/th^3
    w01, w02, w12 = w0 * w1, w0 * w2, w1 * w2
    out = np.zeros((*xi.shape[:-1], 4, 4))
    out[..., 0, 0] = 1.0 - b * (s11 + s22)
    out[..., 1, 1] = 1.0 - b * (s00 + s22)
    out[..., 2, 2] = 1.0 - b * (s00 + s11)
    out[..., 0, 1], out[..., 1, 0] = b * w01 - a * w2, b * w01 + a * w2
    out[..., 0, 2], out[..., 2, 0] = b * w02 + a * w1, b * w02 - a * w1
    out[..., 1, 2], out[..., 2, 1] = b * w12 - a * w0, b * w12 + a * w0
    out[..., 0, 3] = (
        (1.0 - c * (s11 + s22)) * v0 + (c * w01 - b * w2) * v1 + (c * w02 + b * w1) * v2
    )
    out[..., 1, 3] = (
        (c * w01 + b * w2) * v0 + (1.0 - c * (s00 + s22)) * v1 + (c * w12 - b * w0) * v2
    )
    out[..., 2, 3] = (
        (c * w02 - b * w1) * v0 + (c * w12 + b * w0) * v1 + (1.0 - c * (s00 + s11)) * v2
    )
    out[..., 3, 3] = 1.0
    return out


def log(x: ArrayLike) -> Array:
    """Closed-form logarithm of one SE(3) element: the twist xi with exp(xi) = X, |w| <= pi."""
    x = np.asarray(x, dtype=float)
    r, p = x[:3, :3], x[:3, 3]
    cos_th = np.clip((np.trace(r) - 1.0) / 2.0, -1.0, 1.0)
    th = float(np.arccos(cos_th))
    if th < 1e-6:
        # log R = (R - R^T)/2 * (1 + th^2/6 + ...)
        w = 0.5 * np.array([r[2, 1] - r[1, 2], r[0, 2] - r[2, 0], r[1, 0] - r[0, 1]])
        w *= 1.0 + th * th / 6.0
    elif np.pi - th < 1e-6:
        # near pi: R ~ 2 n n^T - I; take the axis from the largest diagonal entry
        m = (r + np.eye(3)) / 2.0
        i = int(np.argmax(np.diag(m)))
        n = m[:, i] / np.sqrt(m[i, i])
        s = np.array([r[2, 1] - r[1, 2], r[0, 2] - r[2, 0], r[1, 0] - r[0, 1]])
        if np.dot(n, s) < 0:
            n = -n
        w = th * n
    else:
        w = (
            th
            / (2.0 * np.sin(th))
            * np.array([r[2, 1] - r[1, 2], r[0, 2] - r[2, 0], r[1, 0] - r[0, 1]])
        )
    k = _skew(w)
    if th < 1e-6:
        vinv = np.eye(3) - 0.5 * k + k @ k / 12.0
    else:
        coef = (1.0 - th * np.sin(th) / (2.0 * (1.0 - np.cos(th)))) / th**2
        vinv = np.eye(3) - 0.5 * k + coef * (k @ k)
    return np.concatenate([w, vinv @ p])


# Wei-Norman coordinates: X = e^{g1 A1} e^{g2 A2} ... e^{g6 A6} ------------------------------


def from_gamma(g: ArrayLike) -> Array:
    """X from Wei-Norman coordinates: R = Rx(g1) Ry(g2) Rz(g3), p = R (g4, g5, g6)."""
    g = np.asarray(g, dtype=float)
    c1, s1 = np.cos(g[0]), np.sin(g[0])
    c2, s2 = np.cos(g[1]), np.sin(g[1])
    c3, s3 = np.cos(g[2]), np.sin(g[2])
    rx = np.array([[1, 0, 0], [0, c1, -s1], [0, s1, c1]])
    ry = np.array([[c2, 0, s2], [0, 1, 0], [-s2, 0, c2]])
    rz = np.array([[c3, -s3, 0], [s3, c3, 0], [0, 0, 1]])
    r = rx @ ry @ rz
    out = np.eye(4)
    out[:3, :3] = r
    out[:3, 3] = r @ g[3:]
    return out


def gamma(x: ArrayLike) -> Array:
    """Wei-Norman coordinates of X (the chart of the paper; singular at g2 = +-pi/2)."""
    x = np.asarray(x, dtype=float)
    r, p = x[:3, :3], x[:3, 3]
    g1 = np.arctan2(-r[1, 2], r[2, 2])
    g2 = np.arctan2(r[0, 2], np.hypot(r[0, 0], r[0, 1]))
    g3 = np.arctan2(-r[0, 1], r[0, 0])
    return np.concatenate([[g1, g2, g3], r.T @ p])


def gamma_near(x: ArrayLike, ref: ArrayLike) -> Array:
    """gamma(x) with g1 and g3 moved by whole turns to lie nearest `ref`'s: the same X (each
    is the angle of one rotation factor), without the chart's jump at +-pi (a yaw of 180
    degrees reads as pi or -pi by rounding)."""
    g = gamma(x)
    r = np.asarray(ref, dtype=float)
    for k in (0, 2):
        g[k] += 2 * np.pi * np.round((r[k] - g[k]) / (2 * np.pi))
    return g


def wei_norman_rhs(g: ArrayLike, u: ArrayLike) -> Array:
    """Equation (8): d gamma / dt for body twist u (the check on the exact flow)."""
    g = np.asarray(g, dtype=float)
    u = np.asarray(u, dtype=float)
    _, g2, g3, g4, g5, g6 = g
    sec2 = 1.0 / np.cos(g2)
    c3, s3 = np.cos(g3), np.sin(g3)
    m = np.array(
        [
            [sec2 * c3, -sec2 * s3, 0, 0, 0, 0],
            [s3, c3, 0, 0, 0, 0],
            [-np.tan(g2) * c3, np.tan(g2) * s3, 1, 0, 0, 0],
            [0, -g6, g5, 1, 0, 0],
            [g6, 0, -g4, 0, 1, 0],
            [-g5, g4, 0, 0, 0, 1],
        ]
    )
    twist: Array = m @ u
    return twist


def product(mats: Array) -> Array:
    """mats[0] @ mats[1] @ ... @ mats[-1], by pairwise reduction (batched matmuls); for a
    stack of sequences, (..., n, 4, 4), the product of each."""
    m = np.asarray(mats)
    if m.shape[-3] == 0:
        return np.broadcast_to(np.eye(4), (*m.shape[:-3], 4, 4)).copy()
    while m.shape[-3] > 1:
        if m.shape[-3] % 2:
            tail = m[..., -1:, :, :]
            m = np.concatenate([m[..., :-1:2, :, :] @ m[..., 1::2, :, :], tail], axis=-3)
        else:
            m = m[..., 0::2, :, :] @ m[..., 1::2, :, :]
    whole: Array = m[..., 0, :, :]
    return whole
