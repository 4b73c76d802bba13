"""`m3lab localize`: tag poses on the floor from still images, or robot poses live from the cameras."""

from __future__ import annotations

import argparse
import json
import logging
import sys
import time
from pathlib import Path
from typing import TYPE_CHECKING, Any

from m3lab.cli.argtypes import finite_float, positive_float, positive_int
from m3lab.cli.output import print_json, print_table
from m3lab.errors import ConfigError, DeviceError

if TYPE_CHECKING:
    import numpy as np

    from m3lab.drivers.overhead_cams.calibration_file import CameraCalibration
    from m3lab.labconfig import LabConfig

ZENOH_KEY = "<network.prefix>/pose/<robot id>"  # m3lab.behaviours.where.pose_key, the lab file's prefix
log = logging.getLogger(__name__)
#: how often `--zenoh` publishes each camera's picture, shrunk, for `m3lab run`'s live view (m3lab.runtime.live)
PICTURE_PERIOD_S = 2.0


def register(subparsers: argparse._SubParsersAction) -> None:
    p = subparsers.add_parser(
        "localize",
        help="floor poses of AprilTags (still images) or of robots (live cameras)",
        description="Localize tag36h11 tags in still images (--image/--calibration), or run the lab's "
        "overhead cameras and publish every robot's base_link pose (--live --lab).",
    )
    p.set_defaults(func=run)
    p.defer(_add_arguments)


def _add_arguments(p: argparse.ArgumentParser) -> None:
    from m3lab.drivers.overhead_cams.pose import METHODS
    from m3lab.drivers.overhead_cams.tags import BACKENDS

    p.add_argument("--image", action="append", default=[], metavar="IMG", help="an image; repeat for more cameras")
    p.add_argument("--calibration", action="append", default=[], metavar="CAM.yaml", help="its camera's calibration, in the same order")
    p.add_argument("--tag-size", type=positive_float, metavar="M", help="edge of the tags' black square, metres")
    p.add_argument("--tag-height", type=finite_float, default=0.0, metavar="M", help="height of the tags' plane above the floor (default 0)")
    p.add_argument("--method", choices=METHODS, default="plane", help="plane: intersect rays with the tag plane (default); pnp: free solvePnP")
    p.add_argument("--detector", choices=BACKENDS, default="apriltag",
                   help="tag detector: apriltag (AprilTag 3, the default: finds small and degraded tags, about 184 ms "
                   "of CPU a 1280x720 frame), opencv (OpenCV's ArucoDetector, about 10 ms: keeps a live localizer up "
                   "with the cameras), or both")
    p.add_argument("--live", action="store_true", help="run the cameras of --lab and print one JSON line per robot and frame")
    p.add_argument("--lab", type=Path, metavar="LAB.yaml", help="the lab config (cameras, robots)")
    p.add_argument("--frames", type=positive_int, metavar="N", help="live: stop after N frames (default: run until interrupted)")
    p.add_argument("--record", type=Path, metavar="DIR", help="live: also save every frame, lossless, as DIR/<camera>/%%06d.png "
                   "with DIR/<camera>/stamps.csv; replay with device: DIR/<camera>/%%06d.png")
    p.add_argument("--zenoh", action="store_true", help=f"live: also publish each pose with eclipse-zenoh on {ZENOH_KEY}")
    p.add_argument("--zenoh-config", type=Path, metavar="FILE.json5", help="live: the zenoh session's config (default: zenoh's, peer with scouting)")
    p.add_argument("--json", action="store_true", help="print JSON (still images)")


def run(args: argparse.Namespace) -> int:
    from m3lab.labconfig import load_lab_config

    if args.live:
        if args.lab is None:
            raise ConfigError("--live needs --lab LAB.yaml")
        return run_live(load_lab_config(args.lab), args.method, args.frames, args.zenoh, args.zenoh_config, args.record,
                        args.detector)
    return run_images(args)


