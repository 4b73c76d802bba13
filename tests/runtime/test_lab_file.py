"""The lab file: examples/lab.yaml loads through the schema; the issue's typos are refused by line and key."""

from __future__ import annotations

from pathlib import Path

import pytest
import yaml

from m3lab.errors import ConfigError
from m3lab.labconfig import load_lab_config
from m3lab.runtime.motion import motion_settings

REPO = Path(__file__).resolve().parents[2]
EXAMPLE = REPO / "examples" / "lab.yaml"


def test_the_example_lab_loads_through_the_schema() -> None:
    lab = load_lab_config(EXAMPLE)
    assert [r.id for r in lab.robots] == ["m3-1", "m3-2", "scanner"]
    assert [r.role for r in lab.robots] == ["assembly", "assembly", "scanning"]
    ids = lab.robot_ids()
    assert ids.assembly == ("m3-1", "m3-2") and ids.scanner == "scanner"
    m3 = lab.robot("m3-1")
    assert m3.devices.create.url == "/dev/m3lab-create-1" and m3.devices.urg.model == "URG-04LX-UG01"
    assert m3.laser_mount == (0.12, 0.0, 0.0) and m3.start_pose == (0.5, 0.5, 0.0)
    assert lab.robot("scanner").devices.kinect.url == "kinect://0"
    assert lab.robot("scanner").kinect_mount.z_m == 0.55
    assert [c.id for c in lab.caches] == ["cache-a", "cache-b"] and lab.caches[0].approach == (0.45, 2.0, 3.1416)
    assert set(lab.park_poses) == {"m3-1", "m3-2", "scanner"}
    assert lab.structure.file == "testbed" and lab.floor.structure_pose == (1.5, 1.0, 0.0)
    assert lab.network.prefix == "m3lab" and lab.network.endpoints == ["tcp/192.168.1.10:7447"]
    assert not lab.allow_motion
    limits = motion_settings(EXAMPLE, environ={}).limits
    assert (limits.wheel_speed_mps, limits.wheel_accel_mps2, limits.arm_speed_radps) == (0.3, 0.5, 1.5)
    with pytest.raises(ConfigError, match="'m3-9': no such robot"):
        lab.robot("m3-9")


def test_an_old_lab_file_still_loads(tmp_path: Path) -> None:
    """The first lab files had cameras, robots as tags and the floor only."""
    old = {"cameras": [{"name": "c", "device": 0, "calibration": "c.yaml"}],
           "robots": [{"id": "m3-1", "tag_id": 0, "tag_size": 0.1, "tag_height": 0.4, "T_base_tag": _eye(0.4)}],
           "floor": {"structure_pose": [1.0, 0.5, 0.0]}}
    path = tmp_path / "old.yaml"
    path.write_text(yaml.safe_dump(old))
    lab = load_lab_config(path)
    assert lab.floor.structure_pose == (1.0, 0.5, 0.0) and lab.robots[0].role == "assembly"
    assert lab.robots[0].devices.create is None and lab.structure is None and not lab.allow_motion


def _eye(z: float) -> list[list[float]]:
    return [[1, 0, 0, 0], [0, 1, 0, 0], [0, 0, 1, z], [0, 0, 0, 1]]


def _example_with(tmp_path: Path, old: str, new: str) -> Path:
    text = EXAMPLE.read_text()
    assert old in text
    path = tmp_path / "lab.yaml"
    path.write_text(text.replace(old, new, 1))
    return path


@pytest.mark.parametrize("old, new, message", [
    ("    tag_id: 0 ", "    tagid: 0 ", r"line \d+: robots\[0\].tagid: unknown key"),
    ("    role: assembly\n    devices:", "    role: assembly\n    create: /dev/ttyUSB0\n    devices:",
     r"line \d+: robots\[0\].create: unknown key"),
    ("urg: {url: /dev/m3lab-urg-1, model: URG-04LX-UG01}", "urg: {url: /dev/m3lab-urg-1, modle: x}",
     r"robots\[0\].devices.urg.modle: unknown key"),
    ("create: {url: /dev/m3lab-create-1, model: create1}", "create: {url: /dev/m3lab-create-1, model: roomba}",
     r"robots\[0\].devices.create.model"),
    ("role: scanning", "role: scanner", r"robots\[2\].role"),
    ("speeds: {drive_mps: 0.10", "speeds: {drive_mps: 2.0", r"robots\[0\].speeds.drive_mps"),
    ("start_pose: [0.5, 0.5, 0.0]", "start_pose: [0.5, .nan, 0.0]", r"robots\[0\].start_pose\[1\]: expected a finite number"),
    ("  m3-2: [0.3, 0.8, 0.0]", "  m3-7: [0.3, 0.8, 0.0]", r"park_poses.m3-7: no robot has this id"),
    ("tile_type: square, approach: [0.45, 2.0", "tile_type: square, aproach: [0.45, 2.0", r"caches\[0\].aproach: unknown key"),
    ("prefix: m3lab ", "prefix: m3lab/** ", r"network.prefix"),
    ("endpoints: [tcp/192.168.1.10:7447]", "endpoints: [192.168.1.10]", r"network.endpoints\[0\]"),
    ("allow_motion: false", "allow_motion: yes please", r"allow_motion: expected true or false"),
    ("  wheel_speed_mps: 0.3", "  wheel_speed_mps: 2.0", r"motion_limits.wheel_speed_mps"),
    ("  - id: m3-2\n    role: assembly", "  - id: m3-2\n    role: scanning", r"one scanning robot at most"),
    ("  - id: m3-2\n", "  - id: m3-1\n", r"same id 'm3-1'"),
])
def test_a_wrong_key_or_value_is_one_line_naming_file_line_and_key(tmp_path: Path, old: str, new: str,
                                                                   message: str) -> None:
    with pytest.raises(ConfigError, match=message) as caught:
        load_lab_config(_example_with(tmp_path, old, new))
    assert str(caught.value).startswith(str(tmp_path / "lab.yaml")) and "\n" not in str(caught.value)


def test_the_structure_pose_is_said_once(tmp_path: Path) -> None:
    path = _example_with(tmp_path, "structure:\n", "floor: {structure_pose: [0, 0, 0]}\nstructure:\n")
    with pytest.raises(ConfigError, match="keep one"):
        load_lab_config(path)


def test_paths_are_relative_to_the_lab_file(tmp_path: Path) -> None:
    path = _example_with(tmp_path, "config: null", "config: arms/m3-1.yaml")
    path.write_text(path.read_text().replace("key_file: /etc/m3lab/lab.key", "key_file: lab.key")
                    .replace("file: testbed", "file: structures/testbed.yaml"))
    lab = load_lab_config(path)
    assert lab.robot("m3-1").arm_config == tmp_path / "arms" / "m3-1.yaml"
    assert lab.key_file == tmp_path / "lab.key"
    assert lab.structure.file == str(tmp_path / "structures" / "testbed.yaml")
