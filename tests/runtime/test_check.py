"""`m3lab check` end to end: a whole simulated lab (two assembly robots and the scanning robot) on ptys.

The serial devices are the pty simulators of `m3lab fake create|urg|arm` (in this process, so that
the test can stop one and read their truth), the Kinect a fakenect recording and the camera an
image of the robots' tags; `m3lab check` runs as its own process, with the real drivers.
"""

from __future__ import annotations

import json
import subprocess
import sys
import time
from collections.abc import Iterator
from pathlib import Path

import cv2
import numpy as np
import pytest
import yaml

from m3lab.cli.main import main
from m3lab.mocks.lab_devices import SimulatedLab
from m3lab.mocks.pty_device import Faults, PtyDevice
from m3lab.mocks.fake_urg import FakeUrg

CLI = [sys.executable, "-m", "m3lab.cli.main"]
DEVICES = ["m3-1.create", "m3-1.urg", "m3-1.arm", "m3-2.create", "m3-2.urg", "m3-2.arm",
           "scanner.create", "scanner.kinect", "camera.overhead"]


@pytest.fixture(scope="module")
def tag_images() -> dict[int, np.ndarray]:
    folder = Path(__file__).resolve().parents[3] / "shared" / "tags"
    if not folder.is_dir():
        folder = Path("/work/shared/tags")
    images = {int(p.stem.split("_")[-1]): cv2.imread(str(p), cv2.IMREAD_GRAYSCALE) for p in folder.glob("tag36_11_*.png")}
    if not images:
        pytest.skip("no official tag images in shared/tags")
    return images


@pytest.fixture
def lab(tmp_path: Path, tag_images) -> Iterator[SimulatedLab]:  # type: ignore[no-untyped-def]
    with SimulatedLab(tmp_path / "lab", tag_images) as simulated:
        yield simulated


def check(*args: str, timeout_s: float = 120.0) -> subprocess.CompletedProcess:
    return subprocess.run([*CLI, "check", *args], capture_output=True, text=True, timeout=timeout_s)


def test_every_device_answers_table_and_json(lab: SimulatedLab, capsys) -> None:  # type: ignore[no-untyped-def]
    path = lab.write()
    done = check("--lab", str(path))
    assert done.returncode == 0, done.stderr
    rows = {line.split()[0]: line for line in done.stdout.splitlines()[2:]}
    assert list(rows) == DEVICES
    assert "battery 15.20 V" in rows["m3-1.create"] and "not charging" in rows["m3-1.create"]
    assert "URG-04LX" in rows["m3-2.urg"] and "firmware" in rows["m3-2.urg"] and "682 of 682 points" in rows["m3-2.urg"]
    assert rows["m3-1.arm"].count("12.0 V") == 6 and "gripper" in rows["m3-1.arm"]
    assert "640x480" in rows["scanner.kinect"]
    assert "tags 0, 1, 2 (robots m3-1, m3-2, scanner)" in rows["camera.overhead"]

    assert main(["check", "--lab", str(path), "--json"]) == 0  # in this process: the same report as JSON
    report = json.loads(capsys.readouterr().out)
    assert report["not_answering_ids"] == [] and [d["device"] for d in report["devices"]] == DEVICES
    by = {d["device"]: d for d in report["devices"]}
    assert all(d["ok"] and d["error"] is None for d in report["devices"])
    assert by["m3-1.create"]["battery_v"] == pytest.approx(15.2) and 0 < by["m3-1.create"]["battery_charge_pct"] <= 100
    assert by["m3-1.create"]["charging_state"] == "not charging" and by["m3-1.create"]["model"] == "create1"
    assert by["m3-1.urg"]["firmware"] and by["m3-1.urg"]["scan_points"] == 682 and by["m3-1.urg"]["model_matches"]
    assert [s["id"] for s in by["m3-2.arm"]["servos"]] == [1, 2, 3, 4, 5, 6]
    assert all(s["voltage_v"] == 12.0 and s["temperature_c"] > 0 for s in by["m3-2.arm"]["servos"])
    assert by["scanner.kinect"]["frame_px"] == [640, 480] and by["scanner.kinect"]["valid_depth_px"] > 0
    assert by["camera.overhead"]["robot_ids"] == ["m3-1", "m3-2", "scanner"]


def test_a_check_moves_nothing(lab: SimulatedLab) -> None:
    assert check("--lab", str(lab.write())).returncode == 0
    for name, device in lab.devices.items():
        if name.endswith(".create"):  # never out of passive mode (which ignores drive commands), never moved
            assert device.model.mode in (0, 1) and (device.model.x, device.model.y, device.model.yaw) == (0, 0, 0)
            assert device.model.requested["right"] == device.model.requested["left"] == 0
        if name.endswith(".arm"):
            assert all(s.get("torque_enable") == 0 for s in device.model.servos)


