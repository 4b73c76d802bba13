"""Depth model, calibration file, and point clouds checked against the renderer's known scene."""

from __future__ import annotations

import math

import numpy as np
import pytest

from m3lab.drivers.kinect_freenect.calibration import BURRUS_DEPTH, RAW_NO_DATA, DepthModel, Intrinsics, KinectCalibration
from m3lab.drivers.kinect_freenect.pointcloud import depth_to_points, mm_to_metres, points_in_world, transform_points
from m3lab.drivers.kinect_freenect.pose import floor_plane_in_optical, kinect_pose, pitch_roll_from_up
from m3lab.errors import ConfigError
from m3lab.perception.kinect_render import FLOOR, NO_HIT, KinectScene, render_frame


def test_burrus_model_values() -> None:
    model = DepthModel()
    assert model.raw_to_metres(np.array([0]))[0] == pytest.approx(1 / 3.3309495161)
    assert model.raw_to_metres(np.array([700]))[0] == pytest.approx(1 / (700 * -0.0030711016 + 3.3309495161))
    assert np.isnan(model.raw_to_metres(np.array([RAW_NO_DATA, 1090]))).all()  # no data; beyond the model's asymptote


def test_raw_values_beyond_the_models_range_give_no_reading() -> None:
    """Raw 1070-1084 used to read 22-533 m (the fit's asymptote is raw 1084.6); the range ends at 10 m."""
    model = DepthModel()
    assert model.max_valid_raw == 1052
    z = model.raw_to_metres(np.arange(0, RAW_NO_DATA + 1))
    assert np.nanmax(z) == pytest.approx(9.985, abs=0.001) and np.nanmin(z) == pytest.approx(0.300, abs=0.001)
    assert np.isfinite(z[:1053]).all() and np.isnan(z[1053:]).all()
    assert np.isnan(model.raw_to_metres(np.arange(1070, 1085))).all()
    assert model.metres_to_raw(np.array([9.9, 10.5, 50.0])).tolist() == [1052, RAW_NO_DATA, RAW_NO_DATA]
    nearer = DepthModel(max_depth_m=5.0)
    assert np.nanmax(nearer.raw_to_metres(np.arange(0, 2048))) <= 5.0


def test_calibration_file_max_depth(tmp_path) -> None:
    path = tmp_path / "k.yaml"
    path.write_text("depth_model: {a: -0.0030711016, b: 3.3309495161, max_depth_m: 4.0}\n")
    assert KinectCalibration.load(path).depth_model.max_depth_m == 4.0
    path.write_text("depth_model: {a: -0.0030711016, b: 3.3309495161, max_depth_m: 0.1}\n")
    with pytest.raises(ConfigError, match="max_depth_m"):
        KinectCalibration.load(path)
    path.write_text("depth_model: {a: -0.0030711016, b: 3.3309495161, max_depth_m: far}\n")
    with pytest.raises(ConfigError, match="max_depth_m"):
        KinectCalibration.load(path)


def test_raw_metres_round_trip_is_exact_on_the_raw_grid() -> None:
    model = DepthModel()
    raw = np.arange(0, model.max_valid_raw + 1, dtype=np.uint16)
    assert np.array_equal(model.metres_to_raw(model.raw_to_metres(raw)), raw)
    assert model.metres_to_raw(np.array([np.nan, np.inf, -1.0])).tolist() == [RAW_NO_DATA] * 3


def test_mm_frames() -> None:
    z = mm_to_metres(np.array([[0, 1234]], dtype=np.uint16))
    assert np.isnan(z[0, 0]) and z[0, 1] == pytest.approx(1.234)


def test_back_projection_reprojects_to_its_pixel() -> None:
    depth = np.full((480, 640), np.nan)
    depth[100, 500] = 2.0
    (p,) = depth_to_points(depth, BURRUS_DEPTH)
    u = BURRUS_DEPTH.fx * p[0] / p[2] + BURRUS_DEPTH.cx
    v = BURRUS_DEPTH.fy * p[1] / p[2] + BURRUS_DEPTH.cy
    assert (u, v, p[2]) == pytest.approx((500, 100, 2.0))
    assert p[0] > 0 and p[1] < 0  # right of and above the principal point: +x right, -y up


def test_calibration_file_round_trip_and_errors(tmp_path) -> None:
    custom = KinectCalibration(depth_model=DepthModel(-0.003, 3.3), depth=Intrinsics(580.0, 581.0, 320.0, 240.0))
    path = tmp_path / "kinect.yaml"
    custom.save(path)
    loaded = KinectCalibration.load(path)
    assert loaded.depth == custom.depth and loaded.depth_model == custom.depth_model and loaded.rgb == custom.rgb
    path.write_text("intrinsics:\n  depth: {image_size: [640, 480], fx: 590, fy: 590, cx: 320}\n")
    with pytest.raises(ConfigError, match=r"kinect.yaml line 2: intrinsics.depth.cy: missing key"):
        KinectCalibration.load(path)
    path.write_text("intrinsics:\n  ir: {}\n")
    with pytest.raises(ConfigError, match="intrinsics.ir: unknown key"):
        KinectCalibration.load(path)
    path.write_text("depth_model: {a: 0.003, b: 3.3}\n")
    with pytest.raises(ConfigError, match="depth_model"):
        KinectCalibration.load(path)
    assert KinectCalibration.load(None).depth == BURRUS_DEPTH


