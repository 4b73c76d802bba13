"""A virtual Kinect v1: ray casts a known scene into raw 11-bit depth frames.

The frames go through the same code as a real Kinect's (the fakenect writer/reader, the depth
model, the point cloud), so tests and benchmarks exercise the real path. The same scene and
`render_frame(..., noise=None)` give the paper's noiseless virtual Kinect with per-pixel tile
ids (section 3.4.2).

The noise model (KinectNoise) follows published Kinect v1 measurements:
- axial depth noise sigma_z = 0.0012 + 0.0019 * (z - 0.4)^2 m (Nguyen, Izadi, Lovell 2012);
- disparity quantization: depth goes through the integer 11-bit raw disparity of the
  calibration's depth model (z = 1 / (a * raw + b)), so the step grows with z^2;
- dropouts: outside the working range, at grazing incidence, at disparity discontinuities
  (edges: the Kinect's correlation window straddles two surfaces), and a small rate at random.
Not modelled: the IR projector's shadow beside near objects, lateral noise, speckle
correlation between neighbouring pixels, lens distortion.
"""

from __future__ import annotations

import functools
import time
from collections.abc import Iterable, Sequence
from dataclasses import dataclass
from typing import Any

import cv2
import numpy as np

from m3lab.drivers.kinect_freenect.calibration import BURRUS_DEPTH, DepthModel, Intrinsics
from m3lab.drivers.kinect_freenect.pointcloud import pixel_rays
from m3lab.drivers.kinect_freenect.frame import KinectFrame, TiltState
from m3lab.drivers.kinect_freenect.pose import kinect_pose
from m3lab.errors import DeviceError
from m3lab.extras import require

o3d = require("open3d", "vision")  # the ray casting; without it, importing this says which extra to install

__all__ = ["CLUTTER", "FLOOR", "NO_HIT", "KinectNoise", "KinectRender", "KinectScene", "VirtualKinect", "kinect_pose", "prism_mesh", "render_depth", "render_frame", "structure_meshes"]

NO_HIT = -1  # tile-id image: the ray hit nothing
FLOOR = -2  # tile-id image: the ray hit the floor
CLUTTER = -3  # tile-id image: the ray hit something that is no tile (another robot, a tile in a gripper)


@dataclass(frozen=True)
class KinectNoise:
    """Parameters of the Kinect v1 noise model; KinectNoise() is the default model."""

    sigma0: float = 0.0012  # m
    sigma2: float = 0.0019  # m per m^2 of (z - z0)^2
    z0: float = 0.4  # m
    z_min: float = 0.4  # m: nearer than this the Kinect reports nothing
    z_max: float = 5.0  # m: further than this the pattern is too faint
    max_incidence_deg: float = 84.0  # angle between ray and surface normal beyond which it drops
    edge_disparity_jump: float = 4.0  # raw units (1/8 px): a jump this big makes an edge (3.7 cm at 2 m)
    edge_width: int = 1  # px: edges are widened by this many pixels
    edge_dropout: float = 0.7  # probability an edge pixel reads nothing
    random_dropout: float = 0.001  # probability any pixel reads nothing
    gaussian: bool = True  # add the axial noise (False keeps quantization and dropouts only)

    def sigma(self, z: np.ndarray) -> np.ndarray:
        return self.sigma0 + self.sigma2 * (np.asarray(z) - self.z0) ** 2


@dataclass
class KinectRender:
    """A rendered frame: what the Kinect reports (raw) and what the ray caster knows."""

    raw: np.ndarray  # (H, W) uint16 11-bit disparity, 2047 = no reading
    tile_ids: np.ndarray  # (H, W) int32: the tile id hit, FLOOR, or NO_HIT (before dropouts)
    z_true: np.ndarray  # (H, W) float64 true depth along the optical axis, inf where no hit


