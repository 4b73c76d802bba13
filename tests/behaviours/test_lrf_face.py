"""The face finder on synthetic URG scans: a flat face at a known distance and angle, with clutter."""

from __future__ import annotations

import math

import numpy as np
import pytest

from m3lab.behaviours.lrf_face import FaceWindow, find_face

STEP = 2 * math.pi / 1024
ANGLES = (np.arange(44, 726) - 384) * STEP  # the URG-04LX's steps AMIN..AMAX, front = 384


def wall(distance: float, normal: float, half_length: float, lateral: float = 0.0) -> np.ndarray:
    """Ranges to a segment whose line is n·p = distance (n at angle `normal`), centred `lateral`
    along the line from the foot of the perpendicular, `half_length` each way; inf elsewhere."""
    n = np.array([math.cos(normal), math.sin(normal)])
    t = np.array([-n[1], n[0]])
    d = np.stack([np.cos(ANGLES), np.sin(ANGLES)], axis=1)
    with np.errstate(divide="ignore"):
        r = distance / (d @ n)
    along = (r[:, None] * d) @ t - lateral
    return np.where((r > 0) & (np.abs(along) <= half_length), r, np.inf)


@pytest.mark.parametrize("distance, normal", [(0.30, 0.0), (0.93, -0.15), (1.1, 0.3), (0.5, 0.05)])
def test_a_clean_face_is_found_to_a_millimetre_and_a_milliradian(distance, normal):
    face = find_face(ANGLES, wall(distance, normal, 0.15))
    assert face is not None
    assert face.distance_m == pytest.approx(distance, abs=1e-3)
    assert face.yaw_rad == pytest.approx(normal, abs=1e-3)
    assert face.rms_m < 1e-3


def test_the_side_of_the_cache_and_the_wall_behind_do_not_pull_the_fit():
    front = wall(0.6, 0.1, 0.15)
    side = wall(0.75, 0.1 + math.pi / 2, 0.15, lateral=0.0)   # a perpendicular face beside it
    back = wall(3.0, 0.0, 5.0)                                  # the arena wall, out of range
    ranges = np.minimum(np.minimum(front, side), back)
    face = find_face(ANGLES, ranges)
    assert face.distance_m == pytest.approx(0.6, abs=2e-3)
    assert face.yaw_rad == pytest.approx(0.1, abs=5e-3)


def test_noise_of_the_04lx_class_still_gives_the_face_within_its_tolerances():
    rng = np.random.default_rng(3)
    ranges = wall(0.45, -0.05, 0.15) + rng.normal(0.0, 0.01, ANGLES.size)  # 10 mm, the datasheet's accuracy
    face = find_face(ANGLES, ranges)
    assert face.distance_m == pytest.approx(0.45, abs=5e-3)
    assert face.yaw_rad == pytest.approx(-0.05, abs=0.03)


def test_no_face_in_the_window_is_none():
    assert find_face(ANGLES, np.full(ANGLES.size, np.nan)) is None
    assert find_face(ANGLES, wall(3.0, 0.0, 5.0)) is None                      # only the far wall
    assert find_face(ANGLES, wall(0.5, 0.0, 0.15, lateral=1.0)) is None        # off to the side
    assert find_face(ANGLES, wall(0.5, 0.0, 0.15), FaceWindow(min_points=10_000)) is None
