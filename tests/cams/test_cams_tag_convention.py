"""The official AprilTag images set the corner order and the yaw, whichever detector runs."""

from __future__ import annotations

import json
import subprocess
import sys

import cv2
import numpy as np
import pytest

from m3lab.drivers.overhead_cams.tags import OPENCV_TO_OFFICIAL, TagDetector, dictionary, official_tag_image

SCALE = 20  # px per cell
MARGIN = 40  # px of white around the official image


def upscaled(image: np.ndarray) -> np.ndarray:
    big = cv2.resize(image, None, fx=SCALE, fy=SCALE, interpolation=cv2.INTER_NEAREST)
    return cv2.copyMakeBorder(big, MARGIN, MARGIN, MARGIN, MARGIN, cv2.BORDER_CONSTANT, value=255)


def black_square_corners() -> np.ndarray:
    """TL, TR, BR, BL of the black square in the upscaled image (pixel centres at integers)."""
    lo = MARGIN + SCALE - 0.5
    hi = MARGIN + 9 * SCALE - 0.5
    return np.array([[lo, lo], [hi, lo], [hi, hi], [lo, hi]])


def test_generated_images_are_the_official_ones(official_tags):
    for tag_id, image in official_tags.items():
        np.testing.assert_array_equal(official_tag_image(tag_id), image, err_msg=f"tag {tag_id}")


def test_detector_returns_official_corner_order(official_tags):
    detector = TagDetector()
    for tag_id, image in official_tags.items():
        found = detector.detect(upscaled(image))
        assert [d.tag_id for d in found] == [tag_id]
        np.testing.assert_allclose(found[0].corners, black_square_corners(), atol=0.3, err_msg=f"tag {tag_id}")


def test_opencv_dictionary_is_rotated_180_degrees(official_tags):
    """The measured fact that OPENCV_TO_OFFICIAL undoes: raw corner 0 is the official bottom-right."""
    raw = cv2.aruco.ArucoDetector(dictionary(), cv2.aruco.DetectorParameters())
    expected = black_square_corners()
    for tag_id, image in official_tags.items():
        corners, ids, _ = raw.detectMarkers(upscaled(image))
        assert ids.ravel().tolist() == [tag_id]
        c = corners[0].reshape(4, 2)
        np.testing.assert_allclose(c[0], expected[2], atol=1.5)  # raw corner 0 = official BR
        np.testing.assert_allclose(c[list(OPENCV_TO_OFFICIAL)], expected, atol=1.5)


PUPIL_SCRIPT = """
import json, sys
import cv2
import pupil_apriltags
detector = pupil_apriltags.Detector(families="tag36h11")
found = {}
for path in sys.argv[1:]:
    for d in detector.detect(cv2.imread(path, cv2.IMREAD_GRAYSCALE)):
        found[path] = [int(d.tag_id), d.corners.tolist()]
print(json.dumps(found))
"""


def test_pupil_apriltags_order_is_bl_br_tr_tl(official_tags, tmp_path):
    """Run in a child process: pupil-apriltags' destructor segfaulted here at random."""
    pytest.importorskip("pupil_apriltags")
    paths = {}
    for tag_id, image in list(official_tags.items())[:4]:
        paths[tag_id] = tmp_path / f"{tag_id}.png"
        cv2.imwrite(str(paths[tag_id]), upscaled(image))
    run = subprocess.run([sys.executable, "-c", PUPIL_SCRIPT, *map(str, paths.values())], capture_output=True, text=True, timeout=120)
    assert run.returncode == 0 or run.stdout.strip(), run.stderr
    found = json.loads(run.stdout.strip().splitlines()[-1])
    expected = black_square_corners()
    for tag_id, path in paths.items():
        got_id, corners = found[str(path)]
        assert got_id == tag_id
        # AprilTag puts the centre of the first pixel at (0.5, 0.5); OpenCV at (0, 0).
        np.testing.assert_allclose(np.array(corners) - 0.5, expected[[3, 2, 1, 0]], atol=0.3)


def test_opencv_major_version_is_the_measured_one():
    """The 180° turn was measured on OpenCV 5; pyproject pins >=5,<6 and this says so if it drifts."""
    assert cv2.__version__.split(".")[0] == "5"


@pytest.mark.parametrize("backend,refine", [("opencv", "none"), ("opencv", "subpix"), ("opencv", "contour"), ("opencv", "apriltag"),
                                            ("opencv", "edges"), ("apriltag", "none"), ("apriltag", "edges")])
def test_every_refinement_agrees_on_the_pixel_convention(backend, refine):
    """Pixel centres at integers for every detector and refinement. The mean corner error over a
    tag's four corners cancels an inward (radial) bias and leaves the convention's offset:
    CORNER_REFINE_APRILTAG and pupil-apriltags put the first pixel's centre at (0.5, 0.5)."""
    if backend == "apriltag":
        pytest.importorskip("pupil_apriltags")
    from m3lab.perception.render_overhead import floor_pose, overhead_camera, render, tag_patch, true_tag_corners

    K = np.array([[1000.0, 0, 640], [0, 1000, 360], [0, 0, 1]])
    camera = overhead_camera(K, np.zeros(5), (1280, 720), (0.0, 0.0, 2.5))
    truths = {i: floor_pose(-0.6 + 0.3 * (i % 5), -0.25 + 0.25 * (i // 5), 0.4 * i) for i in range(10)}
    image = render(camera, [tag_patch(official_tag_image(i), 0.16, T) for i, T in truths.items()], rng=np.random.default_rng(1))
    found = {d.tag_id: d.corners for d in TagDetector(refine=refine, backend=backend).detect(image)}
    assert sorted(found) == sorted(truths)
    offsets = np.array([(found[i] - true_tag_corners(camera, T, 0.16)).mean(axis=0) for i, T in truths.items()])
    np.testing.assert_allclose(offsets.mean(axis=0), 0.0, atol=0.1)


def test_unknown_backends_and_mixes_are_refused():
    with pytest.raises(ValueError, match="unknown tag detector"):
        TagDetector(backend="zbar")
    with pytest.raises(ValueError, match="OpenCV's own"):
        TagDetector(refine="apriltag", backend="apriltag")
