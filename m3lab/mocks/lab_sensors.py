"""The simulated lab's cameras: the scanning robot's Kinect and the overhead cameras, rendered from the world.

Each server renders a frame from `snapshot()` (a callable returning the world's
`m3lab.world.WorldSnapshot`) when a client asks for one, and serves it on a local socket
(`m3lab.mocks.frame_server`); the drivers read it through a source URL as they read a device:

- `KinectFrameServer`: `kinect+tcp://127.0.0.1:PORT`, which `open_kinect` (so `m3lab kinect`,
  `m3lab behave patrol|scan`, `m3lab check` and the robot process) accepts. The depth is ray cast
  with the Kinect v1 noise model (`m3lab.perception.kinect_render`) from the robot's Kinect mount
  on its true base_link; the scene is `kinect_scene(snapshot)`.
- `OverheadCameraServer`: `camera+tcp://127.0.0.1:PORT`, which the overhead driver's `Camera` (so
  `m3lab localize --live` and `m3lab check`) opens. The frame is rendered through the camera's own
  calibration (`m3lab.perception.render_overhead`): every robot's official tag36h11 tag at its
  true pose, on its body's top, over the tiles and caches.

No process but the one holding the world reads it: the clients get frames only.
"""

from __future__ import annotations

import logging
import math
import threading
import time
from collections.abc import Callable, Mapping
from dataclasses import dataclass, field
from pathlib import Path
from typing import Literal

import msgspec
import numpy as np

from m3lab.drivers.overhead_cams.calibration_file import CameraCalibration
from m3lab.errors import DeviceError
from m3lab.mocks.frame_server import FrameServer
from m3lab.mocks.localization_error import TruthHistory
from m3lab.perception.inspection.views import KinectMount
from m3lab.world.snapshot import RobotSnapshot, WorldSnapshot

log = logging.getLogger(__name__)

SnapshotFn = Callable[[], WorldSnapshot]
#: another robot as the Kinect sees it (bench/bench_inspect_clutter.py's model): its body's box up
#: to the base's height, and the arm, a 5 x 5 cm column up to the body's height at its +x side
ROBOT_BASE_HEIGHT_M = 0.10
ARM_COLUMN_M = 0.05
TILT_LIMIT_DEG = 27.0
#: overhead grey levels: the robot's top plate, a tile's top, a cache's top (the floor is render_overhead.FLOOR)
ROBOT_TOP, TILE_TOP, CACHE_TOP = 70.0, 170.0, 140.0


# --- the Kinect --------------------------------------------------------------------------------------

def kinect_scene(snapshot: WorldSnapshot, viewer: str | None = None):  # -> KinectScene
    """The ray-casting scene of a snapshot: the floor, every tile and cache, every robot but `viewer`.

    Standing tiles with a structure id carry it (what the inspection looks for); fallen, held and
    cached tiles, caches and robots are CLUTTER.
    """
    from m3lab.perception.kinect_render import CLUTTER, KinectScene, prism_mesh

    scene = KinectScene()
    scene.add_floor()
    for tile in snapshot.tiles:
        label = tile.id if tile.state == "standing" and tile.id is not None else CLUTTER
        footprint = tile.footprint or _box_footprint(tile.size[0], tile.size[1])
        bottom = (tile.centre[0], tile.centre[1], tile.centre[2] - tile.size[2] / 2)
        scene.add_mesh(*prism_mesh(footprint, tile.size[2], bottom, tile.yaw), label)
    for cache in snapshot.caches:
        x, y, yaw = cache.pose
        scene.add_box((x, y, cache.size[2] / 2), cache.size, yaw, CLUTTER)
    for robot in snapshot.robots.values():
        if robot.id != viewer:
            _add_robot(scene, robot)
    return scene


def _box_footprint(sx: float, sy: float) -> tuple[tuple[float, float], ...]:
    return ((-sx / 2, -sy / 2), (sx / 2, -sy / 2), (sx / 2, sy / 2), (-sx / 2, sy / 2))


