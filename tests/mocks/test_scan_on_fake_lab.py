"""The scanning robot's scan end to end on the simulated lab: `m3lab behave scan` in its own process
drives the fake lab's Create round the structure in the World, reads the served Kinect through the
lab file's kinect+tcp:// URL, and the real inspection finds exactly the tiles the World lacks."""

from __future__ import annotations

import json
import os
import subprocess
import sys
from pathlib import Path

import pytest
import yaml

from m3lab.labconfig import load_lab_config
from m3lab.mocks.fake_lab import FakeLab

REPO = Path(__file__).resolve().parents[2]
MISSING = (8, 14)


@pytest.mark.slow
def test_behave_scan_on_the_fake_lab_finds_the_missing_tiles(tmp_path):
    doc = yaml.safe_load((REPO / "examples" / "lab.yaml").read_text())
    doc["structure"]["pose"] = [0.0, 0.0, 0.0]  # behave scan takes the structure in the world frame
    doc.pop("network")
    doc["caches"] = []
    starts = {"m3-1": [-1.2, -1.0, 0.0], "m3-2": [1.2, -1.0, 0.0], "scanner": [1.0, 0.0, 3.1416]}
    for robot in doc["robots"]:
        robot["start_pose"] = starts[robot["id"]]
    (tmp_path / "lab.yaml").write_text(yaml.safe_dump(doc))
    with FakeLab(load_lab_config(tmp_path / "lab.yaml"), tmp_path / "sim") as sim:
        for tile_id in range(3, 15):
            if tile_id not in MISSING:
                planned = sim.world.planned(tile_id)
                sim.world.add_tile(planned.type.name, planned.position, planned.yaw, "standing", tile_id)
        path = sim.write(tmp_path / "sim.yaml")
        argv = [sys.executable, "-m", "m3lab.cli.main", "behave", "scan", "--lab", str(path), "--robot", "scanner",
                "--start", "1.0,0.0,3.1416", "--structure", "testbed", "--tiles", "3-14", "--seen", "1,2", "--json"]
        done = subprocess.run(argv, capture_output=True, text=True, timeout=600, env={**os.environ, "PYTHONPATH": str(REPO)})
    assert done.returncode == 0, done.stderr[-2000:]
    result = json.loads(done.stdout)
    assert sorted(result["missing"]) == list(MISSING)
    assert result["undetermined"] == [] and result["views_left_out"] == []
