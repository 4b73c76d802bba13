"""No Kinect attached: one clear error. And the `m3lab kinect` commands end to end."""

from __future__ import annotations

import json
import math

import freenect
import pytest

from m3lab.cli.main import main
from m3lab.drivers.kinect_freenect.device import FreenectKinect, captured_c_output
from m3lab.drivers.kinect_freenect.fakenect import FakenectReader
from m3lab.errors import DeviceError


def kinects_attached() -> int:
    ctx = freenect.init()
    try:
        return freenect.num_devices(ctx)
    finally:
        freenect.shutdown(ctx)


needs_no_kinect = pytest.mark.skipif(kinects_attached() > 0, reason="a Kinect is attached")


@needs_no_kinect
def test_no_kinect_gives_one_device_error_and_no_libfreenect_noise(capfd) -> None:
    with pytest.raises(DeviceError, match=r"no Kinect at index 0: libfreenect sees 0 Kinect\(s\)"):
        FreenectKinect()
    out, err = capfd.readouterr()
    assert out == "" and err == ""


def test_c_level_output_is_captured(capfd) -> None:
    import ctypes

    libc = ctypes.CDLL(None)
    with captured_c_output() as lines:
        libc.printf(b"Error: Invalid index [0]\n")
        libc.dprintf(2, b"Failed to open camera subdevice\n")
    assert lines == ["Error: Invalid index [0]", "Failed to open camera subdevice"]
    assert capfd.readouterr() == ("", "")


@needs_no_kinect
def test_grab_without_a_kinect_exits_2_with_one_line_and_writes_nothing(tmp_path, capfd) -> None:
    out = tmp_path / "rec"
    assert main(["kinect", "grab", "--out", str(out), "--frames", "2"]) == 2
    stdout, stderr = capfd.readouterr()
    assert stdout == ""
    assert stderr.strip().splitlines() == ["m3lab kinect: error: no Kinect at index 0: libfreenect sees 0 Kinect(s) on USB"]
    assert not out.exists()


def test_render_then_show(tmp_path, capsys) -> None:
    rec = tmp_path / "rec"
    assert main(["kinect", "render", "--out", str(rec), "--frames", "2", "--height", "0.5", "--pitch", "23", "--tilt", "-7", "--box", "1.0,0,0.1,0.2,0.2,0.2", "--json"]) == 0
    truth = json.loads(capsys.readouterr().out)
    assert truth["plane_optical"]["distance"] == 0.5
    frames = list(FakenectReader(rec).frames())
    assert len(frames) == 2 and {f.tilt_deg for f in frames} == {-7.0}
    png = tmp_path / "show.png"
    assert main(["kinect", "show", str(rec), "--plot", str(png), "--frame", "1", "--json"]) == 0
    stats = json.loads(capsys.readouterr().out)
    assert stats["tilt_deg"] == -7.0 and 0.5 < stats["valid_fraction"] < 1.0
    assert 0.5 < stats["depth_min"] < stats["depth_median"] < stats["depth_max"] < 5.0
    assert png.stat().st_size > 10_000
    # never overwrite: neither the recording nor the image
    assert main(["kinect", "render", "--out", str(rec)]) == 2
    assert main(["kinect", "show", str(rec), "--plot", str(png)]) == 2
    assert len(FakenectReader(rec)) == 2
    assert main(["kinect", "show", str(rec), "--plot", str(png), "--frame", "5", "--overwrite"]) == 2
    err = capsys.readouterr().err
    assert "not empty" in err and "the file exists" in err and "there is no frame 5" in err
    # --overwrite replaces the recording, and only a recording
    assert main(["kinect", "render", "--out", str(rec), "--frames", "1", "--overwrite"]) == 0
    assert len(FakenectReader(rec)) == 1
    (rec / "notes.txt").write_text("mine")
    assert main(["kinect", "render", "--out", str(rec), "--overwrite"]) == 2
    assert "not a recording (notes.txt)" in capsys.readouterr().err and len(FakenectReader(rec)) == 1


def test_bad_box_argument(capsys) -> None:
    assert main(["kinect", "render", "--out", "/nonexistent/x", "--box", "1,2,3"]) == 2
    assert "X,Y,Z,SX,SY,SZ" in capsys.readouterr().err


def test_render_with_tilt_then_calibrate_floor(tmp_path, capsys) -> None:
    import argparse

    from m3lab.calibration.floor import add_floor_arguments, run_floor

    rec = tmp_path / "rec"
    assert main(["kinect", "render", "--out", str(rec), "--frames", "2", "--height", "0.8", "--pitch", "30", "--roll", "2", "--tilt", "10", "--json"]) == 0
    truth = json.loads(capsys.readouterr().out)
    parser = argparse.ArgumentParser()
    add_floor_arguments(parser)
    out = tmp_path / "floor.yaml"
    assert run_floor(parser.parse_args(["--kinect", str(rec), "--out", str(out), "--json"])) == 0
    found = json.loads(capsys.readouterr().out)
    assert found["tilt_deg"] == truth["tilt_deg"] == 10.0
    assert found["height"] == pytest.approx(0.8, abs=0.005)
    assert found["pitch_deg"] == pytest.approx(20.0, abs=0.5)  # the motor tilted the view up by 10 deg
    assert found["roll_deg"] == pytest.approx(2.0, abs=0.5)
    n = found["plane_optical"]["normal"]
    assert sum(a * b for a, b in zip(n, truth["plane_optical"]["normal"])) > math.cos(math.radians(0.5))


def test_calibration_template_round_trips_and_is_never_overwritten(tmp_path, capsys) -> None:
    from m3lab.drivers.kinect_freenect.calibration import KinectCalibration

    out = tmp_path / "kinect.yaml"
    assert main(["kinect", "calibration-template", "--out", str(out)]) == 0
    loaded = KinectCalibration.load(out)
    assert loaded.to_dict() == KinectCalibration().to_dict()
    assert main(["kinect", "calibration-template", "--out", str(out)]) == 2
    assert "use --overwrite" in capsys.readouterr().err
    assert main(["kinect", "calibration-template", "--out", str(out), "--overwrite"]) == 0
