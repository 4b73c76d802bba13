"""`m3lab behave ... --lab LAB --robot ID`: the flags that repeat the lab file take their defaults from it."""

from __future__ import annotations

import argparse
import json
import subprocess
import sys
from pathlib import Path

import pytest
import yaml

from m3lab.cli.lab_defaults import fill_from_lab
from m3lab.cli.main import build_parser, main

CLI = [sys.executable, "-m", "m3lab.cli.main"]
EYE = [[1, 0, 0, 0], [0, 1, 0, 0], [0, 0, 1, 0.4], [0, 0, 0, 1]]


def write_lab(path: Path, create: str, urg: str, arm: str = "/dev/m3lab-arm-1") -> Path:
    lab = {"cameras": [{"name": "c", "device": 0, "calibration": "c.yaml"}],
           "robots": [{"id": "m3-1", "tag_id": 0, "tag_size": 0.1, "tag_height": 0.4, "T_base_tag": EYE,
                       "devices": {"create": {"url": create, "model": "create1"}, "urg": {"url": urg},
                                   "arm": {"url": arm, "config": "arms/m3-1.yaml"}},
                       "mounts": {"laser": [0.11, 0.01, 0.0]}},
                      {"id": "scanner", "role": "scanning", "tag_id": 2, "tag_size": 0.1, "tag_height": 0.4,
                       "T_base_tag": EYE, "devices": {"create": {"url": "/dev/c3", "model": "create2"},
                                                      "kinect": {"url": "kinect://1"}},
                       "mounts": {"kinect": {"z_m": 0.6, "pitch_rad": 0.5}}}],
           "caches": [{"id": "a", "pose": [0, 2, 0], "tile_type": "square", "approach": [0.45, 2.0, 3.0]}]}
    path.write_text(yaml.safe_dump(lab))
    return path


def parsed(*argv: str) -> argparse.Namespace:
    args = build_parser().parse_args(["behave", *argv])
    from m3lab.cli.commands.behave import _builtin_defaults

    fill_from_lab(args, _builtin_defaults(), environ={"M3LAB_PORT_URG": "/dev/from-env", "M3LAB_PORT_ARM": "/dev/arm-env"})
    return args


def test_the_lab_file_fills_what_the_command_line_leaves_out(tmp_path: Path) -> None:
    lab = str(write_lab(tmp_path / "lab.yaml", "/dev/c1", "/dev/u1"))
    args = parsed("cycle", "--lab", lab, "--robot", "m3-1", "--start", "0,0,0", "--urg", "/dev/given")
    assert (args.create, args.urg, args.arm, args.model) == ("/dev/c1", "/dev/given", "/dev/m3lab-arm-1", "create1")
    assert args.laser_mount == "0.11,0.01,0" and args.cache_approach == "0.45,2,3"
    assert args.arm_config == str(tmp_path / "arms" / "m3-1.yaml")
    args = parsed("scan", "--lab", lab, "--robot", "scanner", "--start", "0,0,0", "--structure", "testbed", "--tiles", "3")
    assert (args.create, args.kinect, args.model) == ("/dev/c3", "kinect://1", "create2")
    assert args.kinect_mount == "0.1,0,0.6,28.6479"  # x, y from the schema's defaults; pitch in degrees


def test_without_a_lab_the_environment_then_the_builtin_defaults(tmp_path: Path) -> None:
    args = parsed("cycle", "--start", "0,0,0")
    assert (args.create, args.urg, args.arm, args.model) == (None, "/dev/from-env", "/dev/arm-env", "create1")
    assert args.laser_mount == "0.12,0,0" and args.cache_approach == "0.8,0.8,0"
    lab = str(write_lab(tmp_path / "lab.yaml", "/dev/c1", "/dev/u1"))
    args = parsed("cycle", "--lab", lab, "--start", "0,0,0")  # a lab without --robot: its motion settings only
    assert args.create is None and args.urg == "/dev/from-env"


def test_an_unknown_robot_is_one_line_exit_2(tmp_path: Path, capsys) -> None:  # type: ignore[no-untyped-def]
    lab = str(write_lab(tmp_path / "lab.yaml", "/dev/c1", "/dev/u1"))
    assert main(["behave", "align", "--lab", lab, "--robot", "m3-7"]) == 2
    err = capsys.readouterr().err
    assert "'m3-7': no such robot" in err and len(err.strip().splitlines()) == 1


def test_align_on_the_fake_robot_with_its_ports_from_the_lab_file(tmp_path: Path) -> None:
    fake = subprocess.Popen([*CLI, "fake", "robot", "--start=0.4,0.8,0.1"], stdout=subprocess.PIPE,
                            stderr=subprocess.DEVNULL, text=True)
    try:
        paths = json.loads(fake.stdout.readline())
        lab = write_lab(tmp_path / "lab.yaml", paths["create"], paths["urg"], paths["arm"])
        done = subprocess.run([*CLI, "behave", "align", "--lab", str(lab), "--robot", "m3-1", "--target-m", "0.4",
                               "--json"], capture_output=True, text=True, timeout=120)
    finally:
        fake.terminate()
        fake.wait(10)
    assert done.returncode == 0, done.stderr
    assert json.loads(done.stdout)["aligned"]
