"""`m3lab localize` on rendered still images and on an image sequence run as a live camera."""

from __future__ import annotations

import json
from pathlib import Path

import cv2
import numpy as np
import pytest
import yaml
from cams_figures import POSITION_BOUND_M, YAW_BOUND_RAD, figures_camera

from m3lab.cli.main import main
from m3lab.drivers.overhead_cams.calibration_file import save_calibration
from m3lab.drivers.overhead_cams.pose import wrap_angle
from m3lab.perception.render_overhead import floor_pose, render, tag_patch

TAG_SIZE = 0.1


def write_scene(tmp_path: Path, official_tags, truths, cameras, name="cam", height=0.0):
    rng = np.random.default_rng(2)
    patches = [tag_patch(official_tags[i], TAG_SIZE, T) for i, T in truths.items()]
    images, calibrations = [], []
    for k, camera in enumerate(cameras):
        image = tmp_path / f"{name}{k}.png"
        cv2.imwrite(str(image), render(camera, patches, rng=rng))
        calibration = tmp_path / f"{name}{k}.yaml"
        save_calibration(calibration, camera)
        images.append(image)
        calibrations.append(calibration)
    return images, calibrations


def test_localize_images_json(tmp_path, official_tags, capsys):
    truths = {3: floor_pose(0.2, 0.1, 2.5), 7: floor_pose(-0.4, -0.2, -0.7), 12: floor_pose(1.5, 0.3, 0.0)}
    cameras = [figures_camera(5, 0, (-0.3, 0)), figures_camera(5, 180, (0.3, 0))]
    images, calibrations = write_scene(tmp_path, official_tags, truths, cameras)
    argv = ["localize", "--tag-size", str(TAG_SIZE), "--json"]
    for image, calibration in zip(images, calibrations):
        argv += ["--image", str(image), "--calibration", str(calibration)]
    assert main(argv) == 0
    tags = json.loads(capsys.readouterr().out)["tags"]
    assert sorted(tags) == ["12", "3", "7"]
    for tag_id, T in truths.items():
        got = tags[str(tag_id)]
        assert np.hypot(got["x"] - T[0, 3], got["y"] - T[1, 3]) <= POSITION_BOUND_M
        assert abs(wrap_angle(got["yaw"] - np.arctan2(T[1, 0], T[0, 0]))) <= YAW_BOUND_RAD
    assert tags["3"]["cameras"] == [0, 1]
    assert tags["12"]["cameras"] == [1]  # x = 1.5 m is outside the left camera's view


@pytest.mark.parametrize(
    "argv_tail,message",
    [
        (["--tag-size", "0.1"], "one calibration per image"),
        (["--calibration", "X", "--tag-size", "0"], "--tag-size"),
    ],
)
def test_localize_bad_arguments(tmp_path, capsys, argv_tail, message):
    assert main(["localize", "--image", "a.png", *argv_tail]) == 2
    err = capsys.readouterr().err
    assert message in err and len(err.strip().splitlines()) == 1


def test_localize_image_size_must_match_calibration(tmp_path, official_tags, capsys):
    images, calibrations = write_scene(tmp_path, official_tags, {0: floor_pose(0, 0, 0)}, [figures_camera()])
    cv2.imwrite(str(images[0]), cv2.resize(cv2.imread(str(images[0])), (640, 360)))
    assert main(["localize", "--image", str(images[0]), "--calibration", str(calibrations[0]), "--tag-size", "0.1"]) == 2
    assert "640x360" in capsys.readouterr().err


