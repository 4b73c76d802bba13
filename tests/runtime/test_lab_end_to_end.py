"""Issue 14's end-to-end test: `m3lab fake lab`, one `m3lab robot` per robot and `m3lab run`, each
its own OS process, over Zenoh on loopback (m3lab.runtime.simlab), on examples/lab.yaml (two
assembly robots and the scanning robot, the testbed structure).

The fast test goes through the operator's whole path with the real robot processes without
waiting for a build (one fetch-and-place is about 40 s of simulated driving): presence, Assign
and Start confirmed by the robots, an estop confirmed by all three, the run ending without a
summary, and the resumed run's Assign (which lifts the estop latch) confirmed and started. The
slow tests build the testbed on examples/demo-lab.yaml (the robots' drives apart), and with a tile
taken away during the build, which the scanning robot's real inspection on the rendered Kinect must
find and a robot rebuild (on the scanning robot's word: an M3 robot's laser cannot look at a spot
above the floor, m3lab.coordinator.correction.Check).
"""

from __future__ import annotations

import json
import subprocess
import threading
import time
from pathlib import Path

import pytest

from m3lab.labconfig import load_lab_config
from m3lab.runtime.demo import DEMO_WHEEL_SPEEDUP
from m3lab.runtime.operator import estop_robots
from m3lab.runtime.simlab import CLI, SimulatedLab

EXAMPLE = Path(__file__).parents[2] / "examples" / "lab.yaml"


def run(lab: SimulatedLab, *args: str, timeout_s: float) -> subprocess.CompletedProcess:
    return subprocess.run([*CLI, "run", "--lab", str(lab.sim_lab), *args], capture_output=True, text=True,
                          timeout=timeout_s)


def test_run_estop_and_resume_with_the_real_robot_processes(tmp_path: Path) -> None:
    with SimulatedLab(EXAMPLE, tmp_path, speedup=8) as lab:
        log = tmp_path / "run.jsonl"
        box: dict = {}

        def operator() -> None:
            box["run"] = run(lab, "--log", str(log), "--timeout-s", "120", timeout_s=400)
        thread = threading.Thread(target=operator)
        thread.start()
        deadline = time.monotonic() + 200
        while not (log.exists() and '"message"' in log.read_text()):   # the agents talk: the run is on
            lab.check_alive()
            assert time.monotonic() < deadline, "the run never started"
            time.sleep(0.2)
        states = estop_robots(load_lab_config(lab.sim_lab), timeout_s=10)
        assert states == {"m3-1": "estopped", "m3-2": "estopped", "scanner": "estopped"}
        thread.join(60)
        done = box["run"]
        assert done.returncode == 1 and "did not complete" in done.stderr and "--resume" in done.stderr, done.stderr
        assert "summary" not in log.read_text()
        # resume: the robots take the new Assign (resume lifts the estop latch) and start again
        box.clear()

        def resumed() -> None:
            box["run"] = run(lab, "--resume", "--log", str(log), "--timeout-s", "120", timeout_s=400)
        thread = threading.Thread(target=resumed)
        thread.start()
        settings = json.loads(log.read_text().splitlines()[0])["settings"]
        lines_before = len(log.read_text().splitlines())
        deadline = time.monotonic() + 200
        while len(log.read_text().splitlines()) <= lines_before:
            lab.check_alive()
            assert time.monotonic() < deadline, "the resumed run never started"
            time.sleep(0.2)
        assert estop_robots(load_lab_config(lab.sim_lab), timeout_s=10) == states
        thread.join(60)
        assert box["run"].returncode == 1
    assert settings["runner"] == "lab" and settings["robot_ids"] == {"assembly": ["m3-1", "m3-2"], "scanner": "scanner"}


DEMO_LAB = Path(__file__).parents[2] / "examples" / "demo-lab.yaml"


@pytest.mark.slow
def test_the_testbed_is_built_on_the_demo_lab(tmp_path: Path) -> None:
    """Minutes of wall time: 12 fetch-and-place cycles on two robots that share the structure's one
    face, plus the scanning robot's patrols (it holds the faces' zones meanwhile), in the demo's
    dilated time (about 20 minutes at 1x)."""
    with SimulatedLab(DEMO_LAB, tmp_path, speedup=8, wheel_speedup=DEMO_WHEEL_SPEEDUP, localizer=True) as lab:
        log = tmp_path / "run.jsonl"
        done = run(lab, "--log", str(log), "--json", "--timeout-s", "180", timeout_s=3000)
        assert done.returncode == 0, done.stderr[-3000:]
    result = json.loads(done.stdout)
    assert result["completed"] and result["built_once"]
    world = [json.loads(x) for x in (tmp_path / "world.jsonl").read_text().splitlines()]
    standing = {e["tile_id"] for e in world if e.get("event") == "Release" and e["state"] == "standing"}
    assert standing >= set(range(3, 15)), f"tiles standing by the truth: {sorted(standing)}"
    assert not [e for e in world if e.get("event") == "Collision"]
    verify = subprocess.run([*CLI, "replay", "--verify", str(log)], capture_output=True, text=True, timeout=120)
    assert verify.returncode == 0, verify.stdout + verify.stderr


@pytest.mark.slow
def test_a_tile_taken_away_is_found_and_rebuilt(tmp_path: Path) -> None:
    taken_at_s = 120 / DEMO_WHEEL_SPEEDUP   # 120 s of the robots' own time: after tile 3 and 7 are seen
    with SimulatedLab(DEMO_LAB, tmp_path, speedup=8, wheel_speedup=DEMO_WHEEL_SPEEDUP, take_away=f"3@{taken_at_s:g}",
                      localizer=True) as lab:
        log, recording = tmp_path / "run.jsonl", tmp_path / "run.mcap"
        done = run(lab, "--log", str(log), "--json", "--timeout-s", "180", "--record", str(recording),
                   "--truth", str(tmp_path / "truth.jsonl"), timeout_s=3000)
        assert done.returncode == 0, done.stderr[-3000:]
    result = json.loads(done.stdout)
    assert result["completed"] and result["built_once"] and result["placed"] == 12
    assert result["missing_detected"] >= 1 and result["tiles_reawarded"] >= 1
    assert result["order_violations"] == 0
    from mcap.reader import make_reader

    with recording.open("rb") as f:
        summary = make_reader(f).get_summary()
    counts = {ch.topic: summary.statistics.channel_message_counts.get(cid, 0) for cid, ch in summary.channels.items()}
    for robot in ("m3-1", "m3-2", "scanner"):   # the live view's channels, every robot's
        assert counts.get(f"/robots/{robot}/pose/true", 0) > 10 and counts.get(f"/robots/{robot}/pose/estimated", 0) > 10
        assert counts.get(f"/robots/{robot}/behaviour", 0) > 0 and counts.get(f"/robots/{robot}/state", 0) > 0
    assert counts.get("/robots/m3-1/scan", 0) > 0 and counts.get("/robots/m3-2/scan", 0) > 0
    assert counts.get("/cameras/kinect/image", 0) > 0 and counts.get("/tiles", 0) > 0
    assert sum(n for topic, n in counts.items() if topic.startswith("/cameras/") and "kinect" not in topic) > 0
