"""The simulated lab's sensors: frame rates of the served Kinect and cameras, and `m3lab localize --live`
on two rendered overhead cameras, with each tag detector: frames per second and pose error by the truth.

    .venv/bin/python bench/bench_lab_sensors.py [--frames N] [--detectors apriltag,opencv] [--json]

The world (m3lab.world.World): the testbed built on the floor, two assembly robots and the
scanning robot driving circles of 0.35 m radius at 0.1 m/s (50 Hz steps) around the structure.
Two overhead cameras (`two_overhead_cameras`: 1280x720, f = 1000 px, k1 = -0.1, 2.5 m up, 1.6 m
apart, tilted 5 degrees to the middle) render the official tags from ../shared/tags; the Kinect
server renders the scanning robot's Kinect. The localizer runs as its own process, unchanged:
`m3lab localize --live --lab LAB --zenoh --detector D --frames N`, on the lab file's
`camera+tcp://` URLs; this process receives its signed poses over Zenoh (verifying each under the
lab's key, on `m3lab/pose/<robot>`) and scores each against the truth the cameras drew for that
frame (`TruthHistory`, by host clock).
"""

from __future__ import annotations

import argparse
import json
import math
import os
import socket
import subprocess
import sys
import tempfile
import threading
import time
from pathlib import Path

import yaml

REPO = Path(__file__).resolve().parent.parent
sys.path.insert(0, str(REPO))

from m3lab.behaviours.where import LOCALIZER_SENDER, POSE_CONTEXT, pose_key  # noqa: E402
from m3lab.coordinator.auth import Verifier  # noqa: E402
from m3lab.drivers.kinect_freenect.source import open_kinect  # noqa: E402
from m3lab.drivers.overhead_cams.calibration_file import save_calibration  # noqa: E402
from m3lab.drivers.overhead_cams.capture import Camera  # noqa: E402
from m3lab.mocks.lab_sensors import load_tag_images, serve_lab_sensors, two_overhead_cameras  # noqa: E402
from m3lab.mocks.localization_error import LocalizationMeter  # noqa: E402
from m3lab.perception.inspection.views import KinectMount  # noqa: E402
from m3lab.structure.loader import load_structure  # noqa: E402
from m3lab.world import World  # noqa: E402
from m3lab.world.bodies import RobotBody  # noqa: E402

TAGS = REPO.parent / "shared" / "tags"
#: robot, tag, role, centre of its circle, phase
ROBOTS = (("m3-1", 0, "assembly", (-1.0, 0.0), 0.35, 0.0), ("m3-2", 1, "assembly", (1.0, 0.0), 0.35, 2.0),
          ("scanner", 2, "scanning", (0.0, 0.0), 0.45, 4.0))  # the scanner circles the structure, as it patrols
SPEED_MPS, STEP_S = 0.1, 0.02
T_BASE_TAG = ((1.0, 0.0, 0.0, 0.05), (0.0, 1.0, 0.0, 0.0), (0.0, 0.0, 1.0, 0.42), (0.0, 0.0, 0.0, 1.0))


def circle_pose(centre: tuple[float, float], radius: float, phase: float, t: float,
                speed: float = SPEED_MPS) -> tuple[float, float, float]:
    a = phase + speed / radius * t
    return (centre[0] + radius * math.cos(a), centre[1] + radius * math.sin(a), a + math.pi / 2)


def build_world() -> World:
    structure = load_structure("testbed")
    world = World(structure, (0.0, 0.0, 0.0))
    for tile_id in structure.tiles:
        if tile_id not in world.standing_ids():
            planned = world.planned(tile_id)
            world.add_tile(planned.type.name, planned.position, planned.yaw, "standing", tile_id)
    for robot, tag, role, centre, radius, phase in ROBOTS:
        world.add_robot(RobotBody(robot, role, circle_pose(centre, radius, phase, 0.0), tag, T_base_tag=T_BASE_TAG))
    return world