def run_images(args: argparse.Namespace) -> int:
    import numpy as np

    from m3lab.drivers.overhead_cams.calibration_file import load_calibration
    from m3lab.drivers.overhead_cams.robots import TagSpec, disagreements, fuse_observations, observe, scale_warnings
    from m3lab.drivers.overhead_cams.tags import TagDetector

    if not args.image:
        raise ConfigError("give --image IMG with --calibration CAM.yaml (or --live --lab LAB.yaml)")
    if len(args.image) != len(args.calibration):
        raise ConfigError(f"{len(args.image)} --image but {len(args.calibration)} --calibration: give one calibration per image")
    if args.tag_size is None or args.tag_size <= 0:
        raise ConfigError("--tag-size: give the edge of the tags' black square in metres (> 0)")
    cameras = [load_calibration(c) for c in args.calibration]
    for camera in cameras:
        camera.require_pose()
    frames = [read_image(path, camera) for path, camera in zip(args.image, cameras)]
    observations = observe(frames, cameras, TagSpec(args.tag_size, args.tag_height), TagDetector(backend=args.detector), args.method)
    for message in [*scale_warnings(observations).values(), *disagreements(observations).values()]:
        log.warning("%s", message)
    tags = fuse_observations(observations)
    result = {
        "tags": {
            str(tag_id): {"x": est.pose.x, "y": est.pose.y, "yaw": est.pose.yaw, "cameras": est.cameras}
            for tag_id, est in tags.items()
        }
    }
    if args.json:
        print_json(result)
    else:
        rows = [
            [tag_id, f"{t['x']:.4f}", f"{t['y']:.4f}", f"{np.degrees(t['yaw']):.2f}", ",".join(map(str, t["cameras"]))]
            for tag_id, t in result["tags"].items()
        ]
        print_table(["tag", "x [m]", "y [m]", "yaw [deg]", "cameras"], rows)
        if not rows:
            print("no tag36h11 tag found", file=sys.stderr)
    return 0


def read_image(path: str, camera: CameraCalibration) -> np.ndarray:
    import cv2

    image = cv2.imread(path, cv2.IMREAD_GRAYSCALE)
    if image is None:
        raise ConfigError(f"cannot read image {path} (missing, or not an image)")
    h, w = image.shape
    if (w, h) != tuple(camera.image_size):
        raise ConfigError(f"{path} is {w}x{h} but {camera.source} is calibrated for {camera.image_size[0]}x{camera.image_size[1]}")
    return image


def run_live(
    lab: LabConfig,
    method: str,
    frames: int | None,
    use_zenoh: bool = False,
    zenoh_config: Path | None = None,
    record: Path | None = None,
    detector: str = "apriltag",
) -> int:
    """Grab from every camera, localize every robot, print one JSON line per robot and step."""
    import cv2
    import numpy as np

    from m3lab.drivers.overhead_cams.calibration_file import load_calibration
    from m3lab.drivers.overhead_cams.capture import Camera, EndOfStream, grab_all
    from m3lab.drivers.overhead_cams.robots import TagSpec, disagreements, fuse_observations, observe, scale_warnings
    from m3lab.drivers.overhead_cams.tags import TagDetector

    calibrations = [load_calibration(c.calibration) for c in lab.cameras]
    for calibration in calibrations:
        calibration.require_pose()
    specs = {r.tag_id: TagSpec(r.tag_size, r.tag_height) for r in lab.robots}
    tag_detector = TagDetector(backend=detector)
    recorder = Recorder(record, [c.name for c in lab.cameras]) if record is not None else None
    publish = _ZenohPublisher(lab, zenoh_config) if use_zenoh or zenoh_config else None
    cameras: list[Camera] = []
    try:
        for config, calibration in zip(lab.cameras, calibrations):
            cameras.append(Camera(config.name, config.device, calibration.image_size, config.focus, config.exposure))
        step = 0
        reported: set[tuple[str, int, int]] = set()  # warnings already given, not repeated every frame
        last_seen: dict[int, tuple[float, float]] = {}  # each tag's last fused place: a missed tag is looked for there
        while frames is None or step < frames:
            try:
                shot = grab_all(cameras)
            except EndOfStream as end:
                print(f"m3lab localize: {end}", file=sys.stderr)
                break
            images = [cv2.cvtColor(f.image, cv2.COLOR_BGR2GRAY) if f.image.ndim == 3 else f.image for f in shot]
            for frame, image, calibration in zip(shot, images, calibrations):
                if (image.shape[1], image.shape[0]) != tuple(calibration.image_size):
                    raise DeviceError(
                        f"camera {frame.camera!r} gives {image.shape[1]}x{image.shape[0]} frames but "
                        f"{calibration.source} is calibrated for {calibration.image_size[0]}x{calibration.image_size[1]}"
                    )
            stamps = [f.stamp for f in shot]
            if recorder is not None:
                recorder.write(step, shot)
            observations = observe(images, calibrations, specs, tag_detector, method, stamps, expected=last_seen)
            warnings = [(("size", *k), m) for k, m in scale_warnings(observations).items()]
            warnings += [(("pair", *k), m) for k, m in disagreements(observations).items()]
            for key, message in warnings:
                if key not in reported:  # once per tag and camera, and once per camera pair
                    reported.add(key)
                    log.warning("%s", message)
            if publish is not None:
                publish.pictures(stamps, [c.name for c in lab.cameras], images)
            tags = fuse_observations(observations)
            last_seen.update({tag_id: (t.pose.x, t.pose.y) for tag_id, t in tags.items()})
            for record in robot_records(lab, tags, float(np.mean(stamps)), [c.name for c in lab.cameras]):
                line = json.dumps(record)
                print(line, flush=True)
                if publish is not None:
                    publish(record["robot"], line)
            step += 1
    finally:
        for camera in cameras:
            camera.close()
        if publish is not None:
            publish.close()
    return 0


