"""The simulated lab's sensors: a Kinect and overhead cameras rendered from the world and served on sockets,
read through the drivers' own source URLs, and every way the socket can fail."""

from __future__ import annotations

import json
import math
import socket
import sys
import threading
import time
from pathlib import Path

import numpy as np
import pytest
import yaml

sys.path.insert(0, str(Path(__file__).parent))

from world_standin import robot, snapshot, structure_tiles  # noqa: E402

from m3lab.behaviours.patrol import PatrolPlan  # noqa: E402
from m3lab.cli.main import main  # noqa: E402
from m3lab.drivers import framestream as fs  # noqa: E402
from m3lab.drivers.kinect_freenect.calibration import KinectCalibration  # noqa: E402
from m3lab.drivers.kinect_freenect.source import open_kinect  # noqa: E402
from m3lab.drivers.kinect_freenect.stream import StreamKinect  # noqa: E402
from m3lab.drivers.overhead_cams.calibration_file import save_calibration  # noqa: E402
from m3lab.drivers.overhead_cams.capture import Camera  # noqa: E402
from m3lab.errors import DeviceError, ProtocolError  # noqa: E402
from m3lab.mocks.lab_sensors import KinectFrameServer, load_tag_images, serve_lab_sensors, two_overhead_cameras  # noqa: E402
from m3lab.mocks.localization_error import localization_error  # noqa: E402
from m3lab.perception.inspection import TileState, VirtualStructure, inspect_view  # noqa: E402
from m3lab.perception.inspection.views import KinectMount  # noqa: E402
from m3lab.perception.render_overhead import floor_pose  # noqa: E402
from m3lab.structure.loader import load_structure  # noqa: E402
from m3lab.world import World  # noqa: E402
from m3lab.world.bodies import RobotBody  # noqa: E402

STRUCTURE_POSE = (0.3, -0.2, 0.4)
TAKEN = 8


@pytest.fixture(scope="module")
def testbed():
    return load_structure("testbed")


@pytest.fixture(scope="module")
def world(testbed):
    """A World: the testbed built on the floor but for tile 8 (its placement failed); the scanning
    robot at a patrol view, the two assembly robots beside the structure."""
    world = World(testbed, STRUCTURE_POSE)
    for tile_id in testbed.tiles:
        if tile_id not in world.standing_ids() and tile_id != TAKEN:
            planned = world.planned(tile_id)
            world.add_tile(planned.type.name, planned.position, planned.yaw, "standing", tile_id)
    view = PatrolPlan(STRUCTURE_POSE[:2], 0.8, 6).viewpoints()[0]
    for body in (RobotBody("scanner", "scanning", view, 2), RobotBody("m3-1", "assembly", (0.45, 0.45, -1.2), 0),
                 RobotBody("m3-2", "assembly", (0.9, -0.7, 2.5), 1)):
        world.add_robot(body)
    return world


@pytest.fixture(scope="module")
def scene(world):
    return world.snapshot()


@pytest.fixture(scope="module")
def kinect_server(world):
    with KinectFrameServer(world.snapshot, "scanner", seed=1) as server:
        yield server


def test_kinect_url_frames_inspect_to_the_standing_tiles(kinect_server, scene, testbed):
    assert kinect_server.url.startswith("kinect+tcp://127.0.0.1:")
    kinect = open_kinect(kinect_server.url)
    try:
        frame = kinect.grab()
        kinect.set_tilt(-2.0)
        assert kinect.tilt().tilt_deg == -2.0
    finally:
        kinect.close()
    assert frame.depth.shape == (480, 640) and frame.depth.dtype == np.uint16 and frame.depth_format == "11bit"
    assert frame.rgb.shape == (480, 640, 3) and frame.tilt.tilt_deg == 0.0
    cal = KinectCalibration()
    virtual = VirtualStructure(testbed, sorted(testbed.tiles), floor_pose(*STRUCTURE_POSE))
    result = inspect_view(frame.depth_metres(cal), KinectMount().T_world_camera(scene.robots["scanner"].pose), virtual, cal)
    assert result.aligned
    assert result.states[TAKEN] is TileState.MISSING
    standing = [t for t in testbed.tiles if t != TAKEN]
    assert not [t for t in standing if result.states[t] is TileState.MISSING]
    assert sum(result.states[t] is TileState.PRESENT for t in standing) >= 10