def drive(world: World, stop: threading.Event, speed: float) -> None:
    t0 = time.monotonic()
    while not stop.wait(STEP_S):
        t = time.monotonic() - t0
        for robot, _tag, _role, centre, radius, phase in ROBOTS:
            world.move_robot(robot, circle_pose(centre, radius, phase, t, speed))


def source_rate(read, seconds: float) -> float:
    """Frames a second that `read()` gives, back to back for `seconds`."""
    read()
    n, t0 = 0, time.perf_counter()
    while time.perf_counter() - t0 < seconds:
        read()
        n += 1
    return n / (time.perf_counter() - t0)


def write_lab(folder: Path, sensors, world: World) -> Path:  # type: ignore[no-untyped-def]
    cameras = []
    for name, server in sensors.cameras.items():
        save_calibration(folder / f"{name}.yaml", server.camera)
        cameras.append({"name": name, "device": server.url, "calibration": f"{name}.yaml"})
    robots = [{"id": r.id, "role": r.role, "tag_id": r.tag_id, "tag_size": r.tag_size_m, "tag_height": r.tag_height_m,
               "T_base_tag": [list(row) for row in r.T_base_tag]} for r in world.snapshot().robots.values()]
    path = folder / "lab.yaml"
    path.write_text(yaml.safe_dump({"cameras": cameras, "robots": robots}))
    return path


def free_port() -> int:
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


