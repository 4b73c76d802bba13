"""Extrinsic calibration from surveyed tags recovers T_world_camera from a rendered frame."""

from __future__ import annotations

import json

import cv2
import numpy as np
import pytest
import yaml
from cams_figures import POSITION_BOUND_M, YAW_BOUND_RAD, figures_camera

from m3lab.calibration.extrinsics import SurveyedTag, calibrate_extrinsics, load_survey
from m3lab.calibration.intrinsics import CalibrationRefused
from m3lab.cli.main import main
from m3lab.drivers.overhead_cams.calibration_file import CameraCalibration, load_calibration, save_calibration
from m3lab.drivers.overhead_cams.pose import tag_floor_pose, wrap_angle
from m3lab.drivers.overhead_cams.tags import TagDetector
from m3lab.errors import ConfigError
from m3lab.perception.render_overhead import floor_pose, render, tag_patch

#: Survey tags: 15 cm tags spread over the view (floor frame, m, rad).
SURVEY = [
    SurveyedTag(0, -1.0, 0.45, 0.0, 0.15), SurveyedTag(1, 1.0, 0.45, 1.0, 0.15), SurveyedTag(2, 1.0, -0.5, 2.0, 0.15),
    SurveyedTag(3, -1.0, -0.5, -1.5, 0.15), SurveyedTag(4, 0.0, 0.0, 0.5, 0.15),
]
#: Tags not in the survey, used to check the calibration by localizing them.
CHECK = {10: floor_pose(0.6, 0.25, 2.9), 11: floor_pose(-0.5, -0.3, -0.4), 12: floor_pose(-0.3, 0.5, 1.2)}


@pytest.fixture(scope="module")
def scene(official_tags):
    truth = figures_camera(9, 35, (0.05, -0.1))
    patches = [tag_patch(official_tags[t.tag_id], t.size, t.T_world_tag()) for t in SURVEY]
    patches += [tag_patch(official_tags[i], 0.1, T) for i, T in CHECK.items()]
    image = render(truth, patches, rng=np.random.default_rng(9))
    intrinsics = CameraCalibration(truth.image_size, truth.camera_matrix, truth.dist_coeffs)
    return truth, intrinsics, image


def test_recovers_camera_pose_and_localizes_other_tags(scene):
    truth, intrinsics, image = scene
    result = calibrate_extrinsics(image, intrinsics, SURVEY)
    assert sorted(r.tag_id for r in result.residuals) == [0, 1, 2, 3, 4]
    assert result.unsurveyed == [10, 11, 12] and result.missing == []
    assert all(r.floor_error_m <= POSITION_BOUND_M and abs(r.yaw_error_rad) <= YAW_BOUND_RAD for r in result.residuals)
    assert result.rms_px < 0.2
    T = result.calibration.require_pose()
    T_true = truth.require_pose()
    angle = np.arccos(np.clip((np.trace(T[:3, :3].T @ T_true[:3, :3]) - 1) / 2, -1, 1))
    assert angle <= YAW_BOUND_RAD
    detections = {d.tag_id: d for d in TagDetector().detect(image)}
    for tag_id, T_tag in CHECK.items():
        pose = tag_floor_pose(detections[tag_id], result.calibration, 0.1, 0.0)
        assert np.hypot(pose.x - T_tag[0, 3], pose.y - T_tag[1, 3]) <= POSITION_BOUND_M
        assert abs(wrap_angle(pose.yaw - np.arctan2(T_tag[1, 0], T_tag[0, 0]))) <= YAW_BOUND_RAD


def test_a_wrong_survey_entry_shows_in_its_residual(scene):
    _, intrinsics, image = scene
    moved = [SurveyedTag(4, 0.05, 0.0, 0.5, 0.15) if t.tag_id == 4 else t for t in SURVEY]  # 5 cm off
    with pytest.raises(CalibrationRefused, match=r"worst: tag 4, [2-9]\.\d cm from its surveyed place"):
        calibrate_extrinsics(image, intrinsics, moved)  # refused (nothing written), naming the tag


