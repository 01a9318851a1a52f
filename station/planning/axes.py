"""The six body axes by name, in the order of the paper's twist (A1..A6): rotations about
b1, b2, b3, then translations along them."""

from __future__ import annotations

AXES = ("roll", "pitch", "yaw", "surge", "sway", "heave")
ROTATION_AXES = AXES[:3]
TRANSLATION_AXES = AXES[3:]
