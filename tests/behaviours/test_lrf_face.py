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


@pytest.mark.parametrize("distance", [0.07, 0.3, 0.9, 1.2])
def test_a_face_set_back_beside_it_does_not_tilt_the_fit(distance):
    """The testbed's base with a tile standing 4 cm behind its face, beside it (tile 9 on level 1):
    scored by all its inliers, a line grazing both won, 10 degrees off, and a robot aligning from
    0.9 m came up to 7 cm to the side. A face is one unbroken run of points."""
    base = wall(distance, 0.0, 0.085)
    beside = wall(distance + 0.0425, 0.0, 0.0425, lateral=0.2125)
    face = find_face(ANGLES, np.minimum(base, beside))
    assert face.yaw_rad == pytest.approx(0.0, abs=2e-3)
    assert face.distance_m == pytest.approx(distance, abs=1e-3)
    assert face.width_m == pytest.approx(0.17, abs=0.02)


@pytest.mark.parametrize("distance", [0.07, 0.3, 0.9])
def test_a_slanted_side_face_meeting_it_at_a_corner_barely_tilts_the_fit(distance):
    """A trapezoid beside the base: its side face leaves the base's face at a shallow angle from
    the corner, its first points within the RANSAC band; the refit's band, set by the residuals,
    leaves them out."""
    base = wall(distance, 0.0, 0.085)
    slant = -0.35  # rad between the side face and the base's face (it runs away from the laser)
    n = np.array([math.cos(slant), math.sin(slant)])
    corner = np.array([distance, 0.085])
    side = wall(float(n @ corner), slant, 0.06, lateral=float(np.array([-n[1], n[0]]) @ corner) + 0.06)
    face = find_face(ANGLES, np.minimum(base, side))
    assert abs(face.yaw_rad) < math.radians(0.3)
    assert face.distance_m == pytest.approx(distance, abs=2e-3)
