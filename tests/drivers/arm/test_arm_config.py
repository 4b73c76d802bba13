"""The arm config YAML: checked, with errors that name the file and the key; written without losing the old one."""

from __future__ import annotations

from pathlib import Path

import pytest
import yaml

from m3lab.drivers.crustcrawler.config import config_to_dict, default_config, load_config, save_config
from m3lab.errors import ConfigError


def _write(tmp_path: Path, data: dict) -> Path:
    path = tmp_path / "arm.yaml"
    path.write_text(yaml.safe_dump(data))
    return path


def test_defaults_follow_the_issue_and_say_they_are_unmeasured(tmp_path: Path) -> None:
    cfg = default_config()
    assert cfg.servo_ids == [1, 2, 3, 4, 5, 6]
    assert all(j.sign == 1 and j.offset_rad == 0.0 for j in (*cfg.joints, cfg.gripper))
    assert (cfg.links.shoulder_height, cfg.links.upper_arm, cfg.links.tool) == (0.08, 0.18, 0.07)
    path = tmp_path / "arm.yaml"
    save_config(cfg, path)
    assert "not measured" in path.read_text()
    assert load_config(path) == cfg.__class__(**{**cfg.__dict__, "source": str(path)})


@pytest.mark.parametrize(
    "edit, message",
    [
        (lambda d: d.pop("links_m"), "line 1: links_m: missing key"),
        (lambda d: d["links_m"].update(upper_arm=-0.1), r"line \d+: links_m.upper_arm: expected a number > 0"),
        (lambda d: d["joints"][2].update(sign=2), r"joints\[2\].sign: invalid enum value 2"),
        (lambda d: d["joints"][0].update(id=300), r"joints\[0\].id: expected a whole number <= 253"),
        (lambda d: d["gripper"].update(id=1), "servo ids must be distinct"),
        (lambda d: d["joints"][1].update(limits_rad=[1.0, -1.0]), "lower 1.0 must be below upper"),
        (lambda d: d["joints"][1].update(offset_rad=1.5), "outside its \\+-150 deg range"),
        (lambda d: d["joints"][3].update(axis=[1, 0, 0]), r"joints\[3\] \(wrist_pitch\).axis: the kinematics solve"),
        (lambda d: d["joints"].pop(), "joints: expected a list of length >= 5"),
        (lambda d: d.update(colour="red"), "colour: unknown key"),
        (lambda d: d["links_m"].update(tool=float("inf")), "links_m.tool: expected a finite number"),
        (lambda d: d["joints"][1].update(offset_rad=float("nan")), r"joints\[1\].offset_rad: expected a finite number"),
        (lambda d: d.update(baudrate="fast"), "baudrate: expected a whole number, got a string"),
    ],
)
def test_bad_configs_name_file_and_key(tmp_path: Path, edit, message: str) -> None:  # type: ignore[no-untyped-def]
    data = config_to_dict(default_config())
    edit(data)
    path = _write(tmp_path, data)
    with pytest.raises(ConfigError, match=message) as info:
        load_config(path)
    assert str(path) in str(info.value)


def test_save_replaces_in_one_step(tmp_path: Path) -> None:
    path = tmp_path / "arm.yaml"
    save_config(default_config(), path)
    save_config(default_config().with_offsets({"base_yaw": 0.1}), path)
    assert sorted(p.name for p in tmp_path.iterdir()) == ["arm.yaml"]
    assert load_config(path).joints[0].offset_rad == pytest.approx(0.1)
