"""The simulated lab: every robot of examples/lab.yaml on devices served from one World.

A real `m3lab behave cycle` (its own process, the real drivers) on m3-2 fetches a real tile from
the cache and lays it on the structure's base, and the World shows it standing; then m3-1's URG,
through its own driver, sees m3-2 where the World says it is. Only the test reads the truth.
"""

from __future__ import annotations

import json
import math
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

from m3lab.drivers.urg_lrf.device import Urg
from m3lab.labconfig import load_lab_config
from m3lab.mocks.fake_lab import FakeLab
from m3lab.world.poses import compose

LAB = Path(__file__).resolve().parents[2] / "examples" / "lab.yaml"
CLI = [sys.executable, "-m", "m3lab.cli.main"]
BASE_FACE_X = 1.5 - 0.085          # examples/lab.yaml: the structure at (1.5, 1.0), its base 17 cm square


def test_a_robot_fetches_a_real_tile_and_lays_it_on_the_base_and_another_robot_sees_it(tmp_path):
    lab = load_lab_config(LAB)
    # the servos 16x (5 of 5 cycles done in bench_fake_lab): the arm's steps, and its exposure to a
    # loaded host's late replies, shorter; the wheels at 1x (dilated time multiplies a loaded host's
    # stalls: docs/simulated_lab.md, "Dilated time")
    with FakeLab(lab, tmp_path, speedup=16.0, wheel_speedup=1.0, sensors=False) as sim:
        path = sim.write(tmp_path / "sim.yaml")
        world = sim.world
        stock_before = [t for t in world.snapshot().tiles if t.state == "cache"]
        proc = subprocess.run([*CLI, "behave", "cycle", "--lab", str(path), "--robot", "m3-2", "--start", "0.3,0.8,0",
                               "--structure-approach", "0.9,1.0,0", "--json"], capture_output=True, text=True, timeout=240)
        assert proc.returncode == 0, proc.stderr
        assert json.loads(proc.stdout)["done"]
        snap = world.snapshot()
        laid = [t for t in snap.tiles if t.state == "standing" and t.id is None]
        assert len(laid) == 1, snap.tiles
        tile = laid[0]
        assert tile.type == "square" and tile.centre[2] == pytest.approx(0.04 + 0.02)   # on the base's top
        assert tile.centre[0] == pytest.approx(BASE_FACE_X + 0.04, abs=0.015)           # 4 cm behind its face
        assert tile.centre[1] == pytest.approx(1.0, abs=0.015)
        assert world.releases[-1].robot_id == "m3-2" and world.releases[-1].state == "standing"
        cache_a = [t for t in snap.tiles if t.state == "cache" and t.cache == "cache-a"]
        assert len(cache_a) == 1 and len(stock_before) == 2                              # restocked
        assert snap.standing_ids() == {1, 2}                                             # the base is untouched

        # m3-1's laser, through its own driver, sees m3-2's round body where the World has it
        body, mount = world.robot_pose("m3-1"), lab.robot("m3-1").laser_mount
        laser = compose(body, mount)
        other = world.robot_pose("m3-2")
        bearing = math.atan2(other[1] - laser[1], other[0] - laser[0]) - laser[2]
        expected = math.hypot(other[0] - laser[0], other[1] - laser[1]) - world.robots["m3-2"].radius_m
        with Urg(sim.urls["m3-1.urg"], sync_clock=False) as urg:
            scan = urg.scan()
        k = int(np.argmin(np.abs(scan.angles - bearing)))
        assert scan.ranges[k] == pytest.approx(expected, abs=0.02)


def test_fake_lab_writes_a_checked_lab_file_and_prints_one_json_line(tmp_path):
    out = tmp_path / "sim.yaml"
    proc = subprocess.run([*CLI, "fake", "lab", "--lab", str(LAB), "--out", str(out), "--timeout-s", "0.5",
                           "--no-sensors", "--log", str(tmp_path / "events.jsonl")],
                          capture_output=True, text=True, timeout=120)
    assert proc.returncode == 0, proc.stderr
    line = json.loads(proc.stdout.splitlines()[0])
    assert line["lab"] == str(out)
    assert set(line["devices"]) == {"m3-1.create", "m3-1.urg", "m3-1.arm", "m3-2.create", "m3-2.urg", "m3-2.arm",
                                    "scanner.create"}
    assert all(p.startswith("/dev/pts/") for p in line["ptys"].values())
    sim = load_lab_config(out)
    assert sim.allow_motion
    assert sim.robot("m3-1").devices.urg.url == line["devices"]["m3-1.urg"]
    assert sim.robot("scanner").devices.kinect is None          # not served: never the real kinect://0
    assert sim.robot("m3-2").start_pose == (0.3, 0.8, 0.0)      # its park pose: where the World put it
    again = subprocess.run([*CLI, "fake", "lab", "--lab", str(LAB), "--out", str(out), "--timeout-s", "0.5"],
                           capture_output=True, text=True, timeout=120)
    assert again.returncode == 2 and len(again.stderr.strip().splitlines()) == 1 and "exists" in again.stderr


def test_a_lab_robot_with_nowhere_to_stand_is_refused_in_one_line(tmp_path):
    text = LAB.read_text().replace("  m3-2: [0.3, 0.8, 0.0]\n", "")
    bad = tmp_path / "lab.yaml"
    bad.write_text(text)
    proc = subprocess.run([*CLI, "fake", "lab", "--lab", str(bad), "--out", str(tmp_path / "sim.yaml"),
                           "--timeout-s", "0.5"], capture_output=True, text=True, timeout=120)
    assert proc.returncode == 2, proc.stderr
    assert proc.stderr.count("\n") == 1 and "m3-2 has no start_pose and no park pose" in proc.stderr


@pytest.mark.parametrize("flags, message", [
    (["--take-away", "1@3"], "placed beforehand"),
    (["--take-away", "99@3"], "not a tile of 'testbed'"),
    (["--take-away", "random:x"], "random:N"),
    (["--tags", "/nonexistent/tags"], "no such folder"),
    (["--speedup", "0"], "--speedup"),
])
def test_bad_flags_are_refused_in_one_line_before_anything_is_served(tmp_path, flags, message):
    out = tmp_path / "sim.yaml"
    proc = subprocess.run([*CLI, "fake", "lab", "--lab", str(LAB), "--out", str(out), "--timeout-s", "0.5",
                           "--no-sensors", *flags], capture_output=True, text=True, timeout=120)
    assert proc.returncode == 2 and proc.stderr.count("\n") == 1 and message in proc.stderr, proc.stderr
    assert not out.exists() and proc.stdout == ""