def _add_robot(scene, robot: RobotSnapshot) -> None:  # type: ignore[no-untyped-def]
    from m3lab.perception.kinect_render import CLUTTER, prism_mesh

    b = robot.footprint
    x, y, yaw = robot.pose
    footprint = ((b.x_min, b.y_min), (b.x_max, b.y_min), (b.x_max, b.y_max), (b.x_min, b.y_max))
    scene.add_mesh(*prism_mesh(footprint, ROBOT_BASE_HEIGHT_M, (x, y, 0.0), yaw), CLUTTER)
    h = ARM_COLUMN_M / 2
    mid_y = (b.y_min + b.y_max) / 2
    column = ((b.x_max - 2 * h, mid_y - h), (b.x_max, mid_y - h), (b.x_max, mid_y + h), (b.x_max - 2 * h, mid_y + h))
    scene.add_mesh(*prism_mesh(column, max(robot.height_m - ROBOT_BASE_HEIGHT_M, 0.01), (x, y, ROBOT_BASE_HEIGHT_M), yaw),
                   CLUTTER)


def label_colours(tile_ids: np.ndarray) -> np.ndarray:
    """A cheap RGB image from the ray caster's labels: grey floor, coloured tiles, red clutter, black sky."""
    from m3lab.perception.kinect_render import CLUTTER, FLOOR, NO_HIT

    palette = np.array([[230, 159, 0], [86, 180, 233], [0, 158, 115], [240, 228, 66], [0, 114, 178], [204, 121, 167]],
                       np.uint8)
    low = min(CLUTTER, FLOOR, NO_HIT)
    ids = np.arange(low, max(int(tile_ids.max(initial=0)), 0) + 1)
    table = palette[np.mod(ids, len(palette))]  # one colour per label, then one lookup per pixel
    table[ids == FLOOR] = (120, 120, 120)
    table[ids == CLUTTER] = (200, 60, 60)
    table[ids == NO_HIT] = (0, 0, 0)
    return table[tile_ids - low]


class _KinectRequest(msgspec.Struct, forbid_unknown_fields=True, frozen=True):
    op: Literal["grab", "tilt", "set_tilt"]
    rgb: bool = False
    depth_format: Literal["11bit", "mm"] = "11bit"
    tilt_deg: float = 0.0


class KinectFrameServer:
    """Serves the Kinect of robot `robot_id` as the world shows it (see the module's docstring)."""

    def __init__(self, snapshot: SnapshotFn, robot_id: str, mount: KinectMount | None = None,
                 noise=None, seed: int | None = None, host: str = "127.0.0.1", port: int = 0,  # type: ignore[no-untyped-def]
                 unix_path: str | Path | None = None) -> None:
        from m3lab.drivers.kinect_freenect.calibration import KinectCalibration
        from m3lab.drivers.kinect_freenect.frame import TiltState
        from m3lab.perception.kinect_render import KinectNoise

        self.snapshot = snapshot
        self.robot_id = robot_id
        self.mount = mount or KinectMount()
        self.noise = KinectNoise() if noise is None else noise
        self.calibration = KinectCalibration()
        self._rng = np.random.default_rng(seed)
        self._tilt = TiltState.from_degrees(0.0)
        self._count = 0
        self._lock = threading.Lock()  # one render at a time: the rng and the counter are shared
        self.server = FrameServer(self._handle, "kinect", host, port, unix_path, name=f"kinect of {robot_id}")

    @property
    def url(self) -> str:
        return self.server.url

    def start(self) -> KinectFrameServer:
        self.server.start()
        return self

    def stop(self) -> None:
        self.server.stop()

    def __enter__(self) -> KinectFrameServer:
        return self.start()

    def __exit__(self, *exc: object) -> None:
        self.stop()

    def _handle(self, meta: dict):  # type: ignore[no-untyped-def]
        from m3lab.drivers.kinect_freenect.frame import TiltState

        try:
            request = msgspec.convert(meta, _KinectRequest)
        except msgspec.ValidationError as exc:
            raise DeviceError(f"kinect of {self.robot_id}: bad request ({exc})") from None
        with self._lock:
            if request.op == "set_tilt":
                if not math.isfinite(request.tilt_deg) or abs(request.tilt_deg) > TILT_LIMIT_DEG:
                    raise DeviceError(f"tilt {request.tilt_deg} deg is outside the Kinect's range of +-{TILT_LIMIT_DEG} deg")
                self._tilt = TiltState.from_degrees(request.tilt_deg)
            tilt = {"tilt_raw": self._tilt.tilt_raw, "accel_raw": list(self._tilt.accel_raw), "status": self._tilt.status}
            if request.op != "grab":
                return tilt, ()
            depth, rgb = self.render(request.rgb, request.depth_format)
            self._count += 1
            meta_out = {**tilt, "timestamp": self._count % 2**32, "time": time.time(), "depth_format": request.depth_format}
            return meta_out, [("depth", depth)] + ([("rgb", rgb)] if rgb is not None else [])

    def render(self, rgb: bool = False, depth_format: str = "11bit") -> tuple[np.ndarray, np.ndarray | None]:
        """One frame now: depth (raw 11-bit, or mm with 0 for no reading) and, if asked, the label colours."""
        from m3lab.perception.kinect_render import render_frame

        snap = self.snapshot()
        robot = snap.robots.get(self.robot_id)
        if robot is None:
            raise DeviceError(f"kinect of {self.robot_id}: no such robot in the world")
        T = self.mount.T_world_camera(robot.pose, self._tilt.tilt_deg)
        frame = render_frame(kinect_scene(snap, self.robot_id), T, self.calibration.intrinsics("depth"), self.noise,
                             self.calibration.depth_model, self._rng)
        depth = frame.raw.astype(np.uint16)
        if depth_format == "mm":
            metres = self.calibration.depth_model.raw_to_metres(depth)
            depth = np.where(np.isfinite(metres), np.rint(metres * 1000), 0).astype(np.uint16)
        return depth, (label_colours(frame.tile_ids) if rgb else None)