def test_a_stopped_simulator_is_named_and_exit_1(lab: SimulatedLab) -> None:
    path = lab.write()
    lab.stop("m3-2.urg")
    done = check("--lab", str(path), "--json")
    assert done.returncode == 1
    report = json.loads(done.stdout)
    assert report["not_answering_ids"] == ["m3-2.urg"]
    assert sum(d["ok"] for d in report["devices"]) == len(DEVICES) - 1
    lines = done.stderr.strip().splitlines()
    assert len(lines) == 1 and lines[0].startswith("m3lab check: m3-2.urg (") and "does not answer" in lines[0]

    lab.stop("m3-1.arm")
    done = check("--lab", str(path))
    assert done.returncode == 1
    assert "m3-1.arm" in done.stderr and "m3-2.urg" in done.stderr and len(done.stderr.strip().splitlines()) == 2
    assert "NOT ANSWERING" in next(line for line in done.stdout.splitlines() if line.strip().startswith("m3-1.arm"))


def test_one_robot_and_a_fake_process_that_stops(tmp_path: Path, lab: SimulatedLab) -> None:
    """`--robot ID` opens that robot's devices only; here its URG is `m3lab fake urg`, stopped halfway."""
    fake = subprocess.Popen([*CLI, "fake", "urg"], stdout=subprocess.PIPE, stderr=subprocess.DEVNULL, text=True)
    try:
        urg = fake.stdout.readline().strip()
        data = yaml.safe_load(lab.write().read_text())
        data["robots"][0]["devices"]["urg"]["url"] = urg
        path = tmp_path / "one.yaml"
        path.write_text(yaml.safe_dump(data))
        done = check("--lab", str(path), "--robot", "m3-1", "--json")
        assert done.returncode == 0, done.stderr
        assert [d["device"] for d in json.loads(done.stdout)["devices"]] == ["m3-1.create", "m3-1.urg", "m3-1.arm"]
    finally:
        fake.terminate()
        fake.wait(10)
    done = check("--lab", str(path), "--robot", "m3-1")
    assert done.returncode == 1 and "m3-1.urg" in done.stderr and "m3-1.create" not in done.stderr


@pytest.mark.slow
def test_a_silent_device_is_named_within_its_timeout(tmp_path: Path, lab: SimulatedLab) -> None:
    with PtyDevice(FakeUrg(), Faults(no_reply=True)) as silent:
        data = yaml.safe_load(lab.write().read_text())
        data["robots"][1]["devices"]["urg"]["url"] = silent.path
        path = tmp_path / "silent.yaml"
        path.write_text(yaml.safe_dump(data))
        t0 = time.monotonic()
        done = check("--lab", str(path), "--json")
        assert done.returncode == 1 and json.loads(done.stdout)["not_answering_ids"] == ["m3-2.urg"]
        assert "no SCIP reply" in done.stderr and time.monotonic() - t0 < 60


@pytest.mark.parametrize("change, message", [
    (lambda d: d["robots"][0]["devices"].update(creat={"url": "x"}), "robots[0].devices.creat: unknown key"),
    (lambda d: d["robots"][0].update(create="/dev/ttyUSB0"), "robots[0].create: unknown key"),
    (lambda d: d["robots"][0]["devices"]["arm"].update(config="missing-arm.yaml"), "missing-arm.yaml"),
    (lambda d: d["cameras"][0].update(calibration="missing-cam.yaml"), "missing-cam.yaml"),
])
def test_a_bad_lab_file_is_exit_2_one_line(tmp_path: Path, lab: SimulatedLab, capsys, change, message) -> None:  # type: ignore[no-untyped-def]
    data = yaml.safe_load(lab.write().read_text())
    change(data)
    path = tmp_path / "bad.yaml"
    path.write_text(yaml.safe_dump(data))
    assert main(["check", "--lab", str(path)]) == 2
    err = capsys.readouterr().err
    assert message in err and len(err.strip().splitlines()) == 1 and "Traceback" not in err


def test_an_unknown_robot_is_exit_2(lab: SimulatedLab, capsys) -> None:  # type: ignore[no-untyped-def]
    assert main(["check", "--lab", str(lab.write()), "--robot", "m3-9"]) == 2
    err = capsys.readouterr().err
    assert "'m3-9': no such robot" in err and "m3-1, m3-2, scanner" in err


def test_the_arm_is_waited_for_as_long_as_the_lab_files_bus_adapter_says(tmp_path: Path, lab: SimulatedLab) -> None:
    """A bus whose status packets come 60 ms late (a USB adapter's latency timer of 100 ms, as the
    simulated lab's arms are written) answers when the lab file says so, and not within the AX's
    default 34 ms otherwise: the check waits as `m3lab robot` does, no longer, no shorter."""
    from m3lab.labconfig import load_lab_config
    from m3lab.mocks.fake_arm import AxBus, AxServo
    from m3lab.runtime.check import check_lab

    with PtyDevice(AxBus([AxServo(i) for i in range(1, 7)]), Faults(delay_s=0.06)) as late:
        data = yaml.safe_load(lab.write().read_text())
        data["robots"][0]["devices"]["arm"]["url"] = late.path
        default = tmp_path / "default.yaml"
        default.write_text(yaml.safe_dump(data))
        data["robots"][0]["devices"]["arm"]["latency_timer_ms"] = 100
        slow_adapter = tmp_path / "slow-adapter.yaml"
        slow_adapter.write_text(yaml.safe_dump(data))
        arm = {r.device: r for r in check_lab(load_lab_config(slow_adapter), "m3-1")}["m3-1.arm"]
        assert arm.ok, arm.error
        arm = {r.device: r for r in check_lab(load_lab_config(default), "m3-1")}["m3-1.arm"]
        assert not arm.ok and "34 ms" in str(arm.error)