def test_pose_conventions() -> None:
    T = kinect_pose(0.8, math.radians(30), math.radians(5), x=1.0, y=2.0, yaw=0.3)
    assert T[:3, 3].tolist() == [1.0, 2.0, 0.8]
    forward = T[:3, :3] @ [0, 0, 1]  # the optical axis points 30 deg below the horizon
    assert math.degrees(math.asin(-forward[2])) == pytest.approx(30)
    n, d = floor_plane_in_optical(T)
    assert d == pytest.approx(0.8)
    pitch, roll = pitch_roll_from_up(n)
    assert (math.degrees(pitch), math.degrees(roll)) == pytest.approx((30, 5))


def scene_with_box() -> KinectScene:
    scene = KinectScene()
    scene.add_floor()
    scene.add_box((1.5, 0.1, 0.15), (0.3, 0.4, 0.3), yaw=0.4, tile_id=7)
    return scene


def test_point_cloud_lies_on_the_known_scene() -> None:
    """Noise-free frames through the raw 11-bit path: floor points at z = 0, box points on the box."""
    T = kinect_pose(0.7, math.radians(28), math.radians(2), x=0.2, y=-0.1, yaw=0.05)
    render = render_frame(scene_with_box(), T, noise=None)
    calibration = KinectCalibration()
    depth = calibration.depth_model.raw_to_metres(render.raw)
    world = points_in_world(depth, calibration.depth, T)
    ids = render.tile_ids[np.isfinite(depth)]
    quant = abs(calibration.depth_model.a) * np.nanmax(depth) ** 2  # the coarsest disparity step, m
    floor = world[ids == FLOOR]
    assert len(floor) > 100_000
    assert np.abs(floor[:, 2]).max() < quant
    box = world[ids == 7]
    assert len(box) > 2_000
    # into the box's own frame: inside |x| <= 0.15, |y| <= 0.2, 0 <= z <= 0.3 (within the step)
    c, s = math.cos(0.4), math.sin(0.4)
    local = (box - [1.5, 0.1, 0.0]) @ np.array([[c, -s, 0], [s, c, 0], [0, 0, 1]])
    tol = abs(calibration.depth_model.a) * 2.0**2
    assert (np.abs(local[:, 0]) <= 0.15 + tol).all() and (np.abs(local[:, 1]) <= 0.2 + tol).all()
    assert (local[:, 2] >= -tol).all() and (local[:, 2] <= 0.3 + tol).all()
    assert (np.abs(local[:, 2] - 0.3) < tol).mean() > 0.2  # the camera looks down, so it sees the top face


def test_transform_points_rejects_bad_shapes() -> None:
    with pytest.raises(ValueError, match="4x4"):
        transform_points(np.zeros((2, 3)), np.eye(3))
    with pytest.raises(ValueError, match="intrinsics are for 640x480"):
        depth_to_points(np.zeros((10, 10)), BURRUS_DEPTH)


def test_rays_above_the_horizon_miss() -> None:
    scene = KinectScene()
    scene.add_floor(half_size=3.0)
    render = render_frame(scene, kinect_pose(0.5, math.radians(5)), noise=None)
    assert (render.tile_ids[0] == NO_HIT).all() and (render.raw[0] == RAW_NO_DATA).all()
    assert (render.tile_ids[-1] == FLOOR).all()


def test_mm_and_registered_frames_use_their_own_intrinsics() -> None:
    from m3lab.drivers.kinect_freenect.calibration import LIBFREENECT_REGISTERED
    from m3lab.drivers.kinect_freenect.frame import KinectFrame

    mm = np.zeros((480, 640), np.uint16)
    mm[240, 320] = 1500
    registered = KinectFrame(mm, "registered")
    plain = KinectFrame(mm, "mm")
    assert registered.intrinsics_mode == "registered" and plain.intrinsics_mode == "depth"
    z = registered.depth_metres()
    assert z[240, 320] == pytest.approx(1.5) and np.isnan(z[0, 0])
    (p,) = depth_to_points(z, KinectCalibration().intrinsics(registered.intrinsics_mode))
    assert p == pytest.approx((0.0, 0.0, 1.5))  # libfreenect's registered model: centre at (320, 240)
    assert LIBFREENECT_REGISTERED.fx == pytest.approx(575.816, abs=1e-3)
    with pytest.raises(ValueError, match="unknown depth format"):
        KinectFrame(mm, "10bit")


def test_frame_points_in_both_frames() -> None:
    from m3lab.drivers.kinect_freenect.frame import KinectFrame

    T = kinect_pose(0.9, math.radians(35))
    scene = KinectScene()
    scene.add_floor()
    frame = KinectFrame(render_frame(scene, T, noise=None).raw)
    optical = frame.points()
    world = frame.points(T_world_camera=T)
    assert optical.shape == world.shape and len(world) > 200_000
    n, d = floor_plane_in_optical(T)
    assert np.abs(optical @ n + d).max() < 0.02  # on the floor plane, as seen from the camera
    assert np.abs(world[:, 2]).max() < 0.02  # and at z = 0 in the world
