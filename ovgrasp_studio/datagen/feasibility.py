"""Geometric checks a grasp must pass before it is worth simulating (object frame, resting pose).

The object stands on a table (top plane z = 0) in every observation, but the MuJoCo trial has
no table, so a pose whose hand dips below z = 0 would pass the trial and still be
unexecutable: it is rejected here. Hand/mesh overlap is checked against dense surface samples
with the hand fully open (the trial starts open, and closing only moves the pads inwards).
"""

from __future__ import annotations

import numpy as np

from ovgrasp_studio import gripper

OPEN_WIDTH = gripper.MAX_WIDTH   # the trial's start opening (TrialParams.open_width)


def lowest_hand_z(poses: np.ndarray) -> np.ndarray:
    """(K,) lowest world z of the open hand (the trial's start opening)."""
    return gripper.lowest_z(poses, OPEN_WIDTH)


def clears_table(poses: np.ndarray, clearance: float = 0.0) -> np.ndarray:
    """(K,) bool: the open hand stays at least ``clearance`` above the table plane z = 0."""
    return lowest_hand_z(poses) >= clearance


def count_points_in_open_hand(poses: np.ndarray, points: np.ndarray, margin: float = 0.0, chunk: int = 256) -> np.ndarray:
    """(K,) points inside the open hand's boxes (gripper.count_points_in_hand at OPEN_WIDTH)."""
    return gripper.count_points_in_hand(poses, points, OPEN_WIDTH, margin, chunk)


def collision_free(poses: np.ndarray, surface_points: np.ndarray, margin: float = 0.0) -> np.ndarray:
    """(K,) bool: no dense surface sample lies inside the open hand's boxes (grown by ``margin``)."""
    if len(poses) == 0:
        return np.zeros(0, bool)
    return count_points_in_open_hand(poses, surface_points, margin) == 0


def closes_on_object(poses: np.ndarray, surface_points: np.ndarray) -> np.ndarray:
    """(K,) bool: some surface sample lies between the open pads (the fingers will close on something)."""
    if len(poses) == 0:
        return np.zeros(0, bool)
    return np.asarray(gripper.closing_region_points(np.asarray(poses, np.float32), surface_points, width=OPEN_WIDTH)) > 0
