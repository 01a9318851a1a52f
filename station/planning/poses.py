"""Poses as the station handles them: POSE messages to SE(3), errors between poses."""

from __future__ import annotations

import math
from collections.abc import Sequence

import numpy as np

import protocol as p

from . import se3


def pose_matrix(pose: p.Pose) -> np.ndarray:
    return _matrix(pose.attitude, pose.position_m)


def mean_pose(poses: Sequence[p.Pose]) -> np.ndarray:
    """The mean of POSEs close together: positions averaged, attitudes by the normalized
    mean of their quaternions (each on the first one's side; exact to second order in the
    spread, far below any tracking noise)."""
    if len(poses) == 1:
        return pose_matrix(poses[0])
    qs = np.array([pose.attitude for pose in poses], dtype=float)
    qs[qs @ qs[0] < 0] *= -1
    q = qs.mean(axis=0)
    position = np.mean([pose.position_m for pose in poses], axis=0)
    return _matrix(tuple(q / np.linalg.norm(q)), tuple(position))


def _matrix(attitude: Sequence[float], position: Sequence[float]) -> np.ndarray:
    w, x, y, z = attitude  # a unit quaternion (Pose.attitude renormalises the wire's)
    r = np.array(
        [
            [1 - 2 * (y * y + z * z), 2 * (x * y - w * z), 2 * (x * z + w * y)],
            [2 * (x * y + w * z), 1 - 2 * (x * x + z * z), 2 * (y * z - w * x)],
            [2 * (x * z - w * y), 2 * (y * z + w * x), 1 - 2 * (x * x + y * y)],
        ]
    )
    out = np.eye(4)
    out[:3, :3] = r
    out[:3, 3] = position
    return out


def target_matrix(x: float, y: float, z: float, yaw_deg: float) -> np.ndarray:
    c, s = math.cos(math.radians(yaw_deg)), math.sin(math.radians(yaw_deg))
    out = np.eye(4)
    out[:3, :3] = np.array([[c, -s, 0.0], [s, c, 0.0], [0.0, 0.0, 1.0]])
    out[:3, 3] = (x, y, z)
    return out


def errors(measured: np.ndarray, target: np.ndarray) -> tuple[float, float]:
    """(position error in mm, attitude error in degrees) of measured against target."""
    dp = float(np.linalg.norm(measured[:3, 3] - target[:3, 3])) * 1000.0
    rel = measured[:3, :3].T @ target[:3, :3]
    angle = math.degrees(math.acos(max(-1.0, min(1.0, (np.trace(rel) - 1) / 2))))
    return dp, angle


def relative_gamma(frm: np.ndarray, to: np.ndarray) -> np.ndarray:
    """Wei-Norman coordinates of the motion from `frm` to `to`, in the body frame at `frm`."""
    return se3.gamma(np.linalg.inv(frm) @ to)