def test_live_publishes_base_link_and_reports_unseen(tmp_path, official_tags, capsys):
    camera = figures_camera(4, 45)
    save_calibration(tmp_path / "north.yaml", camera)
    T_base_tag = floor_pose(0.05, 0.0, np.pi / 2, 0.3)
    bases = [floor_pose(0.1, 0.2, 0.4), floor_pose(0.3, 0.0, 1.0), floor_pose(0.5, -0.2, 1.6)]
    rng = np.random.default_rng(4)
    frames = tmp_path / "frames"
    frames.mkdir()
    for k, T_base in enumerate(bases):
        image = render(camera, [tag_patch(official_tags[5], TAG_SIZE, T_base @ T_base_tag)], rng=rng)
        cv2.imwrite(str(frames / f"{k:03d}.png"), image)
    lab = {
        "cameras": [{"name": "north", "device": str(frames / "%03d.png"), "calibration": "north.yaml"}],
        "robots": [
            {"id": "m3-1", "tag_id": 5, "tag_size": TAG_SIZE, "tag_height": 0.3, "T_base_tag": T_base_tag.tolist()},
            {"id": "m3-2", "tag_id": 6, "tag_size": TAG_SIZE, "tag_height": 0.3, "T_base_tag": np.eye(4).tolist()},
        ],
        "floor": {"structure_pose": [1.0, 0.0, 0.0]},
    }
    (tmp_path / "lab.yaml").write_text(yaml.safe_dump(lab))
    assert main(["localize", "--live", "--lab", str(tmp_path / "lab.yaml")]) == 0
    records = [json.loads(line) for line in capsys.readouterr().out.splitlines()]
    seen = [r for r in records if r["robot"] == "m3-1"]
    unseen = [r for r in records if r["robot"] == "m3-2"]
    assert len(seen) == len(bases) and len(unseen) == len(bases)
    for record, T in zip(seen, bases):
        assert record["seen"] and record["cameras"] == ["north"]
        assert np.hypot(record["x"] - T[0, 3], record["y"] - T[1, 3]) <= POSITION_BOUND_M
        assert abs(wrap_angle(record["yaw"] - np.arctan2(T[1, 0], T[0, 0]))) <= YAW_BOUND_RAD
    assert [r["stamp"] for r in seen] == sorted(r["stamp"] for r in seen)
    assert all(r == {"robot": "m3-2", "stamp": r["stamp"], "seen": False} for r in unseen)


def test_live_publishes_on_zenoh(tmp_path, official_tags, capsys, monkeypatch):
    zenoh = pytest.importorskip("zenoh")
    import socket
    import time

    from m3lab.behaviours.where import LOCALIZER_SENDER, POSE_CONTEXT
    from m3lab.coordinator.auth import Verifier

    key = bytes(range(32))
    monkeypatch.setenv("M3LAB_LAB_KEY", key.hex())

    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        port = s.getsockname()[1]
    endpoint = f"tcp/127.0.0.1:{port}"
    no_scouting = {"scouting": {"multicast": {"enabled": False}}}
    listen = zenoh.Config.from_json5(json.dumps({"mode": "peer", "listen": {"endpoints": [endpoint]}, **no_scouting}))
    (tmp_path / "zenoh.json5").write_text(json.dumps({"mode": "peer", "connect": {"endpoints": [endpoint]}, **no_scouting}))
    camera = figures_camera()
    save_calibration(tmp_path / "cam.yaml", camera)
    frames = tmp_path / "frames"
    frames.mkdir()
    rng = np.random.default_rng(8)
    for k in range(4):
        image = render(camera, [tag_patch(official_tags[1], TAG_SIZE, floor_pose(0.1 * k, 0.0, 0.0, 0.2))], rng=rng)
        cv2.imwrite(str(frames / f"{k}.png"), image)
    lab = {
        "cameras": [{"name": "c", "device": str(frames / "%d.png"), "calibration": "cam.yaml"}],
        "robots": [{"id": "m3-1", "tag_id": 1, "tag_size": TAG_SIZE, "tag_height": 0.2, "T_base_tag": np.eye(4).tolist()}],
        "floor": {},
    }
    (tmp_path / "lab.yaml").write_text(yaml.safe_dump(lab))
    received: list[tuple[str, str]] = []
    session = zenoh.open(listen)
    try:
        subscriber = session.declare_subscriber("m3lab/pose/**", lambda s: received.append((str(s.key_expr), bytes(s.payload.to_bytes()))))
        argv = ["localize", "--live", "--lab", str(tmp_path / "lab.yaml"), "--zenoh-config", str(tmp_path / "zenoh.json5")]
        assert main(argv) == 0
        deadline = time.monotonic() + 10
        printed = capsys.readouterr().out.splitlines()
        while len(received) < len(printed) and time.monotonic() < deadline:
            time.sleep(0.05)
        subscriber.undeclare()
    finally:
        session.close()
    assert len(printed) == 4
    assert received, "no pose arrived over zenoh"
    assert all(key == "m3lab/pose/m3-1" for key, _ in received)
    verifier = Verifier(key, POSE_CONTEXT)  # each pose sealed under the lab's key
    bodies = {verifier.open(payload, sender=LOCALIZER_SENDER).body.decode() for _, payload in received}
    assert bodies <= set(printed)  # the same records as stdout