def test_kinect_gives_mm_depth_and_no_rgb_when_asked(kinect_server):
    with StreamKinect(kinect_server.url, "mm", rgb=False) as kinect:
        frame = kinect.grab()
    assert frame.rgb is None and frame.depth_format == "mm"
    valid = frame.depth[frame.depth > 0]
    assert valid.size > 100_000 and 400 <= valid.min() and valid.max() <= 5000


def test_a_server_killed_mid_stream_is_a_device_error_at_once(scene):
    renders = 0

    def snapshot():  # type: ignore[no-untyped-def]
        nonlocal renders
        renders += 1
        if renders == 2:  # the server dies while the second frame renders, however fast the machine
            server.stop()
        return scene

    server = KinectFrameServer(snapshot, "scanner", seed=2).start()
    kinect = open_kinect(server.url)
    kinect.grab()
    t0 = time.monotonic()
    with pytest.raises(DeviceError, match="closed the connection|connection failed|cannot send"):
        kinect.grab()
    assert time.monotonic() - t0 < 1.5
    with pytest.raises(DeviceError, match="connection is closed"):
        kinect.grab()
    with pytest.raises(DeviceError, match="cannot connect"):
        open_kinect(server.url)


def _one_shot_server(reply: bytes | None):
    """A listener that answers the first request with `reply` (None: never answers); its URL and thread."""
    listener = socket.socket()
    listener.bind(("127.0.0.1", 0))
    listener.listen(1)

    def serve() -> None:
        conn, _ = listener.accept()
        with conn:
            conn.recv(4096)
            if reply is not None:
                conn.sendall(reply)
            time.sleep(1.5)
        listener.close()

    threading.Thread(target=serve, daemon=True).start()
    return f"kinect+tcp://127.0.0.1:{listener.getsockname()[1]}"


def test_a_silent_server_times_out():
    kinect = StreamKinect(_one_shot_server(None), timeout_s=0.3)
    t0 = time.monotonic()
    with pytest.raises(DeviceError, match="no answer within"):
        kinect.grab()
    assert time.monotonic() - t0 < 1.0


TILT = {"tilt_raw": 0, "accel_raw": [0, 0, 0], "status": 0}
FRAME = {**TILT, "timestamp": 1, "time": 1.0, "depth_format": "11bit"}


@pytest.mark.parametrize("reply, message", [
    (b"HTTP/1.1 200 OK\r\nContent-Type: text/html\r\n\r\n<html></html>", "not a frame stream"),
    (fs.HEADER.pack(fs.MAGIC, 1, fs.REPLY, 10, 2**31), "more than the"),
    (fs.HEADER.pack(fs.MAGIC, 9, fs.REPLY, 2, 2) + b"{}", "version 9"),
    (fs.HEADER.pack(fs.MAGIC, 1, fs.REPLY, 5, 5) + b"{nope", "not JSON"),
    (fs.encode(fs.REPLY, FRAME, [("depth", np.zeros((240, 320), np.uint16))]), r"expected <u2 \(480, 640\)"),
    (fs.encode(fs.REPLY, FRAME, [("depth", np.zeros((480, 640), np.float32))]), "is <f4"),
    (fs.encode(fs.REPLY, FRAME, [("depth", np.full((480, 640), 4000, np.uint16))]), "over the 11bit range"),
    (fs.encode(fs.REPLY, FRAME, [("colour", np.zeros((480, 640), np.uint16))]), "unexpected array"),
    (fs.encode(fs.REPLY, FRAME) , "no depth"),
    (fs.encode(fs.REPLY, {**FRAME, "tilt_raw": 900}, [("depth", np.zeros((480, 640), np.uint16))]), "tilt state out of range"),
    (fs.encode(fs.REPLY, {**FRAME, "time": "soon"}, [("depth", np.zeros((480, 640), np.uint16))]), "bad reply"),
    (fs.encode(fs.REPLY, FRAME, [("depth", np.zeros((480, 640), np.uint16))])[:-7] + b"", "no answer within|closed"),
])
def test_garbage_from_the_server_is_refused_with_one_line(reply, message):
    kinect = StreamKinect(_one_shot_server(reply), rgb=False, timeout_s=0.5)
    with pytest.raises((ProtocolError, DeviceError), match=message) as caught:
        kinect.grab()
    assert "\n" not in str(caught.value) and len(str(caught.value)) < 300
    with pytest.raises(DeviceError):  # a stream out of step is never read again
        kinect.grab()


