"""Poses as the station reads them from POSE: averaged over several samples for a noisy
tracking system, and planned from without round-off tripping a paper script's checks."""

import math

import numpy as np
import pytest

import protocol as p
from station.planning import paper_scripts, se3
from station.planning.poses import mean_pose, pose_matrix, relative_gamma


def _pose(t_ms: int, xyz: tuple[float, float, float], yaw_deg: float) -> p.Pose:
    h = math.radians(yaw_deg) / 2
    return p.Pose.from_pose(t_ms, xyz, (math.cos(h), 0.0, 0.0, math.sin(h)))


def test_the_mean_of_poses_averages_position_and_attitude() -> None:
    poses = [_pose(0, (0.001, 0.0, 0.0), 0.0), _pose(100, (0.003, 0.002, 0.0), 2.0)]
    m = mean_pose(poses)
    assert m[:3, 3] == pytest.approx([0.002, 0.001, 0.0], abs=1e-9)
    assert math.degrees(math.atan2(m[1, 0], m[0, 0])) == pytest.approx(1.0, abs=1e-3)
    assert np.allclose(mean_pose(poses[:1]), pose_matrix(poses[0]))


def test_a_paper_script_from_a_measured_pose_takes_the_round_off_as_zero() -> None:
    """park-a moves gamma_5 alone; planned from a tilted, measured start its target comes
    back with the other coordinates at 1e-19, not 0, and must still be taken."""
    here = pose_matrix(p.Pose.from_pose(0, (0.0004, -0.0003, 0.0), (0.99999, 0.001, -0.004, 0.002)))
    gamma = relative_gamma(here, here @ se3.from_gamma(np.array([0, 0, 0, 0, 0.05, 0])))
    assert 0 < np.abs(gamma[:4]).max() < paper_scripts.NOT_MOVED
    paper_scripts._only("park-a", gamma, {4, 5})  # no PlanningError
