"""What `m3lab run`'s live view shows beyond the run log: the robots' taps, the localizer's poses
and pictures over a real Zenoh session on loopback, and a simulated lab's truth file."""

from __future__ import annotations

import json
import threading
import time
from types import SimpleNamespace

import numpy as np
import pytest

from m3lab.behaviours.where import pose_key, pose_signer
from m3lab.coordinator.runtime import zenoh_config
from m3lab.coordinator.team import free_tcp_ports
from m3lab.runtime.live import LiveFeed, camera_key, camera_signer, image_pixels, image_record
from m3lab.runtime.taps import FrameTap, ScanTap, view_pixels, view_record
from m3lab.viz.events import BehaviourTransition, Image, LaserScan, RobotPose, RobotState

KEY = bytes(range(32))


class Views:
    """A RunViews stand-in: what was emitted."""

    def __init__(self) -> None:
        self.events: list = []
        self.lock = threading.Lock()

    def emit(self, event) -> None:  # type: ignore[no-untyped-def]
        with self.lock:
            self.events.append(event)

    def of(self, kind: type) -> list:
        with self.lock:
            return [e for e in self.events if isinstance(e, kind)]


def lab(prefix: str = "live") -> SimpleNamespace:
    return SimpleNamespace(network=SimpleNamespace(prefix=prefix), time_dilation=1.0,
                           robots=[SimpleNamespace(id="m3-1")], cameras=[SimpleNamespace(name="north")])


def test_a_scan_tap_passes_every_scan_and_says_one_a_period() -> None:
    scans = [SimpleNamespace(angles=np.linspace(-1.0, 1.0, 9), ranges=np.array([1.0, np.nan, 2.0, 3.0, 4.0, 5.0, 6.0, 7.0, 8.0]))
             for _ in range(5)]
    said: list[dict] = []
    urg = SimpleNamespace(stream=lambda **kw: iter(scans), stats="the driver's")
    tap = ScanTap(urg, said.append, period_s=3600.0)
    assert list(tap.stream(newest=True)) == scans and tap.stats == "the driver's"
    (record,) = said
    assert record["kind"] == "laser_scan" and record["ranges_m"] == [1.0, 2.0, 4.0, 6.0, 8.0]   # every 2nd step
    assert record["angle_min_rad"] == -1.0 and record["angle_step_rad"] == pytest.approx(0.5)


def test_a_kinect_view_is_said_shrunk_and_comes_back_in_millimetres() -> None:
    depth = np.full((480, 640), 1.2345)
    depth[0, 0] = np.nan
    frame = SimpleNamespace(depth_metres=lambda calibration=None: depth)
    said: list[dict] = []
    assert FrameTap(SimpleNamespace(grab=lambda: frame), said.append).grab() is frame
    pixels = view_pixels(said[0])
    assert pixels.shape == (120, 160) and pixels.dtype == np.uint16 and pixels[0, 0] == 0 and pixels[1, 1] == 1234
    assert view_pixels(view_record(depth, 8)).shape == (60, 80)
    with pytest.raises(ValueError):
        view_pixels({**said[0], "width": 161})


def test_the_robots_records_become_transitions_states_scans_and_views() -> None:
    views = Views()
    feed = LiveFeed(views, lab(), KEY)
    feed.robot_event("m3-1", {"kind": "transition", "machine": "FetchAndPlace", "event": "arrived",
                              "from": "to_cache", "to": "aligning_to_cache", "reason": ""}, 3.0)
    feed.robot_event("m3-1", {"kind": "laser_scan", "angle_min_rad": -0.5, "angle_step_rad": 0.5,
                              "ranges_m": [1.0, 0.0, 2.0]}, 3.5)
    feed.robot_event("scanner", {**view_record(np.ones((8, 8)), 2), "t": 4.0}, 4.0)
    feed.robot_event("m3-1", {"kind": "laser_scan", "ranges_m": "garbage"}, 5.0)
    (transition,) = views.of(BehaviourTransition)
    assert transition.target == "aligning_to_cache" and views.of(RobotState)[0].behaviour == "aligning_to_cache"
    (scan,) = views.of(LaserScan)
    assert scan.angles_rad == (-0.5, 0.0, 0.5) and scan.ranges_m == (1.0, 0.0, 2.0)
    (image,) = views.of(Image)
    assert image.camera == "kinect" and image.robot == "scanner" and image.pixels.shape == (4, 4)
    assert feed.rejected["robot_laser_scan"] == 1


