"""The lab config and camera calibration files: checked, with errors naming file and key."""

from __future__ import annotations

import copy

import numpy as np
import pytest
import yaml

from m3lab.drivers.overhead_cams.calibration_file import CameraCalibration, load_calibration, save_calibration
from m3lab.errors import ConfigError
from m3lab.labconfig import load_lab_config

GOOD_LAB = {
    "cameras": [{"name": "north", "device": 0, "calibration": "cams/north.yaml", "focus": 0, "exposure": 150}],
    "robots": [
        {"id": "m3-1", "tag_id": 0, "tag_size": 0.1, "tag_height": 0.42,
         "T_base_tag": [[1, 0, 0, 0.05], [0, 1, 0, 0], [0, 0, 1, 0.42], [0, 0, 0, 1]]},
    ],
    "floor": {"structure_pose": [1.0, 0.5, 0.0]},
}


def write(tmp_path, data, name="lab.yaml"):
    path = tmp_path / name
    path.write_text(yaml.safe_dump(data))
    return path


def test_good_lab_config(tmp_path):
    lab = load_lab_config(write(tmp_path, GOOD_LAB))
    assert lab.cameras[0].calibration == tmp_path / "cams/north.yaml"
    assert lab.cameras[0].exposure == 150.0 and lab.cameras[0].device == 0
    assert lab.robot_by_tag()[0].id == "m3-1"
    np.testing.assert_allclose(lab.robots[0].T_base_tag[:3, 3], [0.05, 0, 0.42])
    assert lab.floor.structure_pose == (1.0, 0.5, 0.0)


def broken(path: str, value):
    data = copy.deepcopy(GOOD_LAB)
    *parents, last = path.split(".")
    node = data
    for key in parents:
        node = node[int(key)] if key.isdigit() else node[key]
    if value is KeyError:
        del node[last]
    else:
        node[last] = value
    return data


@pytest.mark.parametrize(
    "path,value,message",
    [
        ("cameras", KeyError, "lab.yaml line 1: cameras: missing key"),
        ("cameras", [], "cameras: expected a list of length >= 1"),
        ("cameras.0.name", KeyError, "cameras[0].name: missing key"),
        ("robots.0.tag_id", 600, "robots[0].tag_id: expected a whole number <= 586"),
        ("robots.0.tag_size", -0.1, "robots[0].tag_size"),
        ("robots.0.T_base_tag", [[1, 0, 0], [0, 1, 0], [0, 0, 1]], "robots[0].T_base_tag: expected a list of length >= 4"),
        ("robots.0.T_base_tag", [[2, 0, 0, 0], [0, 1, 0, 0], [0, 0, 1, 0], [0, 0, 0, 1]], "is not a rotation"),
        ("robots.0.T_base_tag", [[1, 0, 0, 0], [0, 0, -1, 0], [0, 1, 0, 0], [0, 0, 0, 1]], "must lie flat"),
        ("robots.0.devices", {"create": "/dev/ttyUSB0"}, "robots[0].devices.create: expected object | null, got a string"),
        ("robots.0.role", "builder", "robots[0].role: invalid enum value 'builder'"),
        ("robots.0.tagid", 0, "robots[0].tagid: unknown key"),
        ("robots.0.create", "/dev/ttyUSB0", "robots[0].create: unknown key"),
        ("robots.0.tag_height", float("nan"), "robots[0].tag_height: expected a finite number"),
        ("coordinator", {"kept": True}, "coordinator: unknown key"),
        ("floor.structure_pose", [1, 2], "floor.structure_pose: expected a list of length 3, got 2"),
    ],
)
def test_bad_lab_config_names_file_and_key(tmp_path, path, value, message):
    with pytest.raises(ConfigError) as err:
        load_lab_config(write(tmp_path, broken(path, value)))
    assert message in str(err.value)
    assert str(tmp_path / "lab.yaml") in str(err.value)


def test_duplicate_tag_ids_are_refused(tmp_path):
    data = copy.deepcopy(GOOD_LAB)
    data["robots"].append(dict(data["robots"][0], id="m3-2"))
    with pytest.raises(ConfigError, match="same tag_id 0"):
        load_lab_config(write(tmp_path, data))


def test_calibration_round_trip(tmp_path):
    K = np.array([[1000.0, 0, 640], [0, 1001, 360], [0, 0, 1]])
    first = CameraCalibration((1280, 720), K, np.array([-0.1, 0.01, 0, 0, 0]))
    second = first.with_pose(np.diag([1.0, -1, -1, 1]))
    path = tmp_path / "cam.yaml"
    save_calibration(path, first)
    with pytest.raises(ConfigError, match=r"cam.yaml: missing key 'T_world_camera'"):
        load_calibration(path).require_pose()
    save_calibration(path, second)
    loaded = load_calibration(path)
    np.testing.assert_array_equal(loaded.camera_matrix, K)
    np.testing.assert_array_equal(loaded.T_world_camera, second.T_world_camera)


@pytest.mark.parametrize(
    "key,value,message",
    [
        ("camera_matrix", [[1000, 0, 640], [0, 1000, 360]], "camera_matrix: expected a list of length >= 3"),
        ("camera_matrix", [[float("nan"), 0, 640], [0, 1000, 360], [0, 0, 1]], "camera_matrix[0][0]: expected a finite number"),
        ("dist_coeffs", [0.1, float("inf"), 0, 0, 0], "dist_coeffs[1]: expected a finite number"),
        ("T_world_camera", [[1, 0, 0, float("nan")], [0, 1, 0, 0], [0, 0, 1, 0], [0, 0, 0, 1]], "T_world_camera[0][3]: expected a finite number"),
        ("focal", 3, "focal: unknown key"),
        ("camera_matrix", [[-5, 0, 640], [0, 1000, 360], [0, 0, 1]], "fx, fy > 0"),
        ("dist_coeffs", [0.1, 0.2, 0.3], "dist_coeffs: expected a list of length >= 4"),
        ("image_size", [1280.5, 720], "image_size[0]: expected a whole number, got a number"),
    ],
)
def test_bad_calibration_file(tmp_path, key, value, message):
    data = {"image_size": [1280, 720], "camera_matrix": [[1000, 0, 640], [0, 1000, 360], [0, 0, 1]], "dist_coeffs": [0, 0, 0, 0, 0]}
    data[key] = value
    path = write(tmp_path, data, "cam.yaml")
    with pytest.raises(ConfigError, match=rf"cam.yaml(\.| line \d+: ){key}"):
        load_calibration(path)
    with pytest.raises(ConfigError) as err:
        load_calibration(path)
    assert message in str(err.value)