class KinectScene:
    """Triangle meshes with tile ids, held in an open3d RaycastingScene."""

    def __init__(self) -> None:
        self._scene = o3d.t.geometry.RaycastingScene()
        self._tile_of_geometry: dict[int, int] = {}

    def add_mesh(self, vertices: np.ndarray, triangles: np.ndarray, tile_id: int) -> None:
        """Add a mesh (world frame, metres); every ray that hits it reports `tile_id`."""
        mesh = o3d.t.geometry.TriangleMesh()
        mesh.vertex.positions = o3d.core.Tensor(np.asarray(vertices, dtype=np.float32))
        mesh.triangle.indices = o3d.core.Tensor(np.asarray(triangles, dtype=np.int32))
        geometry = self._scene.add_triangles(mesh)
        self._tile_of_geometry[int(geometry)] = int(tile_id)

    def add_floor(self, half_size: float = 20.0, z: float = 0.0) -> None:
        """The floor: a square in the plane z = `z`, facing up."""
        h = half_size
        vertices = [[-h, -h, z], [h, -h, z], [h, h, z], [-h, h, z]]
        self.add_mesh(np.array(vertices), np.array([[0, 1, 2], [0, 2, 3]]), FLOOR)

    def add_prism(
        self,
        footprint: Sequence[Sequence[float]],
        height: float,
        position: Sequence[float],
        yaw: float = 0.0,
        tile_id: int = 0,
    ) -> None:
        """A convex footprint polygon (its own frame) extruded by `height`, its bottom centre at `position`."""
        self.add_mesh(*prism_mesh(footprint, height, position, yaw), tile_id)

    def add_box(self, center: Sequence[float], size: Sequence[float], yaw: float = 0.0, tile_id: int = 0) -> None:
        """An axis-aligned (then yawed) box standing on z = center.z - size.z / 2."""
        sx, sy, sz = (float(v) / 2 for v in size)
        footprint = [(-sx, -sy), (sx, -sy), (sx, sy), (-sx, sy)]
        self.add_prism(footprint, 2 * sz, (center[0], center[1], center[2] - sz), yaw, tile_id)

    def add_robot(self, centre_xy: Sequence[float], yaw: float, base: Sequence[float] = (0.33, 0.33, 0.10),
                  arm: Sequence[float] = (0.05, 0.05, 0.40)) -> None:
        """Another robot as clutter: a box `base` (x, y, z sizes) on the floor at `centre_xy`, and its arm,
        a column `arm` standing on the box at the middle of its +x side (the side `yaw` turns toward)."""
        c, s = np.cos(yaw), np.sin(yaw)
        self.add_box((centre_xy[0], centre_xy[1], base[2] / 2), base, yaw, CLUTTER)
        ahead = base[0] / 2 - arm[0] / 2  # the arm flush with the base's +x face
        self.add_box((centre_xy[0] + c * ahead, centre_xy[1] + s * ahead, base[2] + arm[2] / 2), arm, yaw, CLUTTER)

    def add_structure(self, structure: Any, T_world_structure: np.ndarray | None = None,
                      tiles: Iterable[int] | None = None) -> None:
        """Tiles of an m3lab Structure (all, or those in `tiles`), each an extruded footprint with its id."""
        for tile_id, mesh in structure_meshes(structure, T_world_structure, tiles).items():
            self.add_mesh(*mesh, tile_id)

    @property
    def raycasting_scene(self) -> o3d.t.geometry.RaycastingScene:
        """The open3d scene itself, for queries this class does not wrap (closest points)."""
        return self._scene

    def distances(self, points: np.ndarray) -> np.ndarray:
        """Each (N, 3) world point's distance to the nearest surface of the scene."""
        query = o3d.core.Tensor(np.ascontiguousarray(points, dtype=np.float32))
        return self._scene.compute_distance(query).numpy().astype(np.float64)

    def cast(self, T_world_camera: np.ndarray, intrinsics: Intrinsics) -> dict[str, np.ndarray]:
        """Ray cast every pixel: depth along the optical axis, tile ids, and |cos| of the incidence."""
        T = np.asarray(T_world_camera, dtype=np.float64)
        rays, lengths = _optical_rays(intrinsics)
        h, w = lengths.shape
        tensor = np.empty((h, w, 6), np.float32)
        tensor[..., :3] = T[:3, 3]
        np.matmul(rays, T[:3, :3].T.astype(np.float32), out=tensor[..., 3:])  # optical z = 1: t_hit is the depth z
        hit = self._scene.cast_rays(o3d.core.Tensor(tensor))
        z = hit["t_hit"].numpy().astype(np.float64)
        geometry = hit["geometry_ids"].numpy().astype(np.int64)
        lookup = np.full(max(self._tile_of_geometry, default=0) + 2, NO_HIT, dtype=np.int32)
        for g, tile in self._tile_of_geometry.items():
            lookup[g] = tile
        invalid = ~np.isfinite(z) | (geometry == o3d.t.geometry.RaycastingScene.INVALID_ID)
        tile_ids = np.where(invalid, NO_HIT, lookup[np.where(invalid, -1, geometry)]).astype(np.int32)
        z[invalid] = np.inf
        normals = hit["primitive_normals"].numpy()
        cos_incidence = np.abs(np.einsum("ijk,ijk->ij", normals, tensor[..., 3:])) / lengths
        return {"z": z, "tile_ids": tile_ids, "cos_incidence": cos_incidence}