def run_localizer(lab: Path, folder: Path, detector: str, frames: int, key: bytes, sensors, world: World) -> dict:  # type: ignore[no-untyped-def]
    import zenoh

    endpoint = f"tcp/127.0.0.1:{free_port()}"
    no_scouting = {"scouting": {"multicast": {"enabled": False}}}
    listen = zenoh.Config.from_json5(json.dumps({"mode": "peer", "listen": {"endpoints": [endpoint]}, **no_scouting}))
    config = folder / f"zenoh-{detector}.json5"
    config.write_text(json.dumps({"mode": "peer", "connect": {"endpoints": [endpoint]}, **no_scouting}))
    verifier = Verifier(key, POSE_CONTEXT)
    meter = LocalizationMeter(world.snapshot, sensors.truth)
    keys: set[str] = set()
    stamps: list[float] = []
    rejected = [0]
    lock = threading.Lock()

    def on_sample(sample) -> None:  # type: ignore[no-untyped-def]
        try:
            record = json.loads(verifier.open(bytes(sample.payload.to_bytes()), sender=LOCALIZER_SENDER).body)
        except Exception:  # noqa: BLE001 - counted: a pose that does not verify is never used
            rejected[0] += 1
            return
        with lock:
            keys.add(str(sample.key_expr))
            meter.add(record)
            stamps.append(record["stamp"])

    session = zenoh.open(listen)
    subscriber = session.declare_subscriber("m3lab/pose/**", on_sample)
    env = {**os.environ, "M3LAB_LAB_KEY": key.hex(), "PYTHONPATH": str(REPO)}
    argv = [sys.executable, "-m", "m3lab.cli.main", "localize", "--live", "--lab", str(lab), "--zenoh",
            "--zenoh-config", str(config), "--detector", detector, "--frames", str(frames)]
    t0 = time.monotonic()
    done = subprocess.run(argv, env=env, capture_output=True, text=True, timeout=600)
    wall = time.monotonic() - t0
    time.sleep(0.5)
    subscriber.undeclare()
    session.close()
    if done.returncode != 0:
        raise SystemExit(f"localize --detector {detector} failed: {done.stderr.strip()[-400:]}")
    printed = [json.loads(line) for line in done.stdout.splitlines()]
    frame_stamps = sorted({r["stamp"] for r in printed if r["robot"] == "scanner"})
    fps = (len(frame_stamps) - 1) / (frame_stamps[-1] - frame_stamps[0]) if len(frame_stamps) > 1 else math.nan
    summary = meter.summary()
    return {"detector": detector, "frames": frames, "records_printed": len(printed), "poses_received": len(stamps),
            "poses_rejected": rejected[0], "keys_ok": keys == {pose_key(r[0]) for r in ROBOTS},
            "localize_fps_hz": fps, "wall_s": wall, **summary,
            "unseen_by_robot": {r[0]: sum(1 for p in printed if p["robot"] == r[0] and not p["seen"]) for r in ROBOTS}}


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--frames", type=int, default=30, help="localizer frames per detector (default: %(default)s)")
    parser.add_argument("--detectors", default="apriltag,opencv")
    parser.add_argument("--rate-s", type=float, default=5.0, help="seconds to time each source alone (default: %(default)s)")
    parser.add_argument("--tags", type=Path, default=TAGS, help="the official tag images (default: %(default)s)")
    parser.add_argument("--speed-mps", type=float, default=SPEED_MPS, help="the robots' speed (0: still; default: %(default)s)")
    parser.add_argument("--json", action="store_true")
    args = parser.parse_args()
    world = build_world()
    stop = threading.Event()
    mover = threading.Thread(target=drive, args=(world, stop, args.speed_mps), daemon=True)
    mover.start()
    cams = two_overhead_cameras()
    tags = load_tag_images(args.tags) if args.tags.is_dir() else None
    out: dict = {"load_before": os.getloadavg()[0], "speed_mps": args.speed_mps}
    with tempfile.TemporaryDirectory() as tmp, \
            serve_lab_sensors(world.snapshot, {"scanner": KinectMount()}, {"west": cams[0], "east": cams[1]}, tags) as sensors:
        folder = Path(tmp)
        with Camera("west", sensors.cameras["west"].url, cams[0].image_size) as camera:
            out["camera_fps_hz"] = source_rate(camera.read, args.rate_s)
        kinect = open_kinect(sensors.kinects["scanner"].url)
        try:
            out["kinect_fps_hz"] = source_rate(kinect.grab, args.rate_s)
        finally:
            kinect.close()
        lab = write_lab(folder, sensors, world)
        key = os.urandom(32)
        out["localize"] = [run_localizer(lab, folder, d, args.frames, key, sensors, world) for d in args.detectors.split(",")]
    stop.set()
    out["load_after"] = os.getloadavg()[0]
    out["tags"] = "official images" if tags else "generated from OpenCV's dictionary"
    if args.json:
        print(json.dumps(out, indent=2))
        return 0
    print(f"robots driving at {args.speed_mps:g} m/s")
    print(f"served sources alone: camera (1280x720 grey, rendered) {out['camera_fps_hz']:.1f} frames/s, "
          f"Kinect (640x480 depth + RGB, ray cast) {out['kinect_fps_hz']:.1f} frames/s")
    print(f"{'detector':9s} {'frames/s':>9s} {'poses':>6s} {'rejected':>9s} {'pos p50 mm':>11s} {'pos p95 mm':>11s}"
          f" {'pos max mm':>11s} {'yaw p50 deg':>12s} {'yaw p95 deg':>12s} {'unseen':>7s}")
    for r in out["localize"]:
        print(f"{r['detector']:9s} {r['localize_fps_hz']:>9.2f} {r['poses_received']:>6d} {r['poses_rejected']:>9d}"
              f" {r['position_error_p50_m'] * 1000:>11.2f} {r['position_error_p95_m'] * 1000:>11.2f}"
              f" {r['position_error_max_m'] * 1000:>11.2f} {math.degrees(r['yaw_error_p50_rad']):>12.3f}"
              f" {math.degrees(r['yaw_error_p95_rad']):>12.3f} {r['unseen']:>7d}")
    print(f"signed poses on m3lab/pose/<robot>: {all(r['keys_ok'] for r in out['localize'])}; "
          f"load average {out['load_before']:.1f} before, {out['load_after']:.1f} after; tags: {out['tags']}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
