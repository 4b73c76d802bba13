"""`m3lab create`: JSON in the device's units, and one line with exit code 2 for every kind of dead port."""

from __future__ import annotations

import json
import signal
import subprocess
import sys
import threading
import time

import pytest

from m3lab.cli.main import main
from m3lab.mocks.fake_create import FakeCreate
from m3lab.mocks.pty_device import Faults, PtyDevice

def _sigint_default() -> None:
    """A child of a shell without job control inherits SIGINT ignored (POSIX, for `cmd &`), and
    Python then never raises KeyboardInterrupt; give the child the default so the test's SIGINT
    is the Ctrl-C it stands for, however the suite was started."""
    signal.signal(signal.SIGINT, signal.SIG_DFL)



class BadChecksumCreate(FakeCreate):
    """A Create whose stream frames all carry a wrong checksum."""

    def _due_frames(self, now: float) -> bytes:
        out = bytearray(super()._due_frames(now))
        i = 0
        while i < len(out):
            end = i + out[i + 1] + 3
            out[end - 1] ^= 0x01
            i = end
        return bytes(out)


class Chatterbox:
    """Not a Create: answers every write with two bytes."""

    def feed(self, data: bytes, now: float) -> bytes:
        return b"\xaa\x55"

    def tick(self, now: float) -> bytes:
        return b""


def _one_line_error(capsys: pytest.CaptureFixture[str], argv: list[str]) -> str:
    assert main(argv) == 2
    captured = capsys.readouterr()
    assert captured.out == ""
    errors = [line for line in captured.err.splitlines() if line.startswith("m3lab create: error: ")]
    assert len(errors) == 1 and "Traceback" not in captured.err, captured.err
    return errors[0]


def test_sensors_json_has_every_packet_in_device_units(capsys: pytest.CaptureFixture[str]) -> None:
    sim = FakeCreate("create2")
    with PtyDevice(sim) as device:
        assert main(["create", "sensors", "--port", device.path, "--model", "create2", "--json"]) == 0
    values = json.loads(capsys.readouterr().out)
    for key in ("distance_mm", "angle_deg", "voltage_mv", "current_ma", "battery_charge_mah", "battery_capacity_mah",
                "oi_mode", "left_encoder_counts"):
        assert key in values
    assert values["voltage_mv"] == sim.sensors["voltage_mv"]
    assert values["battery_capacity_mah"] == sim.sensors["battery_capacity_mah"]
    assert values["oi_mode"] == 1 and values["oi_mode_name"] == "passive"
    assert len(values) == len(sim.spec.packets) + 1


def test_drive_puts_the_robot_in_safe_mode_drives_and_stops(capsys: pytest.CaptureFixture[str]) -> None:
    sim = FakeCreate("create1")
    with PtyDevice(sim) as device:
        argv = ["create", "drive", "--port", device.path, "--velocity", "200", "--radius", "straight",
                "--duration", "0.8", "--json"]
        assert main(argv) == 0
        time.sleep(0.05)
    result = json.loads(capsys.readouterr().out)
    assert bytes([131]) in sim.received
    assert bytes([137, 0, 200, 0x80, 0x00]) in sim.received
    assert (sim.requested["right"], sim.requested["left"]) == (0, 0)
    assert result["x_mm"] == pytest.approx(sim.x * 1000, abs=6.0)
    assert 120 < result["x_mm"] < 200  # 0.8 s at 200 mm/s less the ramps, plus a late stop on a busy machine
    assert result["bad_frames"] == 0