def prism_mesh(footprint: Sequence[Sequence[float]], height: float, position: Sequence[float],
               yaw: float = 0.0) -> tuple[np.ndarray, np.ndarray]:
    """Vertices and outward-wound triangles of a convex footprint extruded by `height` (world frame)."""
    poly = np.asarray(footprint, dtype=np.float64)
    c, s = np.cos(yaw), np.sin(yaw)
    xy = poly @ np.array([[c, s], [-s, c]]) + np.asarray(position[:2])
    n = len(poly)
    z0, z1 = float(position[2]), float(position[2]) + height
    vertices = np.vstack([np.column_stack([xy, np.full(n, z0)]), np.column_stack([xy, np.full(n, z1)])])
    triangles = []
    for i in range(1, n - 1):  # fans over bottom and top
        triangles += [[0, i + 1, i], [n, n + i, n + i + 1]]
    for i in range(n):  # side quads
        j = (i + 1) % n
        triangles += [[i, j, n + j], [i, n + j, n + i]]
    return vertices, np.array(triangles)


def structure_meshes(structure: Any, T_world_structure: np.ndarray | None = None,
                     tiles: Iterable[int] | None = None) -> dict[int, tuple[np.ndarray, np.ndarray]]:
    """Each chosen tile's prism mesh in the world frame, by tile id."""
    T = np.eye(4) if T_world_structure is None else np.asarray(T_world_structure, dtype=np.float64)
    frame_yaw = float(np.arctan2(T[1, 0], T[0, 0]))
    chosen = structure.tiles.keys() if tiles is None else tiles
    out = {}
    for tile_id in chosen:
        tile = structure.tiles[tile_id]
        kind = structure.tile_types[tile.type]
        position = T[:3, :3] @ np.asarray(tile.position, dtype=np.float64) + T[:3, 3]
        out[tile_id] = prism_mesh(kind.footprint, kind.height, position, tile.yaw + frame_yaw)
    return out


@functools.lru_cache(maxsize=8)
def _optical_rays(intrinsics: Intrinsics) -> tuple[np.ndarray, np.ndarray]:
    """Per-pixel optical-frame rays (z = 1) as float32, and their lengths; cached per camera."""
    rays = pixel_rays(intrinsics).astype(np.float32)
    rays.flags.writeable = False
    lengths = np.linalg.norm(rays, axis=-1)
    lengths.flags.writeable = False
    return rays, lengths


def _edge_mask(z: np.ndarray, noise: KinectNoise, model: DepthModel) -> np.ndarray:
    """Pixels at a disparity discontinuity (or beside a miss), widened by edge_width.

    A plane's inverse depth is affine in the pixel coordinates, so its second differences
    vanish however steeply it recedes (a grazing floor is not an edge); at a discontinuity
    they equal the disparity jump.
    """
    w = np.where(np.isfinite(z), 1.0 / np.where(np.isfinite(z), z, 1.0), 0.0)
    padded = np.pad(w, 1, mode="edge")
    d2u = np.abs(padded[1:-1, :-2] - 2 * w + padded[1:-1, 2:])
    d2v = np.abs(padded[:-2, 1:-1] - 2 * w + padded[2:, 1:-1])
    jump = np.maximum(d2u, d2v) > noise.edge_disparity_jump * abs(model.a)
    if noise.edge_width > 0:
        size = 2 * noise.edge_width + 1
        jump = cv2.dilate(jump.astype(np.uint8), np.ones((size, size), np.uint8)).astype(bool)
    return jump & np.isfinite(z)


