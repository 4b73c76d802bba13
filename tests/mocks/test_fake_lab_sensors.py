"""`m3lab fake lab` serves the scanning robot's Kinect and the overhead cameras from its World, and its
lab file names them: the localizer and the Kinect driver read them as they read the real ones."""

from __future__ import annotations

import json
import math
from pathlib import Path

import yaml

from m3lab.cli.main import main
from m3lab.drivers.kinect_freenect.source import open_kinect
from m3lab.labconfig import load_lab_config
from m3lab.mocks.fake_lab import FakeLab
from m3lab.mocks.localization_error import localization_error

EXAMPLE = Path(__file__).resolve().parents[2] / "examples" / "lab.yaml"


def test_fake_lab_serves_kinect_and_cameras_from_its_world(tmp_path, capsys):
    lab = load_lab_config(EXAMPLE)
    with FakeLab(lab, tmp_path / "sim") as sim:
        path = sim.write(tmp_path / "sim.yaml")
        doc = yaml.safe_load(path.read_text())
        scanner = next(r for r in doc["robots"] if r["role"] == "scanning")
        assert scanner["devices"]["kinect"]["url"].startswith("kinect+tcp://127.0.0.1:")
        assert [c["device"].split(":")[0] for c in doc["cameras"]] == ["camera+tcp"] * len(lab.cameras)
        for camera in doc["cameras"]:  # examples/lab.yaml's calibrations do not exist: made for the simulated lab
            assert Path(camera["calibration"]).is_file()
        kinect = open_kinect(scanner["devices"]["kinect"]["url"])
        try:
            assert (kinect.grab().depth < 2047).sum() > 100_000
        finally:
            kinect.close()
        assert main(["localize", "--live", "--lab", str(path), "--frames", "1", "--detector", "opencv"]) == 0
        records = {r["robot"]: r for r in map(json.loads, capsys.readouterr().out.splitlines())}
        truth = sim.world.snapshot()
        summary = localization_error(sim.world.snapshot, records.values(), sim.sensor_process.truth)
    assert summary["samples"] == len(lab.robots) and summary["position_error_p95_m"] < 0.01
    assert set(records) == {r.id for r in lab.robots}
    for robot_id, record in records.items():
        x, y, yaw = truth.robots[robot_id].pose
        assert record["seen"] and math.hypot(record["x"] - x, record["y"] - y) < 0.01
        assert abs(math.remainder(record["yaw"] - yaw, math.tau)) < math.radians(1.0)