def test_drive_stops_the_wheels_when_the_robot_goes_silent(capsys: pytest.CaptureFixture[str]) -> None:
    sim = FakeCreate("create1")
    with PtyDevice(sim) as device:
        def silence_once_driving() -> None:  # not on a fixed timer: a loaded CI machine starts slowly
            deadline = time.monotonic() + 30
            while time.monotonic() < deadline and not any(m[:1] in (b"\x89", b"\x91") for m in sim.received):
                time.sleep(0.01)
            time.sleep(0.2)
            device.faults.no_reply = True

        threading.Thread(target=silence_once_driving, daemon=True).start()
        line = _one_line_error(capsys, ["create", "drive", "--port", device.path, "--velocity", "100", "--radius", "500",
                                        "--duration", "5"])
        time.sleep(0.05)
    assert "no answer" in line or "no stream frame" in line
    assert (sim.requested["right"], sim.requested["left"]) == (0, 0)
    assert bytes([145, 0, 0, 0, 0]) in sim.received


def test_drive_refuses_out_of_range_velocity_before_opening(capsys: pytest.CaptureFixture[str]) -> None:
    # argparse refuses it before any port is opened
    assert main(["create", "drive", "--port", "/dev/null-never-opened", "--velocity", "600", "--radius", "0",
                 "--duration", "1"]) == 2
    err = capsys.readouterr().err
    assert len(err.splitlines()) == 1 and "--velocity" in err and "600 must be <= 500" in err


def test_dead_port_is_one_line_and_exit_2(capsys: pytest.CaptureFixture[str]) -> None:
    line = _one_line_error(capsys, ["create", "sensors", "--port", "/dev/ttyNO-SUCH-CREATE"])
    assert "/dev/ttyNO-SUCH-CREATE" in line


def test_no_answer_is_one_line_and_exit_2(capsys: pytest.CaptureFixture[str]) -> None:
    with PtyDevice(FakeCreate(), Faults(no_reply=True)) as device:
        line = _one_line_error(capsys, ["create", "sensors", "--port", device.path])
    assert "no answer" in line and device.path in line


def test_wrong_device_is_one_line_and_exit_2(capsys: pytest.CaptureFixture[str]) -> None:
    with PtyDevice(Chatterbox()) as device:
        line = _one_line_error(capsys, ["create", "sensors", "--port", device.path])
    assert "wrong device" in line


def test_checksum_error_is_one_line_and_exit_2(capsys: pytest.CaptureFixture[str]) -> None:
    with PtyDevice(BadChecksumCreate()) as device:
        line = _one_line_error(capsys, ["create", "sensors", "--port", device.path])
    assert "checksum" in line


def test_ctrl_c_stops_the_wheels() -> None:
    """A real process and a real SIGINT: the wheels are stopped before it exits."""
    sim = FakeCreate("create1")
    with PtyDevice(sim) as device:
        proc = subprocess.Popen(
            [sys.executable, "-m", "m3lab.cli.main", "create", "drive", "--port", device.path, "--velocity", "150",
             "--radius", "ccw", "--duration", "30"],
            stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True, preexec_fn=_sigint_default)
        deadline = time.monotonic() + 20
        while sim.requested["right"] != 150 and time.monotonic() < deadline:
            time.sleep(0.02)
        assert sim.requested["right"] == 150, proc.stderr.read() if proc.poll() is not None else "not driving"
        proc.send_signal(signal.SIGINT)
        _, err = proc.communicate(timeout=10)
        time.sleep(0.05)
    assert proc.returncode == 130
    assert "interrupted" in err and "Traceback" not in err
    assert (sim.requested["right"], sim.requested["left"]) == (0, 0)


def test_a_port_that_dies_while_streaming_is_a_device_error_for_every_later_read() -> None:
    from m3lab.drivers.create_oi.device import Create
    from m3lab.errors import DeviceError

    device = PtyDevice(FakeCreate()).start()
    with Create(device.path, reconnect_s=0.5) as create:
        create.stream()
        create.next_reading(1.0)
        device.stop()  # the cable is pulled for good: the pty's other end goes away
        with pytest.raises(DeviceError, match="gone for .* of patience: reading the stream failed"):
            for _ in range(200):
                create.next_reading(1.0)
        with pytest.raises(DeviceError, match="gone for .* reading the stream failed"):
            create.next_reading(0.1)


# these tests move simulated devices: motion is allowed for them (and their subprocesses)
pytestmark = pytest.mark.usefixtures("allow_motion")