def test_garbage_sent_to_the_server_gets_one_error_line_and_others_are_served(kinect_server):
    with socket.create_connection(("127.0.0.1", int(kinect_server.url.rsplit(":", 1)[1])), timeout=2) as sock:
        sock.sendall(b"GET / HTTP/1.1\r\nHost: x\r\n\r\n")
        reply = fs.read_message(sock, "test", 4096, 2.0)
    assert reply.kind == fs.ERROR and "not a frame stream" in reply.meta["error"] and "\n" not in reply.meta["error"]
    with StreamKinect(kinect_server.url, rgb=False) as kinect:
        with pytest.raises(DeviceError, match="outside the Kinect's range"):
            kinect.set_tilt(40.0)
        assert kinect.grab().depth.shape == (480, 640)  # a refused request leaves the connection usable


def test_kinect_url_is_checked():
    for url, message in [("kinect+tcp://nohost", "HOST:PORT"), ("kinect+tcp://127.0.0.1:99999", "HOST:PORT"),
                         ("kinect+unix://relative.sock", "ABSOLUTE")]:
        with pytest.raises(Exception, match=message):
            open_kinect(url)


@pytest.fixture(scope="module")
def lab_scene(testbed):
    robots = [robot("m3-1", (-0.6, 0.3, 0.3), 0), robot("m3-2", (0.5, -0.4, 2.0), 1), robot("scanner", (0.1, 0.55, -1.0), 2, "scanning")]
    return snapshot(robots, structure_tiles(testbed, (0.0, -0.1, 0.0)))


def _write_lab(tmp_path: Path, sensors, scene) -> Path:
    cameras = []
    for (name, server) in sensors.cameras.items():
        save_calibration(tmp_path / f"{name}.yaml", server.camera)
        cameras.append({"name": name, "device": server.url, "calibration": f"{name}.yaml"})
    robots = [{"id": r.id, "role": r.role, "tag_id": r.tag_id, "tag_size": r.tag_size_m, "tag_height": r.tag_height_m,
               "T_base_tag": [list(row) for row in r.T_base_tag]} for r in scene.robots.values()]
    path = tmp_path / "lab.yaml"
    path.write_text(yaml.safe_dump({"cameras": cameras, "robots": robots}))
    return path


def test_localize_live_on_served_cameras_finds_every_robot(tmp_path, lab_scene, shared_dir, capsys):
    cams = two_overhead_cameras()
    tags = load_tag_images(shared_dir / "tags")  # the official images
    assert {0, 1, 2} <= set(tags)
    with serve_lab_sensors(lambda: lab_scene, {}, {"west": cams[0], "east": cams[1]}, tags) as sensors:
        lab = _write_lab(tmp_path, sensors, lab_scene)
        assert main(["localize", "--live", "--lab", str(lab), "--frames", "2", "--detector", "apriltag"]) == 0
        records = [json.loads(line) for line in capsys.readouterr().out.splitlines()]
        summary = localization_error(lambda: lab_scene, records, sensors.truth)
    assert len(records) == 6 and all(r["seen"] for r in records)
    assert {tuple(r["cameras"]) for r in records if r["robot"] == "scanner"} == {("west", "east")}
    for r in records:
        x, y, yaw = lab_scene.robots[r["robot"]].pose
        assert math.hypot(r["x"] - x, r["y"] - y) < 0.01
        assert abs(math.remainder(r["yaw"] - yaw, math.tau)) < math.radians(1.0)
    assert summary["samples"] == 6 and summary["position_error_p95_m"] < 0.01


def test_a_dead_camera_server_is_a_device_error(lab_scene):
    cams = two_overhead_cameras()
    sensors = serve_lab_sensors(lambda: lab_scene, {}, {"west": cams[0]})
    url = sensors.cameras["west"].url
    camera = Camera("west", url, cams[0].image_size)
    assert camera.read().image.shape == (720, 1280)
    sensors.stop()
    t0 = time.monotonic()
    with pytest.raises(DeviceError):
        camera.read()
    assert time.monotonic() - t0 < 1.0
    with pytest.raises(DeviceError, match="cannot connect"):
        Camera("west", url, cams[0].image_size)


