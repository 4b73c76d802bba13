"""Floor calibration on frames from the virtual Kinect, through the fakenect path."""

from __future__ import annotations

import argparse
import json
import math

import numpy as np
import pytest
import yaml

from m3lab.calibration.floor import (
    CalibrationError,
    FloorCalibration,
    add_floor_arguments,
    fit_floor,
    fit_floor_frames,
    run_floor,
)
from m3lab.drivers.kinect_freenect.calibration import KinectCalibration
from m3lab.drivers.kinect_freenect.fakenect import FakenectReader, FakenectWriter
from m3lab.drivers.kinect_freenect.frame import KinectFrame, TiltState
from m3lab.drivers.kinect_freenect.pose import floor_plane_in_optical, kinect_pose
from m3lab.errors import ConfigError
from m3lab.perception.kinect_render import KinectNoise, KinectScene, render_depth

CAL = KinectCalibration()


def lab_scene() -> KinectScene:
    scene = KinectScene()
    scene.add_floor()
    scene.add_box((1.3, 0.25, 0.1), (0.25, 0.25, 0.2), tile_id=1)
    scene.add_box((1.6, -0.3, 0.2), (0.3, 0.2, 0.4), yaw=0.5, tile_id=2)
    return scene


def plane_errors(fit: FloorCalibration, T: np.ndarray) -> tuple[float, float]:
    n, d = floor_plane_in_optical(T)
    angle = math.degrees(math.acos(min(1.0, float(np.dot(n, fit.normal)))))
    return angle, abs(fit.distance - d)


@pytest.mark.parametrize("height, pitch_deg, roll_deg", [(0.3, 10, 0), (0.3, 40, -3), (0.6, 25, 2), (1.0, 10, 4), (1.0, 40, 0)])
def test_floor_recovered_within_half_a_degree_and_5_mm(height: float, pitch_deg: float, roll_deg: float) -> None:
    T = kinect_pose(height, math.radians(pitch_deg), math.radians(roll_deg), x=0.3, yaw=0.2)
    raw = render_depth(lab_scene(), T, noise=KinectNoise(), rng=int(height * 100 + pitch_deg))
    fit = fit_floor([CAL.depth_model.raw_to_metres(raw)], CAL).calibration
    angle, distance = plane_errors(fit, T)
    assert angle < 0.5 and distance < 0.005
    assert fit.height == pytest.approx(height, abs=0.005)
    assert math.degrees(fit.pitch) == pytest.approx(pitch_deg, abs=0.5)
    assert math.degrees(fit.roll) == pytest.approx(roll_deg, abs=0.5)
    # the pose it implies, given the overhead system's x, y, yaw, is the true pose
    assert np.allclose(fit.T_world_camera(x=0.3, yaw=0.2), T, atol=0.01)


def test_a_wall_bigger_than_the_floor_is_not_taken_for_it() -> None:
    scene = KinectScene()
    scene.add_floor()
    wall = np.array([[1.6, -5, 0], [1.6, 5, 0], [1.6, 5, 3], [1.6, -5, 3]])
    scene.add_mesh(wall, np.array([[0, 1, 2], [0, 2, 3]]), tile_id=9)
    T = kinect_pose(0.8, math.radians(12))
    raw = render_depth(scene, T, rng=3)
    angle, distance = plane_errors(fit_floor([CAL.depth_model.raw_to_metres(raw)], CAL).calibration, T)
    assert angle < 0.5 and distance < 0.005


def render_recording(path, T, tilt_deg: float, frames: int = 3, seed: int = 0) -> None:
    writer = FakenectWriter(path)
    rng = np.random.default_rng(seed)
    for n in range(frames):
        raw = render_depth(lab_scene(), T, rng=rng)
        writer.write_frame(KinectFrame(raw, "11bit", timestamp=n, time=10 + n / 30, tilt=TiltState.from_degrees(tilt_deg)))


def test_several_frames_from_a_recording_and_the_tilt_angle(tmp_path) -> None:
    T = kinect_pose(0.55, math.radians(30))
    render_recording(tmp_path / "rec", T, tilt_deg=-10.0)
    frames = list(FakenectReader(tmp_path / "rec").frames())
    fit = fit_floor_frames(frames, CAL).calibration
    assert fit.frames == 3 and fit.tilt_deg == -10.0
    angle, distance = plane_errors(fit, T)
    assert angle < 0.5 and distance < 0.005