def test_the_localizers_poses_and_pictures_are_shown_and_forged_ones_are_not() -> None:
    import zenoh

    port = free_tcp_ports(1)[0]
    publisher = zenoh.open(zenoh_config([f"tcp/127.0.0.1:{port}"], []))
    listener = zenoh.open(zenoh_config([], [f"tcp/127.0.0.1:{port}"]))
    views = Views()
    feed = LiveFeed(views, lab(), KEY, listener, pose_hz=1000.0)
    t0 = time.monotonic()
    feed.start(lambda: time.monotonic() - t0)
    try:
        time.sleep(0.5)  # the subscriptions reach the publisher
        poses = publisher.declare_publisher(pose_key("m3-1", "live"))
        pictures = publisher.declare_publisher(camera_key("north", "live"))
        signer, forger = pose_signer(KEY), pose_signer(bytes(32))
        grey = np.arange(64 * 48, dtype=np.uint8).reshape(48, 64)
        for k in range(5):
            record = json.dumps({"robot": "m3-1", "seen": True, "stamp": 1.0 + k, "x": 0.5, "y": 0.25 + 0.01 * k, "yaw": 0.0})
            poses.put(signer.seal(record.encode()))
            poses.put(forger.seal(json.dumps({"robot": "m3-1", "seen": True, "stamp": 1.5 + k, "x": 3.0, "y": 3.0,
                                              "yaw": 0.0}).encode()))
            time.sleep(0.02)  # apart by more than the feed's 1 ms between two poses shown
        pictures.put(camera_signer(KEY).seal(image_record("north", 1.0, grey)))
        pictures.put(camera_signer(bytes(32)).seal(image_record("north", 2.0, grey)))
        pictures.put(b"not sealed")
        deadline = time.monotonic() + 5.0
        while time.monotonic() < deadline and (len(views.of(RobotPose)) < 5 or not views.of(Image)
                                               or feed.rejected["camera_forged"] < 1 or sum(feed.rejected.values()) < 2):
            time.sleep(0.05)
    finally:
        feed.close()
        listener.close()
        publisher.close()
    estimated = views.of(RobotPose)
    assert len(estimated) == 5 and all(p.source == "estimated" and p.pose.x_m == 0.5 for p in estimated)
    (image,) = views.of(Image)
    assert image.camera == "north" and np.array_equal(image.pixels, grey[::4, ::4])
    assert feed.rejected["camera_forged"] >= 1 and sum(feed.rejected.values()) >= 2
    assert np.array_equal(image_pixels(json.loads(image_record("north", 0.0, grey, shrink=1))), grey)


def test_a_simulated_labs_truth_file_is_shown_as_it_is_written(tmp_path) -> None:
    views = Views()
    truth = tmp_path / "truth.jsonl"
    feed = LiveFeed(views, lab(), KEY, truth_file=truth, pose_hz=1000.0)
    feed.start(lambda: 0.0)
    epoch = time.time()
    try:
        with truth.open("w") as out:
            for k in range(3):
                out.write(json.dumps({"stamp": epoch + 0.1 * k, "robots": {"m3-1": [0.1 * k, 0.0, 0.0]}}) + "\n")
                out.flush()
            out.write('{"stamp": "half a li')   # a line still being written is not read yet
            out.flush()
            deadline = time.monotonic() + 5.0
            while time.monotonic() < deadline and len(views.of(RobotPose)) < 3:
                time.sleep(0.05)
    finally:
        feed.close()
    poses = views.of(RobotPose)
    assert [round(p.pose.x_m, 3) for p in poses] == [0.0, 0.1, 0.2] and all(p.source == "true" for p in poses)
    assert [round(p.t, 2) for p in poses] == [0.0, 0.1, 0.2]


def test_a_truth_file_in_no_folder_is_one_line_and_a_bad_byte_in_it_does_not_stop_its_reader(tmp_path, capsys) -> None:
    from pathlib import Path

    from m3lab.cli.main import main

    lab_file = Path(__file__).parents[2] / "examples" / "lab.yaml"
    assert main(["run", "--lab", str(lab_file), "--truth", str(tmp_path / "none" / "truth.jsonl")]) == 2
    assert "--truth" in capsys.readouterr().err
    views, truth = Views(), tmp_path / "truth.jsonl"
    truth.write_bytes(b'{"stamp": 1e99, "robots": {"m3-1": [0.0, 0.0, 0.0]}, "x": "caf\xe9"}\n')
    feed = LiveFeed(views, lab(), KEY, truth_file=truth)
    feed.start(lambda: 0.0)
    try:
        deadline = time.monotonic() + 5.0
        while time.monotonic() < deadline and not feed.rejected["truth_garbage"] and not views.of(RobotPose):
            time.sleep(0.05)
    finally:
        feed.close()
    assert len(views.of(RobotPose)) == 1   # read, not a dead thread: the bad byte is replaced