def kinect_mount(robot) -> KinectMount:  # type: ignore[no-untyped-def]  # a labconfig.RobotConfig
    """The robot's Kinect mount from its lab file entry (the nominal mount if it names none)."""
    spec = robot.kinect_mount
    if spec is None:
        return KinectMount()
    return KinectMount(spec.x_m, spec.y_m, spec.z_m, math.degrees(spec.pitch_rad))


# --- the overhead cameras ----------------------------------------------------------------------------

def load_tag_images(directory: str | Path) -> dict[int, np.ndarray]:
    """The official tag36h11 images (`tag36_11_NNNNN.png`, as in ../shared/tags) by id."""
    import cv2

    images = {}
    for path in sorted(Path(directory).glob("tag36_11_*.png")):
        image = cv2.imread(str(path), cv2.IMREAD_GRAYSCALE)
        if image is not None:
            images[int(path.stem.split("_")[-1])] = image
    return images


def overhead_patches(snapshot: WorldSnapshot, tag_images: Mapping[int, np.ndarray] | None = None) -> list:
    """What an overhead camera sees, lowest first: caches, tiles, each robot's top plate and its tag."""
    from m3lab.drivers.overhead_cams.tags import official_tag_image
    from m3lab.perception.render_overhead import Patch, floor_pose, tag_patch

    flat = np.ones((2, 2), np.float32)
    layers: list[tuple[float, Patch]] = []
    for cache in snapshot.caches:
        layers.append((cache.size[2], Patch(flat * CACHE_TOP, cache.size[0], cache.size[1], floor_pose(*cache.pose, z=cache.size[2]))))
    for tile in snapshot.tiles:
        top = tile.centre[2] + tile.size[2] / 2
        layers.append((top, Patch(flat * TILE_TOP, tile.size[0], tile.size[1], floor_pose(tile.centre[0], tile.centre[1], tile.yaw, top))))
    for robot in snapshot.robots.values():
        T_tag = floor_pose(*robot.pose) @ np.asarray(robot.T_base_tag, float)
        plate_z = T_tag[2, 3] - 1e-4
        b = robot.footprint
        centre = floor_pose(*robot.pose) @ np.array([(b.x_min + b.x_max) / 2, (b.y_min + b.y_max) / 2, 0, 1])
        layers.append((plate_z, Patch(flat * ROBOT_TOP, b.x_max - b.x_min, b.y_max - b.y_min,
                                      floor_pose(centre[0], centre[1], robot.pose[2], plate_z))))
        image = (tag_images or {}).get(robot.tag_id)
        image = official_tag_image(robot.tag_id) if image is None else image
        layers.append((T_tag[2, 3], tag_patch(image, robot.tag_size_m, T_tag)))
    return [patch for _, patch in sorted(layers, key=lambda layer: layer[0])]


class _CameraRequest(msgspec.Struct, forbid_unknown_fields=True, frozen=True):
    op: Literal["grab"]


