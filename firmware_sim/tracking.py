"""The tank's tracking system, which POSE reports: the true pose, off by a normal error of a
given standard deviation on each axis of position (mm) and attitude (degrees, a small
rotation in the body frame). Seeded, so a run's POSEs repeat exactly."""

from __future__ import annotations

import math
import random

from .kinematics import Quat, Vec3, quat_mul


class TrackingNoise:
    def __init__(self, sigma_mm: float, sigma_deg: float, rng: random.Random) -> None:
        self.sigma_m = sigma_mm / 1000.0
        self.sigma_rad = math.radians(sigma_deg)
        self.rng = rng

    def measure(self, position: Vec3, attitude: Quat) -> tuple[Vec3, Quat]:
        if self.sigma_m == 0.0 and self.sigma_rad == 0.0:
            return position, attitude  # exact: and no draw, so the seed's other uses stay put
        gauss = self.rng.gauss
        x, y, z = position
        s = self.sigma_m
        measured = (x + gauss(0.0, s), y + gauss(0.0, s), z + gauss(0.0, s))
        r = self.sigma_rad
        rx, ry, rz = gauss(0.0, r), gauss(0.0, r), gauss(0.0, r)
        angle = math.sqrt(rx * rx + ry * ry + rz * rz)
        if angle == 0.0:
            return measured, attitude
        k = math.sin(angle / 2) / angle
        off = (math.cos(angle / 2), rx * k, ry * k, rz * k)
        return measured, quat_mul(attitude, off)