def test_a_camera_of_another_size_is_refused(lab_scene):
    cams = two_overhead_cameras()
    with serve_lab_sensors(lambda: lab_scene, {}, {"west": cams[0]}) as sensors:
        camera = Camera("west", sensors.cameras["west"].url, (640, 480))
        with pytest.raises(ProtocolError, match=r"expected \|u1 \(480, 640\)|more than the"):
            camera.read()


def test_kinect_grab_records_a_served_kinect(kinect_server, tmp_path, capsys):
    from m3lab.drivers.kinect_freenect.fakenect import FakenectReader

    out = tmp_path / "rec"
    assert main(["kinect", "grab", "--port", kinect_server.url, "--out", str(out), "--frames", "2", "--json"]) == 0
    assert json.loads(capsys.readouterr().out)["frames"] == 2
    frames = list(FakenectReader(out).frames(with_rgb=True))
    assert len(frames) == 2 and frames[0].depth.shape == (480, 640) and frames[0].rgb is not None


def test_check_probes_a_served_kinect(kinect_server):
    from m3lab.runtime.check import probe_kinect

    probe = probe_kinect(kinect_server.url)
    assert probe["frame_px"] == [640, 480] and probe["rgb"] and probe["valid_depth_px"] > 100_000


def test_localization_error_by_the_truth(scene):
    x, y, yaw = scene.robots["m3-1"].pose
    records = [{"robot": "m3-1", "stamp": 1.0, "seen": True, "x": x + 0.003, "y": y - 0.004, "yaw": yaw + 0.01},
               {"robot": "m3-1", "stamp": 2.0, "seen": True, "x": x, "y": y, "yaw": yaw - math.tau},
               {"robot": "m3-2", "stamp": 2.0, "seen": False}, {"robot": "ghost", "stamp": 2.0, "seen": True, "x": 0, "y": 0, "yaw": 0}]
    summary = localization_error(lambda: scene, records)
    assert summary["samples"] == 2 and summary["unseen"] == 2
    assert summary["position_error_max_m"] == pytest.approx(0.005)
    assert summary["yaw_error_max_rad"] == pytest.approx(0.01)
    assert summary["by_robot"]["m3-1"]["samples"] == 2


def test_kinect_on_a_unix_socket(world, tmp_path):
    path = tmp_path / "kinect.sock"
    with KinectFrameServer(world.snapshot, "scanner", seed=3, unix_path=path) as server:
        assert server.url == f"kinect+unix://{path}"
        with open_kinect(server.url) as kinect:
            assert kinect.grab().depth.shape == (480, 640)
    assert not path.exists()  # the server removes its socket


def test_thinning_no_readings_gives_none():
    """A scan through the served Kinect found it: an alignment that moves every reading off S_a left
    nothing to thin, and the inspection raised a ValueError instead of refusing the view."""
    from m3lab.perception.inspection.pipeline import voxel_thinned

    assert voxel_thinned(np.zeros((0, 3)), 0.005).shape == (0, 3)



def test_a_served_frame_is_stamped_when_it_was_rendered(lab_scene):
    cams = two_overhead_cameras()
    with serve_lab_sensors(lambda: lab_scene, {}, {"west": cams[0]}) as sensors:
        camera = Camera("west", sensors.cameras["west"].url, cams[0].image_size)
        before = time.time()  # the request goes out in grab(); the server may render before grab() returns
        frame = camera.retrieve(camera.grab())
        assert before <= frame.stamp <= time.time() and sensors.truth.at(frame.stamp, within_s=1e-6) is not None


@pytest.mark.parametrize("taken", ["soon", float("nan"), 1.0, time.time() + 3600])
def test_a_frame_time_outside_the_request_is_refused(taken):
    image = np.zeros((720, 1280), np.uint8)
    url = _one_shot_server(fs.encode(fs.REPLY, {"time": taken}, [("image", image)])).replace("kinect+", "camera+")
    camera = Camera("west", url, (1280, 720))
    with pytest.raises(ProtocolError, match="frame time"):
        camera.read()