class OverheadCameraServer:
    """Serves one overhead camera of calibration `camera` as the world shows it."""

    def __init__(self, snapshot: SnapshotFn, camera: CameraCalibration, tag_images: Mapping[int, np.ndarray] | None = None,
                 name: str = "overhead", seed: int | None = None, blur_sigma: float = 0.8, noise_sigma: float = 2.0,
                 host: str = "127.0.0.1", port: int = 0, unix_path: str | Path | None = None,
                 history: TruthHistory | None = None) -> None:
        camera.require_pose()
        self.snapshot = snapshot
        self.history = history  # what each frame showed, by host clock (for the localization error)
        self.camera = camera
        self.tag_images = dict(tag_images or {})
        self.blur_sigma, self.noise_sigma = blur_sigma, noise_sigma
        self._rng = np.random.default_rng(seed)
        self._lock = threading.Lock()
        self.server = FrameServer(self._handle, "camera", host, port, unix_path, name=f"camera {name}")

    @property
    def url(self) -> str:
        return self.server.url

    def start(self) -> OverheadCameraServer:
        self.server.start()
        return self

    def stop(self) -> None:
        self.server.stop()

    def __enter__(self) -> OverheadCameraServer:
        return self.start()

    def __exit__(self, *exc: object) -> None:
        self.stop()

    def _handle(self, meta: dict):  # type: ignore[no-untyped-def]
        try:
            msgspec.convert(meta, _CameraRequest)
        except msgspec.ValidationError as exc:
            raise DeviceError(f"{self.server.name}: bad request ({exc})") from None
        stamp = time.time()
        snap = self.snapshot()
        if self.history is not None:
            self.history.record(snap, stamp)
        return {"time": stamp}, [("image", self.render(snap))]

    def render(self, snap: WorldSnapshot | None = None) -> np.ndarray:
        """One 8-bit grey frame of the world (now, or of `snap`)."""
        from m3lab.perception.render_overhead import render

        patches = overhead_patches(snap if snap is not None else self.snapshot(), self.tag_images)
        with self._lock:
            return render(self.camera, patches, self.blur_sigma, self.noise_sigma, self._rng, fast_noise=True)


def two_overhead_cameras(centre: tuple[float, float] = (0.0, 0.0), separation_m: float = 1.6, height_m: float = 2.5,
                         image_size: tuple[int, int] = (1280, 720), focal_px: float = 1000.0) -> list[CameraCalibration]:
    """The simulated lab's two overhead cameras: 2.5 m up, `separation_m` apart along x, each
    tilted 5 degrees toward the middle, so that they overlap over the structure (section 6's two)."""
    return overhead_camera_row(2, centre, separation_m, height_m, image_size, focal_px)


def overhead_camera_row(count: int, centre: tuple[float, float] = (0.0, 0.0), separation_m: float = 1.6,
                        height_m: float = 2.5, image_size: tuple[int, int] = (1280, 720),
                        focal_px: float = 1000.0) -> list[CameraCalibration]:
    """`count` overhead cameras in a row along x, `separation_m` apart, each tilted 5 degrees toward
    the row's middle (k1 = -0.1, as the lab's calibrated cameras)."""
    from m3lab.perception.render_overhead import overhead_camera

    w, h = image_size
    K = np.array([[focal_px, 0, (w - 1) / 2], [0, focal_px, (h - 1) / 2], [0, 0, 1]])
    dist = np.array([-0.1, 0.0, 0.0, 0.0, 0.0])
    cameras = []
    for i in range(count):
        offset = (i - (count - 1) / 2) * separation_m
        tilt = -math.copysign(math.radians(5.0), offset) if offset else 0.0  # about the floor's y axis, toward the middle
        cameras.append(overhead_camera(K, dist, image_size, (centre[0] + offset, centre[1], height_m), tilt, math.pi / 2))
    return cameras


#: how far past the lab's places of interest (structure, caches, poses) the cameras must see, m
VIEW_MARGIN_M = 0.4


def cameras_over(points: list[tuple[float, float]], count: int, tag_height_m: float = 0.42) -> list[CameraCalibration]:
    """A row of `count` cameras that sees every point (and VIEW_MARGIN_M about it) at tag height:
    1.6 m apart over the points' middle, as high as that takes (at least 2.5 m, at most 5 m)."""
    xy = np.asarray(points, float).reshape(-1, 2)
    low, high = xy.min(axis=0) - VIEW_MARGIN_M, xy.max(axis=0) + VIEW_MARGIN_M
    centre, half = (low + high) / 2, (high - low) / 2
    separation = 1.6
    w, h, f = 1280, 720, 1000.0
    row_half = separation * (count - 1) / 2
    need = max(0.0, (half[0] - row_half) / (w / 2 / f), half[1] / (h / 2 / f))  # distance to the tags' plane
    height = min(max(2.5, tag_height_m + need), 5.0)
    return overhead_camera_row(count, (float(centre[0]), float(centre[1])), separation, height)