def render_frame(
    scene: KinectScene,
    T_world_camera: np.ndarray,
    intrinsics: Intrinsics = BURRUS_DEPTH,
    noise: KinectNoise | None = KinectNoise(),
    depth_model: DepthModel | None = None,
    rng: np.random.Generator | int | None = None,
) -> KinectRender:
    """Render one frame; noise=None gives the ideal sensor (quantized to raw, no noise or dropouts).

    T_world_camera is the pose of the Kinect's depth optical frame (z forward, x right, y down)
    in the world frame (REP-103, z up).
    """
    model = depth_model or DepthModel()
    cast = scene.cast(T_world_camera, intrinsics)
    z = cast["z"]
    measured = z.copy()
    if noise is not None:
        gen = rng if isinstance(rng, np.random.Generator) else np.random.default_rng(rng)
        drop = (z < noise.z_min) | (z > noise.z_max)
        drop |= cast["cos_incidence"] < np.cos(np.radians(noise.max_incidence_deg))
        drop |= _edge_mask(z, noise, model) & (gen.random(z.shape) < noise.edge_dropout)
        drop |= gen.random(z.shape) < noise.random_dropout
        finite = np.isfinite(z)
        if noise.gaussian:
            measured[finite] += gen.standard_normal(int(finite.sum())) * noise.sigma(z[finite])
        measured[drop] = np.inf
    raw = model.metres_to_raw(measured)
    return KinectRender(raw=raw, tile_ids=cast["tile_ids"], z_true=z)


def render_depth(
    scene: KinectScene,
    T_world_camera: np.ndarray,
    intrinsics: Intrinsics = BURRUS_DEPTH,
    noise: KinectNoise | None = KinectNoise(),
    depth_model: DepthModel | None = None,
    rng: np.random.Generator | int | None = None,
) -> np.ndarray:
    """The raw 11-bit frame (480, 640) uint16 that a Kinect at T_world_camera would report."""
    return render_frame(scene, T_world_camera, intrinsics, noise, depth_model, rng).raw


TILT_LIMIT_DEG = 27.0  # the real motor's range, about +-27 degrees
FRAME_PERIOD = 1 / 30  # s


class VirtualKinect:
    """A Kinect looking at a KinectScene: the same interface as FreenectKinect and ReplayKinect.

    `T_world_mount` is the depth optical frame's pose at tilt 0; the tilt motor turns it about
    the optical x axis (up is positive). The accelerometer reads zero counts: m3lab does not
    model it.
    """

    def __init__(
        self,
        scene: KinectScene,
        T_world_mount: np.ndarray,
        intrinsics: Intrinsics = BURRUS_DEPTH,
        noise: KinectNoise | None = KinectNoise(),
        tilt_deg: float = 0.0,
        rng: np.random.Generator | int | None = None,
        start_time: float | None = None,
    ) -> None:
        self.scene = scene
        self.T_world_mount = np.asarray(T_world_mount, dtype=np.float64)
        self.intrinsics = intrinsics
        self.noise = noise
        self.rng = rng if isinstance(rng, np.random.Generator) else np.random.default_rng(rng)
        self._tilt = TiltState.from_degrees(0.0)
        self.set_tilt(tilt_deg)
        self._count = 0
        self._start = time.time() if start_time is None else start_time

    @property
    def T_world_camera(self) -> np.ndarray:
        """The optical frame's pose now, after the tilt motor (at its 0.5 deg resolution)."""
        a = np.radians(self._tilt.tilt_deg)
        c, s = np.cos(a), np.sin(a)
        T = self.T_world_mount.copy()
        T[:3, :3] = T[:3, :3] @ np.array([[1, 0, 0], [0, c, -s], [0, s, c]])
        return T

    def tilt(self) -> TiltState:
        return self._tilt

    def set_tilt(self, degrees: float) -> None:
        if abs(degrees) > TILT_LIMIT_DEG:
            raise DeviceError(f"tilt {degrees} deg is outside the Kinect's range of +-{TILT_LIMIT_DEG} deg")
        self._tilt = TiltState.from_degrees(degrees)

    def grab(self) -> KinectFrame:
        raw = render_depth(self.scene, self.T_world_camera, self.intrinsics, self.noise, rng=self.rng)
        frame = KinectFrame(
            raw, "11bit", None, timestamp=self._count, time=self._start + self._count * FRAME_PERIOD, tilt=self._tilt
        )
        self._count += 1
        return frame

    def close(self) -> None:
        pass

    def __enter__(self) -> VirtualKinect:
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()