def test_live_refuses_frames_of_another_size(tmp_path, capsys):
    save_calibration(tmp_path / "cam.yaml", figures_camera())
    cv2.imwrite(str(tmp_path / "0.png"), np.zeros((480, 640), np.uint8))
    lab = {
        "cameras": [{"name": "east", "device": str(tmp_path / "%d.png"), "calibration": "cam.yaml"}],
        "robots": [{"id": "r", "tag_id": 1, "tag_size": 0.1, "tag_height": 0.0, "T_base_tag": np.eye(4).tolist()}],
        "floor": {},
    }
    (tmp_path / "lab.yaml").write_text(yaml.safe_dump(lab))
    assert main(["localize", "--live", "--lab", str(tmp_path / "lab.yaml")]) == 2
    captured = capsys.readouterr()
    assert captured.out == ""
    assert "camera 'east' gives 640x480 frames" in captured.err and "1280x720" in captured.err


def test_localize_warns_when_the_tag_height_is_wrong(tmp_path, official_tags, capsys):
    truths = {2: floor_pose(0.1, 0.1, 0.5, 0.3)}  # the tag lies 0.3 m up
    images, calibrations = write_scene(tmp_path, official_tags, truths, [figures_camera()])
    base = ["localize", "--image", str(images[0]), "--calibration", str(calibrations[0]), "--tag-size", "0.1", "--json"]
    assert main([*base, "--tag-height", "0.3"]) == 0
    assert "warning" not in capsys.readouterr().err
    assert main(base) == 0  # told it lies on the floor
    err = capsys.readouterr().err
    expected = 2.5 / (2.5 - 0.3) - 1  # the camera is 2.5 m up: the tag looks this much larger on the floor
    assert f"tag 2 in camera 0 looks {expected:+.1%} in size" in err and "tag_height" in err


def test_recorded_frames_replay_to_the_same_poses(tmp_path, official_tags, capsys):
    camera = figures_camera(3, 10)
    save_calibration(tmp_path / "cam.yaml", camera)
    source = tmp_path / "source"
    source.mkdir()
    rng = np.random.default_rng(6)
    for k in range(3):
        image = render(camera, [tag_patch(official_tags[9], TAG_SIZE, floor_pose(0.2 * k - 0.2, 0.1, 1.0 * k))], rng=rng)
        cv2.imwrite(str(source / f"{k}.png"), image)
    robots = [{"id": "m3-9", "tag_id": 9, "tag_size": TAG_SIZE, "tag_height": 0.0, "T_base_tag": np.eye(4).tolist()}]

    def lab(device: str, name: str) -> str:
        path = tmp_path / name
        path.write_text(yaml.safe_dump({"cameras": [{"name": "top", "device": device, "calibration": "cam.yaml"}], "robots": robots, "floor": {}}))
        return str(path)

    live = lab(str(source / "%d.png"), "live.yaml")
    assert main(["localize", "--live", "--lab", live, "--record", str(tmp_path / "rec")]) == 0
    first = [json.loads(line) for line in capsys.readouterr().out.splitlines()]
    assert sorted(p.name for p in (tmp_path / "rec" / "top").iterdir()) == ["000000.png", "000001.png", "000002.png", "stamps.csv"]
    stamps = (tmp_path / "rec" / "top" / "stamps.csv").read_text().splitlines()[1:]
    assert [float(line.split(",")[1]) for line in stamps] == pytest.approx([r["stamp"] for r in first], abs=1e-6)
    assert main(["localize", "--live", "--lab", lab(str(tmp_path / "rec" / "top" / "%06d.png"), "replay.yaml")]) == 0
    again = [json.loads(line) for line in capsys.readouterr().out.splitlines()]
    assert [(r["x"], r["y"], r["yaw"]) for r in again] == [(r["x"], r["y"], r["yaw"]) for r in first]
    assert main(["localize", "--live", "--lab", live, "--record", str(tmp_path / "rec")]) == 2  # never over a recording
    assert "already holds files" in capsys.readouterr().err


@pytest.mark.parametrize("kind", ["white", "black", "noise"])
def test_localize_an_image_without_tags_finds_none(tmp_path, official_tags, capsys, kind):
    """White, black and noise images crashed in the edge refinement's remap with a traceback."""
    images, calibrations = write_scene(tmp_path, official_tags, {0: floor_pose(0, 0, 0)}, [figures_camera()])
    h, w = cv2.imread(str(images[0])).shape[:2]
    blank = {"white": np.full((h, w), 255, np.uint8), "black": np.zeros((h, w), np.uint8),
             "noise": np.random.default_rng(0).integers(0, 256, (h, w)).astype(np.uint8)}[kind]
    cv2.imwrite(str(images[0]), blank)
    assert main(["localize", "--image", str(images[0]), "--calibration", str(calibrations[0]), "--tag-size", "0.1", "--json"]) == 0
    out = capsys.readouterr()
    assert json.loads(out.out)["tags"] == {} and "Traceback" not in out.err