# --- all of a lab's ----------------------------------------------------------------------------------

@dataclass
class LabSensors:
    """The running servers of one lab: the scanning robot's Kinect and every overhead camera."""

    kinects: dict[str, KinectFrameServer] = field(default_factory=dict)
    cameras: dict[str, OverheadCameraServer] = field(default_factory=dict)
    truth: TruthHistory = field(default_factory=TruthHistory)  # what the cameras showed, for localization_error
    calibration_files: dict[str, Path] = field(default_factory=dict)  # cameras rendered through a calibration made here

    def servers(self) -> dict[str, KinectFrameServer | OverheadCameraServer]:
        """`<robot>.kinect` and `camera.<name>` -> its server (the names `FakeLab.add_server` takes)."""
        return {**{f"{r}.kinect": s for r, s in self.kinects.items()}, **{f"camera.{n}": s for n, s in self.cameras.items()}}

    def urls(self) -> dict[str, str]:
        """`<robot>.kinect` and `camera.<name>` -> the source URL to write into the lab file."""
        return {name: server.url for name, server in self.servers().items()}

    def stop(self) -> None:
        for server in [*self.kinects.values(), *self.cameras.values()]:
            server.stop()

    def __enter__(self) -> LabSensors:
        return self

    def __exit__(self, *exc: object) -> None:
        self.stop()


def serve_for_lab(snapshot: SnapshotFn, lab, folder: str | Path, tag_images: Mapping[int, np.ndarray] | None = None,  # type: ignore[no-untyped-def]
                  seed: int = 0) -> LabSensors:
    """The sensors of a lab file (`m3lab fake lab`'s): a Kinect for each robot that has one or scans,
    and every camera, rendered through its calibration when that file has the camera's pose, else
    through a camera of `cameras_over` the lab, whose calibration is written to `folder/cams/`
    (`LabSensors.calibration_files` names it for the simulated lab's lab file)."""
    from m3lab.drivers.overhead_cams.calibration_file import load_calibration, save_calibration

    kinects = {r.id: kinect_mount(r) for r in lab.robots if r.role == "scanning" or r.devices.kinect is not None}
    cameras: dict[str, CameraCalibration] = {}
    written: dict[str, Path] = {}
    missing = [c for c in lab.cameras if not c.calibration.is_file()
               or load_calibration(c.calibration).T_world_camera is None]
    points = [lab.floor.structure_pose[:2], *[c.pose[:2] for c in lab.caches], *[c.approach[:2] for c in lab.caches],
              *[p[:2] for p in lab.park_poses.values()], *[r.start_pose[:2] for r in lab.robots if r.start_pose]]
    made = iter(cameras_over(points, len(missing))) if missing else iter(())
    for camera in lab.cameras:
        if camera in missing:
            cameras[camera.name] = next(made)
            path = Path(folder) / "cams" / f"{camera.name}.yaml"
            path.parent.mkdir(parents=True, exist_ok=True)
            save_calibration(path, cameras[camera.name])
            written[camera.name] = path
            log.info("camera %s: %s has no pose; the simulated lab renders it through %s", camera.name, camera.calibration, path)
        else:
            cameras[camera.name] = load_calibration(camera.calibration)
    sensors = serve_lab_sensors(snapshot, kinects, cameras, tag_images, seed)
    sensors.calibration_files = written
    return sensors


def serve_lab_sensors(snapshot: SnapshotFn, kinect_robots: Mapping[str, KinectMount],
                      cameras: Mapping[str, CameraCalibration], tag_images: Mapping[int, np.ndarray] | None = None,
                      seed: int = 0) -> LabSensors:
    """Start a Kinect server per robot in `kinect_robots` (id -> mount) and a camera server per camera."""
    sensors = LabSensors()
    try:
        for k, (robot, mount) in enumerate(kinect_robots.items()):
            sensors.kinects[robot] = KinectFrameServer(snapshot, robot, mount, seed=seed + k).start()
        for k, (name, calibration) in enumerate(cameras.items()):
            sensors.cameras[name] = OverheadCameraServer(snapshot, calibration, tag_images, name, seed=seed + 100 + k,
                                                          history=sensors.truth).start()
    except BaseException:
        sensors.stop()
        raise
    return sensors