def test_refuses_too_few_surveyed_tags(scene):
    _, intrinsics, image = scene
    with pytest.raises(CalibrationRefused, match=r"2 surveyed tag\(s\) seen \(\[0, 1\]\); at least 3"):
        calibrate_extrinsics(image, intrinsics, SURVEY[:2])


def test_survey_file_errors(tmp_path):
    path = tmp_path / "survey.yaml"
    path.write_text(yaml.safe_dump([{"id": 0, "x": 0, "y": 0, "yaw": 0}]))
    with pytest.raises(ConfigError, match=r"survey.yaml\[0\]: missing key 'size' \(or give --tag-size\)"):
        load_survey(path)
    assert load_survey(path, 0.1)[0].size == 0.1
    path.write_text(yaml.safe_dump([{"id": 0, "x": 0, "y": "north", "yaw": 0, "size": 0.1}]))
    with pytest.raises(ConfigError, match=r"survey.yaml line 4: \[0\].y: expected a number, got a string"):
        load_survey(path)


def test_cli_writes_pose_into_calibration_with_overwrite(tmp_path, scene, capsys):
    truth, intrinsics, image = scene
    cam = tmp_path / "north.yaml"
    save_calibration(cam, intrinsics)
    before = cam.read_text()
    cv2.imwrite(str(tmp_path / "north.png"), image)
    survey = [{"id": t.tag_id, "x": t.x, "y": t.y, "yaw": t.yaw} for t in SURVEY]
    (tmp_path / "survey.yaml").write_text(yaml.safe_dump(survey))
    argv = ["calibrate", "extrinsics", "--image", str(tmp_path / "north.png"), "--intrinsics", str(cam),
            "--survey", str(tmp_path / "survey.yaml"), "--tag-size", "0.15", "--plot", str(tmp_path / "seen.png"), "--json"]
    assert main(argv) == 2  # the pose goes into the intrinsics file: that is overwriting it
    assert "use --overwrite" in capsys.readouterr().err and cam.read_text() == before
    assert main([*argv, "--overwrite"]) == 0
    report = json.loads(capsys.readouterr().out)
    assert sorted(report["tags"]) == ["0", "1", "2", "3", "4"]
    assert max(t["floor_error_m"] for t in report["tags"].values()) <= POSITION_BOUND_M
    written = load_calibration(cam)
    np.testing.assert_allclose(written.camera_matrix, intrinsics.camera_matrix)
    np.testing.assert_allclose(written.require_pose()[:3, 3], truth.require_pose()[:3, 3], atol=0.03)
    assert cv2.imread(str(tmp_path / "seen.png")).shape[:2] == image.shape


@pytest.mark.parametrize("kind", ["white", "black", "noise"])
def test_an_image_without_tags_is_refused_in_one_line(tmp_path, scene, capsys, kind):
    """White, black and noise images crashed in the edge refinement's remap with a traceback."""
    _, intrinsics, image = scene
    h, w = image.shape[:2]
    blank = {"white": np.full((h, w), 255, np.uint8), "black": np.zeros((h, w), np.uint8),
             "noise": np.random.default_rng(0).integers(0, 256, (h, w)).astype(np.uint8)}[kind]
    assert TagDetector().detect(blank) == []
    cam = tmp_path / "north.yaml"
    save_calibration(cam, intrinsics)
    cv2.imwrite(str(tmp_path / "floor.png"), blank)
    (tmp_path / "survey.yaml").write_text(yaml.safe_dump([{"id": t.tag_id, "x": t.x, "y": t.y, "yaw": t.yaw} for t in SURVEY]))
    argv = ["calibrate", "extrinsics", "--image", str(tmp_path / "floor.png"), "--intrinsics", str(cam),
            "--survey", str(tmp_path / "survey.yaml"), "--tag-size", "0.15", "--overwrite"]
    assert main(argv) == 2
    err = capsys.readouterr().err
    assert "0 surveyed tag(s) seen" in err and "Traceback" not in err and len(err.strip().splitlines()) == 1
