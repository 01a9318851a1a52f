"""Rigid-body kinematics of the paper's equation (2), dX/dt = X (body twist), on SE(3).

The pose is a unit quaternion (body to world, Hamilton) and a world position. Each step
applies the exact exponential of a constant body twist, so the pose never leaves the
group; a world-frame water current adds a translation on the left (exact, as it commutes
with the body motion's exponential: d/dt(e^{Ct} X0 e^{Vt}) = C Y + Y V). Pure floats:
numpy's per-call cost would dominate at this size.
"""

from __future__ import annotations

import math

Vec3 = tuple[float, float, float]
Quat = tuple[float, float, float, float]


def quat_mul(a: Quat, b: Quat) -> Quat:
    aw, ax, ay, az = a
    bw, bx, by, bz = b
    return (
        aw * bw - ax * bx - ay * by - az * bz,
        aw * bx + ax * bw + ay * bz - az * by,
        aw * by - ax * bz + ay * bw + az * bx,
        aw * bz + ax * by - ay * bx + az * bw,
    )


def rotate(q: Quat, v: Vec3) -> Vec3:
    """R(q) v."""
    w, x, y, z = q
    vx, vy, vz = v
    # t = 2 u x v ; v' = v + w t + u x t
    tx = 2.0 * (y * vz - z * vy)
    ty = 2.0 * (z * vx - x * vz)
    tz = 2.0 * (x * vy - y * vx)
    return (
        vx + w * tx + (y * tz - z * ty),
        vy + w * ty + (z * tx - x * tz),
        vz + w * tz + (x * ty - y * tx),
    )


def rotate_inverse(q: Quat, v: Vec3) -> Vec3:
    """R(q)^T v."""
    w, x, y, z = q
    return rotate((w, -x, -y, -z), v)


def se3_exp(omega: Vec3, vel: Vec3, dt: float) -> tuple[Quat, Vec3]:
    """exp(dt * twist) as (rotation quaternion, translation): Rodrigues and the SE(3) V matrix."""
    px, py, pz = omega[0] * dt, omega[1] * dt, omega[2] * dt
    rx, ry, rz = vel[0] * dt, vel[1] * dt, vel[2] * dt
    th2 = px * px + py * py + pz * pz
    if th2 < 1e-8:
        # series of (1-cos)/th^2, (th-sin)/th^3 and sin(th/2)/th, exact to double precision here
        b = 0.5 - th2 / 24.0
        c = 1.0 / 6.0 - th2 / 120.0
        half_sinc = 0.5 - th2 / 48.0
        cos_half = 1.0 - th2 / 8.0
    else:
        th = math.sqrt(th2)
        b = (1.0 - math.cos(th)) / th2
        c = (th - math.sin(th)) / (th2 * th)
        half_sinc = math.sin(0.5 * th) / th
        cos_half = math.cos(0.5 * th)
    # K r = phi x r ; K^2 r = phi x (phi x r)
    kx = py * rz - pz * ry
    ky = pz * rx - px * rz
    kz = px * ry - py * rx
    k2x = py * kz - pz * ky
    k2y = pz * kx - px * kz
    k2z = px * ky - py * kx
    trans = (rx + b * kx + c * k2x, ry + b * ky + c * k2y, rz + b * kz + c * k2z)
    return (cos_half, half_sinc * px, half_sinc * py, half_sinc * pz), trans


class RigidBody:
    """The vehicle's pose X = (R, p), world frame z up, identity at start."""

    __slots__ = ("attitude", "position")

    def __init__(self) -> None:
        self.reset()

    def reset(self) -> None:
        self.position: Vec3 = (0.0, 0.0, 0.0)
        self.attitude: Quat = (1.0, 0.0, 0.0, 0.0)

    def step(self, omega: Vec3, vel: Vec3, dt: float, current: Vec3 = (0.0, 0.0, 0.0)) -> None:
        """X <- e^{C dt} X e^{V dt}: body twist (omega, vel) and world current, held for dt."""
        dq, dp = se3_exp(omega, vel, dt)
        q = self.attitude
        wp = rotate(q, dp)
        p = self.position
        self.position = (
            p[0] + wp[0] + current[0] * dt,
            p[1] + wp[1] + current[1] * dt,
            p[2] + wp[2] + current[2] * dt,
        )
        w, x, y, z = quat_mul(q, dq)
        n = 1.0 / math.sqrt(w * w + x * x + y * y + z * z)  # rounding only: stay unit
        self.attitude = (w * n, x * n, y * n, z * n)

    def world_up_in_body(self) -> Vec3:
        return rotate_inverse(self.attitude, (0.0, 0.0, 1.0))

    def yaw(self) -> float:
        """Heading about world z (rad), from the body b1 axis projected on the horizontal."""
        b1 = rotate(self.attitude, (1.0, 0.0, 0.0))
        return math.atan2(b1[1], b1[0])


def pendulum_rate(up_in_body: Vec3, tau: float) -> Vec3:
    """Body angular velocity with which the pendulum rights the vehicle (b3 toward world up).

    omega = (e3 x g)/tau with g world-up in body axes: the tilt decays at rate sin(tilt)/tau,
    i.e. with time constant tau when small; it has no component along b3 (no yaw).
    """
    gx, gy, _ = up_in_body
    return (-gy / tau, gx / tau, 0.0)