def test_at_tilt_follows_the_motor() -> None:
    """Tilting up by 8 deg about the optical x axis turns a 30 deg pitch into 22 deg."""
    T0 = kinect_pose(0.6, math.radians(30), math.radians(1.5))
    T1 = T0.copy()
    c, s = math.cos(math.radians(8)), math.sin(math.radians(8))
    T1[:3, :3] = T0[:3, :3] @ np.array([[1, 0, 0], [0, c, -s], [0, s, c]])
    fit0 = fit_floor([CAL.depth_model.raw_to_metres(render_depth(lab_scene(), T0, rng=1))], CAL, tilt_deg=-20.0).calibration
    moved = fit0.at_tilt(-12.0)
    n1, _ = floor_plane_in_optical(T1)
    assert math.degrees(math.acos(min(1.0, float(np.dot(n1, moved.normal))))) < 0.5
    assert math.degrees(moved.pitch) == pytest.approx(math.degrees(fit0.pitch) - 8, abs=0.3)
    with pytest.raises(CalibrationError, match="no tilt angle"):
        FloorCalibration((0.0, -1.0, 0.0), 0.5, None, 1, 0.0, 1).at_tilt(3.0)


def test_frames_at_different_tilts_are_refused() -> None:
    raw = render_depth(lab_scene(), kinect_pose(0.5, math.radians(20)), rng=0)
    frames = [KinectFrame(raw, tilt=TiltState.from_degrees(t)) for t in (0.0, 5.0)]
    with pytest.raises(CalibrationError, match="different tilt angles"):
        fit_floor_frames(frames, CAL)


def test_no_floor_in_view() -> None:
    empty = np.full((480, 640), np.nan)
    with pytest.raises(CalibrationError, match="no floor to fit"):
        fit_floor([empty], CAL)


def parse(argv: list[str]) -> argparse.Namespace:
    parser = argparse.ArgumentParser()
    add_floor_arguments(parser)
    return parser.parse_args(argv)


def test_calibrate_floor_command_writes_keeps_old_and_draws(tmp_path, capsys) -> None:
    T = kinect_pose(0.7, math.radians(22), math.radians(-1))
    render_recording(tmp_path / "rec", T, tilt_deg=4.5, frames=2)
    out = tmp_path / "floor.yaml"
    assert run_floor(parse(["--kinect", str(tmp_path / "rec"), "--out", str(out), "--json"])) == 0
    report = json.loads(capsys.readouterr().out)
    assert report["tilt_deg"] == 4.5 and report["frames"] == 2
    assert report["height"] == pytest.approx(0.7, abs=0.005)
    saved = FloorCalibration.load(out)
    angle, distance = plane_errors(saved, T)
    assert angle < 0.5 and distance < 0.005
    assert np.allclose(yaml.safe_load(out.read_text())["kinect_floor"]["T_floor_camera"], T, atol=0.01)
    image = tmp_path / "floor.png"
    import cv2

    drawn = cv2.imread(str(image))
    assert drawn.shape == (480, 640, 3)
    bottom = drawn[400:470, 100:540].reshape(-1, 3).astype(int)  # the near floor: tinted green
    assert (bottom[:, 1] > bottom[:, 2] + 40).mean() > 0.9
    first = out.read_text()
    with pytest.raises(ConfigError, match="use --overwrite"):  # refused before any frame is read
        run_floor(parse(["--kinect", str(tmp_path / "no-such-recording"), "--out", str(out)]))
    assert out.read_text() == first
    assert run_floor(parse(["--kinect", str(tmp_path / "rec"), "--out", str(out), "--overwrite"])) == 0
    assert sorted(p.name for p in tmp_path.iterdir()) == ["floor.png", "floor.yaml", "rec"]


@pytest.mark.slow
def test_floor_figure_over_the_whole_grid() -> None:
    """The issue's figure: heights 0.3-1.0 m x pitches 10-40 deg down, every pose within target."""
    rng = np.random.default_rng(42)
    worst_angle = worst_distance = 0.0
    for height in np.linspace(0.3, 1.0, 8):
        for pitch in np.linspace(10, 40, 7):
            T = kinect_pose(float(height), math.radians(pitch), math.radians(rng.uniform(-5, 5)), yaw=rng.uniform(-3, 3))
            fit = fit_floor([CAL.depth_model.raw_to_metres(render_depth(lab_scene(), T, rng=rng))], CAL).calibration
            angle, distance = plane_errors(fit, T)
            worst_angle, worst_distance = max(worst_angle, angle), max(worst_distance, distance)
    assert worst_angle < 0.5 and worst_distance < 0.005