def robot_records(lab: LabConfig, tags: dict, step_stamp: float, camera_names: list[str]) -> list[dict[str, Any]]:
    """One record per robot: its base_link pose when its tag was seen, else `seen: false` and no pose."""
    from m3lab.drivers.overhead_cams.robots import base_pose_from_tag

    records = []
    for robot in lab.robots:
        estimate = tags.get(robot.tag_id)
        if estimate is None:
            records.append({"robot": robot.id, "stamp": step_stamp, "seen": False})
            continue
        base = base_pose_from_tag(estimate.pose, robot.T_base_tag)
        records.append({
            "robot": robot.id, "stamp": estimate.stamp, "seen": True,
            "x": base.x, "y": base.y, "yaw": base.yaw,
            "sigma_xy": base.sigma_xy, "sigma_yaw": base.sigma_yaw,
            "cameras": [camera_names[i] for i in estimate.cameras],
        })
    return records


class Recorder:
    """Saves live frames as lossless image sequences that a lab config can name as its devices."""

    def __init__(self, folder: Path, cameras: list[str]) -> None:
        self.folders = {name: folder / name for name in cameras}
        for name, path in self.folders.items():
            if path.exists() and any(path.iterdir()):
                raise ConfigError(f"--record {folder}: {path} already holds files; choose a new folder")
        for path in self.folders.values():
            path.mkdir(parents=True, exist_ok=True)
            (path / "stamps.csv").write_text("frame,stamp\n")

    def write(self, step: int, shot: list) -> None:
        import cv2

        for frame in shot:
            path = self.folders[frame.camera]
            if not cv2.imwrite(str(path / f"{step:06d}.png"), frame.image):
                raise ConfigError(f"--record: cannot write {path / f'{step:06d}.png'}")
            with open(path / "stamps.csv", "a") as stamps:
                stamps.write(f"{step},{frame.stamp:.6f}\n")


class _ZenohPublisher:
    """Publishes JSON poses on `<prefix>/pose/<robot id>` (the lab file's network prefix), one
    publisher per robot, each sealed under the lab's key (`m3lab.behaviours.where.pose_signer`):
    robots take no unsigned pose. The session is the lab network's (its routers), unless
    `--zenoh-config` names another."""

    def __init__(self, lab: LabConfig, config: Path | None = None) -> None:
        import zenoh

        from m3lab.behaviours.where import pose_key, pose_signer
        from m3lab.runtime.live import camera_key, camera_signer
        from m3lab.runtime.network import lab_key, open_lab_session

        self._signer = pose_signer(lab_key(lab))
        self._key = lambda robot: pose_key(robot, lab.network.prefix)
        if config is None:
            self._session = open_lab_session(lab.network)
        else:
            try:
                settings = zenoh.Config.from_file(str(config))
            except Exception as exc:  # zenoh raises its own ZError for a missing or malformed file
                raise ConfigError(f"--zenoh-config {config}: {exc}") from None
            self._session = zenoh.open(settings)
        self._publishers: dict[str, Any] = {}
        self._camera_signer = camera_signer(lab_key(lab))
        self._camera_key = lambda camera: camera_key(camera, lab.network.prefix)
        self._last_picture = -float("inf")

    def pictures(self, stamps: list[float], cameras: list[str], images: list) -> None:  # type: ignore[type-arg]
        """Every PICTURE_PERIOD_S, each camera's picture shrunk, for `m3lab run`'s live view (m3lab.runtime.live)."""
        from m3lab.runtime.live import image_record

        now = time.monotonic()
        if now - self._last_picture < PICTURE_PERIOD_S:
            return
        self._last_picture = now
        for stamp, camera, image in zip(stamps, cameras, images):
            key = f"camera:{camera}"
            if key not in self._publishers:
                self._publishers[key] = self._session.declare_publisher(self._camera_key(camera))
            self._publishers[key].put(self._camera_signer.seal(image_record(camera, float(stamp), image)))

    def __call__(self, robot: str, payload: str) -> None:
        if robot not in self._publishers:
            self._publishers[robot] = self._session.declare_publisher(self._key(robot))
        self._publishers[robot].put(self._signer.seal(payload.encode()))

    def close(self) -> None:
        for publisher in self._publishers.values():
            publisher.undeclare()
        self._session.close()

