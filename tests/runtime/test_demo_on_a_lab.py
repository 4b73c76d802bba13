"""`m3lab demo --lab LAB`: the demo's experiment on a lab of its own, with no simulated lab started
by the demo. The lab here is a simulated one started by the test (its router and `m3lab fake lab`,
no robot process), standing in for a real lab: the demo starts the robot processes and the
localizer on the lab's file, and knows nothing of the truth."""

from __future__ import annotations

import json
import subprocess
import time
from pathlib import Path

import pytest
import yaml

from m3lab.labconfig import load_lab_config, with_absolute_paths
from m3lab.runtime.demo import DEMO_WHEEL_SPEEDUP, EXAMPLE_LAB, lab_with_robots
from m3lab.runtime.simlab import CLI, LabProcesses, SimulatedLab


def test_a_lab_file_written_elsewhere_keeps_its_paths(tmp_path: Path) -> None:
    lab = tmp_path / "lab"
    lab.mkdir()
    doc = yaml.safe_load(EXAMPLE_LAB.read_text())
    doc["network"] = {"key_file": "keys/lab.key"}
    doc["robots"][0]["devices"]["arm"]["config"] = "arm.yaml"
    doc["structure"] = {"file": "structures/mine.yaml", "pose": [1.5, 1.0, 0.0]}
    moved = with_absolute_paths(doc, lab)
    assert moved["network"]["key_file"] == str(lab / "keys" / "lab.key")
    assert moved["robots"][0]["devices"]["arm"]["config"] == str(lab / "arm.yaml")
    assert moved["structure"]["file"] == str(lab / "structures" / "mine.yaml")
    assert all(Path(c["calibration"]).is_absolute() for c in moved["cameras"])
    built_in = with_absolute_paths({"structure": {"file": "testbed"}}, lab)
    assert built_in["structure"]["file"] == "testbed"


def test_fewer_robots_of_a_lab_elsewhere_still_find_its_files(tmp_path: Path) -> None:
    one = lab_with_robots(EXAMPLE_LAB, 1, tmp_path)
    lab = load_lab_config(one)
    assert [r.id for r in lab.robots] == ["m3-1", "scanner"]
    # the calibrations the lab file names, from its own folder (the simulated lab renders its own)
    assert [c.calibration for c in lab.cameras] == [EXAMPLE_LAB.parent / "cams" / f"{n}.yaml" for n in ("north", "south")]


@pytest.mark.slow
def test_the_demo_runs_on_a_lab_it_did_not_start(tmp_path: Path) -> None:
    """Minutes: the testbed built by the robot processes the demo starts on the lab's file."""
    with SimulatedLab(EXAMPLE_LAB, tmp_path / "lab", speedup=8, wheel_speedup=DEMO_WHEEL_SPEEDUP, robots=[]) as lab:
        assert lab.robot_processes == 0
        # the lab's tags are rendered and its robots' time runs 4x: OpenCV's detector, as the demo's
        # simulated lab has (with AprilTag 3 the localizer gave a sixth as many poses, and m3-2 lost a cache)
        done = subprocess.run([*CLI, "demo", "--lab", str(lab.sim_lab), "--out", str(tmp_path / "demo"), "--json",
                               "--detector", "opencv"],
                              capture_output=True, text=True, timeout=1500)
        assert done.returncode == 0, done.stderr[-3000:]
    result = json.loads(done.stdout.splitlines()[-1])
    assert result["completed"] and result["placed"] == result["structure_size"] == 12
    assert result["placed_by"] == "run log" and result["robot_processes"] == 3
    assert result["violations"] == 0 and result["taken_away"] is None and result["placement_error_max_m"] is None
    assert Path(result["recording"]).is_file() and Path(result["report"]).is_file()
    world = [json.loads(x) for x in (tmp_path / "lab" / "world.jsonl").read_text().splitlines()]
    standing = {e["tile_id"] for e in world if e.get("event") == "Release" and e["state"] == "standing"}
    assert standing >= set(range(3, 15)), f"tiles standing by the truth: {sorted(standing)}"
    assert (tmp_path / "demo" / "localizer.jsonl").stat().st_size > 0   # the demo's localizer ran on the lab's cameras


def test_sigterm_ends_the_lab_processes_it_holds(tmp_path: Path) -> None:
    """`m3lab demo` killed with SIGTERM left its robot processes, fake lab and `m3lab run` running:
    the `with` block now ends on SIGTERM as on SIGINT, and ends what it started."""
    import os
    import signal
    import sys

    class Sleepers(LabProcesses):
        def start_processes(self, lab_file: Path) -> None:
            for name in ("a", "b"):
                self.procs[name] = subprocess.Popen([sys.executable, "-c", "import time; time.sleep(60)"])

    before = signal.getsignal(signal.SIGTERM)
    lab = Sleepers(EXAMPLE_LAB, tmp_path)
    with pytest.raises(SystemExit) as stop:
        with lab:
            os.kill(os.getpid(), signal.SIGTERM)
            time.sleep(5)   # the signal lands here
    assert stop.value.code == 128 + signal.SIGTERM
    assert all(p.poll() is not None for p in lab.procs.values())
    assert signal.getsignal(signal.SIGTERM) is before
