"""Intrinsic calibration recovers the camera from rendered board views, and refuses bad sets."""

from __future__ import annotations

import json
from pathlib import Path

import cv2
import numpy as np
import pytest
import yaml
from cams_figures import DIST_FIGURES, K_FIGURES, SIZE_FIGURES

from m3lab.calibration.boards import parse_board
from m3lab.calibration.intrinsics import CalibrationRefused, calibrate_intrinsics
from m3lab.cli.main import main
from m3lab.drivers.overhead_cams.calibration_file import CameraCalibration, load_calibration
from m3lab.errors import ConfigError
from m3lab.perception.render_overhead import board_patch, board_view_poses, render

#: The figure: fx, fy, cx, cy within 0.5 %.
INTRINSICS_BOUND = 0.005
CAMERA = CameraCalibration(SIZE_FIGURES, K_FIGURES, DIST_FIGURES, np.eye(4))


def render_views(spec: str, n: int, seed: int, px_per_square: int = 120, **pose_options) -> list[tuple[str, np.ndarray]]:
    board = parse_board(spec)
    texture = board.image(px_per_square, 0.5)
    width = texture.shape[1] / px_per_square * board.square
    height = texture.shape[0] / px_per_square * board.square
    rng = np.random.default_rng(seed)
    poses = board_view_poses(CAMERA, width, height, n, rng, **pose_options)
    return [(f"view{k:02d}", render(CAMERA, [board_patch(texture, width, height, T)], rng=rng)) for k, T in enumerate(poses)]


@pytest.fixture(scope="module")
def charuco_views() -> list[tuple[str, np.ndarray]]:
    return render_views("charuco:7x5:0.04:0.03", 20, seed=1)


def assert_intrinsics_close(K: np.ndarray) -> None:
    for (r, c) in [(0, 0), (1, 1), (0, 2), (1, 2)]:
        assert abs(K[r, c] - K_FIGURES[r, c]) <= INTRINSICS_BOUND * K_FIGURES[r, c], (r, c, K[r, c])


def test_charuco_recovers_intrinsics(charuco_views):
    result = calibrate_intrinsics(charuco_views, parse_board("charuco:7x5:0.04:0.03"))
    assert_intrinsics_close(result.calibration.camera_matrix)
    assert result.calibration.dist_coeffs[0] == pytest.approx(DIST_FIGURES[0], abs=0.01)
    assert result.rms_px < 0.3 and len(result.views) == 20 and result.coverage > 0.5


def test_chessboard_recovers_intrinsics():
    views = render_views("chessboard:9x6:0.03", 11, seed=2, px_per_square=100, margin_px=10)
    result = calibrate_intrinsics(views, parse_board("chessboard:9x6:0.03"), min_coverage=0.3)
    assert_intrinsics_close(result.calibration.camera_matrix)


def test_refuses_too_few_views(charuco_views):
    with pytest.raises(CalibrationRefused, match="found in 5 of 5 images; at least 10"):
        calibrate_intrinsics(charuco_views[:5], parse_board("charuco:7x5:0.04:0.03"))


def test_refuses_poor_coverage():
    views = render_views("charuco:7x5:0.04:0.03", 10, seed=3, distance=(1.2, 1.5), margin_px=220)
    with pytest.raises(CalibrationRefused, match="cover .* of the image"):
        calibrate_intrinsics(views, parse_board("charuco:7x5:0.04:0.03"), min_views=10)


def test_refuses_views_that_are_all_square_on():
    views = render_views("charuco:7x5:0.04:0.03", 12, seed=4, max_tilt=0.0)
    with pytest.raises(CalibrationRefused, match="view.s. show the board tilted"):
        calibrate_intrinsics(views, parse_board("charuco:7x5:0.04:0.03"), min_coverage=0.2)


@pytest.mark.parametrize(
    "spec,message",
    [
        ("charuco:7x5:0.04", "marker must be smaller"),
        ("charuco:7x5:0.04:0.05", "marker must be smaller"),
        ("charuco:7x5:0.04:0.03:9X9_1", "unknown ArUco dictionary"),
        ("chessboard:9x6", "expected charuco"),
        ("chessboard:2x6:0.02", "at least 3x3"),
        ("grid:9x6:0.02", "expected charuco"),
    ],
)
def test_bad_board_specs(spec, message):
    with pytest.raises(ConfigError, match=message):
        parse_board(spec)


def test_cli_writes_calibration_refuses_to_overwrite_and_draws(tmp_path: Path, charuco_views, capsys):
    for name, image in charuco_views:
        cv2.imwrite(str(tmp_path / f"{name}.png"), image)
    out = tmp_path / "north.yaml"
    out.write_text("# the user's previous calibration\n")
    argv = ["calibrate", "intrinsics", "--images", str(tmp_path / "view*.png"), "--board", "charuco:7x5:0.04:0.03",
            "--out", str(out), "--json"]
    assert main(argv) == 2  # refused before any image is read
    assert "north.yaml: the file exists (use --overwrite" in capsys.readouterr().err
    assert out.read_text() == "# the user's previous calibration\n"
    assert main([*argv, "--overwrite"]) == 0
    report = json.loads(capsys.readouterr().out)
    assert report["plot"] == str(tmp_path / "north.png") and report["views"] == 20
    assert_intrinsics_close(load_calibration(out).camera_matrix)
    assert yaml.safe_load(out.read_text())["image_size"] == list(SIZE_FIGURES)
    drawing = cv2.imread(str(tmp_path / "north.png"))
    assert drawing.shape[:2] == (SIZE_FIGURES[1], SIZE_FIGURES[0])
    assert np.any((drawing[..., 2] > 200) & (drawing[..., 1] < 60))  # red error vectors are drawn


def test_cli_refusal_is_one_line(tmp_path: Path, charuco_views, capsys):
    for name, image in charuco_views[:3]:
        cv2.imwrite(str(tmp_path / f"{name}.png"), image)
    argv = ["calibrate", "intrinsics", "--images", str(tmp_path / "*.png"), "--board", "charuco:7x5:0.04:0.03",
            "--out", str(tmp_path / "c.yaml")]
    assert main(argv) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and "at least 10 views" in err[0]
    assert not (tmp_path / "c.yaml").exists()
