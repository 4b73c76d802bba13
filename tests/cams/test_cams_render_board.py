"""`m3lab render-board`: printable boards and tags whose printed sizes are what it says."""

from __future__ import annotations

import json
import re

import cv2
import numpy as np
import pytest
from PIL import Image

from m3lab.calibration.boards import parse_board
from m3lab.cli.main import main
from m3lab.drivers.overhead_cams.tags import TagDetector

MM_PER_INCH = 25.4


def run_json(capsys, *argv) -> dict:
    assert main(["render-board", *argv, "--json"]) == 0
    return json.loads(capsys.readouterr().out)


def test_tags_page_prints_true_size_and_official_orientation(tmp_path, capsys):
    out = tmp_path / "tags.png"
    info = run_json(capsys, "--tags", "0-2,9", "--tag-size", "0.1", "--dpi", "100", "--out", str(out))
    assert info["ids"] == [0, 1, 2, 9]
    assert Image.open(out).info["dpi"] == pytest.approx((100, 100), abs=0.05)
    found = TagDetector().detect(cv2.imread(str(out), cv2.IMREAD_GRAYSCALE))
    assert [d.tag_id for d in found] == [0, 1, 2, 9]
    for d in found:
        edge_px = np.linalg.norm(np.diff(d.corners[[0, 1, 2, 3, 0]], axis=0), axis=1)
        np.testing.assert_allclose(edge_px / 100 * MM_PER_INCH, info["tag_mm"], rtol=0.01)
        assert abs(info["tag_mm"] - 100) <= 0.5
        top = d.corners[1] - d.corners[0]
        assert abs(top[1]) < 1 and top[0] > 0  # printed upright: x axis to the right of the page


def test_board_page_is_detectable_at_the_stated_square(tmp_path, capsys):
    out = tmp_path / "board.png"
    info = run_json(capsys, "--board", "charuco:5x4:0.03:0.022", "--dpi", "150", "--out", str(out))
    found = parse_board("charuco:5x4:0.03:0.022").detect(cv2.imread(str(out), cv2.IMREAD_GRAYSCALE))
    spacing_px = np.linalg.norm(found.image_points[1] - found.image_points[0])
    assert spacing_px / 150 * MM_PER_INCH == pytest.approx(info["square_mm"], rel=0.005)
    assert info["square_mm"] == pytest.approx(30, rel=0.005)


def test_pdf_page_has_the_physical_size(tmp_path, capsys):
    out = tmp_path / "board.pdf"
    info = run_json(capsys, "--board", "chessboard:9x6:0.025", "--dpi", "150", "--out", str(out))
    box = re.search(rb"/MediaBox \[ 0 0 ([0-9.]+) ([0-9.]+) \]", out.read_bytes())
    width_pt, height_pt = float(box.group(1)), float(box.group(2))
    assert width_pt / 72 * MM_PER_INCH == pytest.approx(info["page_mm"][0], abs=0.5)
    assert height_pt / 72 * MM_PER_INCH == pytest.approx(info["page_mm"][1], abs=0.5)


def test_existing_file_is_refused_unless_overwrite_and_bad_input_is_one_line(tmp_path, capsys):
    out = tmp_path / "tags.png"
    out.write_bytes(b"the user's old page")
    assert main(["render-board", "--tags", "3", "--tag-size", "0.05", "--out", str(out)]) == 2
    assert out.read_bytes() == b"the user's old page"
    run_json(capsys, "--tags", "3", "--tag-size", "0.05", "--out", str(out), "--overwrite")
    assert out.read_bytes() != b"the user's old page"
    for argv, message in [
        (["--tags", "3", "--out", str(tmp_path / "new.png")], "--tag-size"),
        (["--tags", "600", "--tag-size", "0.1", "--out", str(tmp_path / "new.png")], "0 to 586"),
        (["--board", "charuco:7x5:0.04:0.03", "--out", str(tmp_path / "x.svg")], ".png or .pdf"),
        (["--board", "charuco:7x5:0.04:0.03", "--out", str(tmp_path / "no" / "x.png")], "does not exist"),
        (["--tags", "1", "--tag-size", "0.001", "--dpi", "100", "--out", str(out), "--overwrite"], "raise --dpi"),
        (["--tags", "1", "--tag-size", "0.05", "--out", str(out)], "use --overwrite"),
    ]:
        assert main(["render-board", *argv]) == 2
        err = capsys.readouterr().err.strip().splitlines()
        assert len(err) == 1 and message in err[0], err
