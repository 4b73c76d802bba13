"""S_a: the structure the robots believe they have built, as the inspection sees it.

It serves two queries: the virtual Kinect K_v (ray tracing, section 3.4.2), which gives per
pixel the depth and the tile an ideal Kinect at P_v would see; and the target surface of the
point-to-plane ICP (section 3.4.1), points sampled densely on every tile with the tile's face
normals. Both are built from the same prism meshes as the simulator's renderer, in open3d.
"""

from __future__ import annotations

from collections.abc import Iterable

import numpy as np

from m3lab.drivers.kinect_freenect.calibration import Intrinsics
from m3lab.errors import ConfigError
from m3lab.extras import require
from m3lab.perception.inspection.align import SurfaceField
from m3lab.perception.kinect_render import KinectScene, structure_meshes
from m3lab.structure.model import Structure

TARGET_SPACING_M = 0.002  # ICP target: about one sample per 2 mm x 2 mm of tile surface


class VirtualStructure:
    """The tiles `built` (default: all) of `structure`, placed by T_world_structure."""

    def __init__(self, structure: Structure, built: Iterable[int] | None = None,
                 T_world_structure: np.ndarray | None = None) -> None:
        tiles = sorted(structure.tiles) if built is None else sorted(set(built))
        unknown = [t for t in tiles if t not in structure.tiles]
        if unknown:
            raise ConfigError(f"built tiles {unknown} are not in structure {structure.name!r}")
        if not tiles:
            raise ConfigError(f"nothing to inspect: no tile of {structure.name!r} is believed built")
        self.structure = structure
        self.tiles = tiles
        meshes = structure_meshes(structure, T_world_structure, tiles)
        self.scene = KinectScene()
        self.scene.add_floor()
        self.surface = KinectScene()  # the tiles alone: distances of readings to S_a
        for tile, mesh in meshes.items():
            self.scene.add_mesh(*mesh, tile)
            self.surface.add_mesh(*mesh, tile)
        corners = np.vstack([v for v, _ in meshes.values()])
        self.aabb = (corners.min(axis=0), corners.max(axis=0))
        self._meshes = meshes
        self._targets: dict[float, object] = {}
        self._field: SurfaceField | None = None

    @property
    def field(self) -> SurfaceField:
        """S_a's closest points and normals for the ICP (its grid built once, on first use)."""
        if self._field is None:
            self._field = SurfaceField(self.surface.raycasting_scene, *self.aabb)
        return self._field

    def cast(self, T_world_camera: np.ndarray, intrinsics: Intrinsics) -> dict[str, np.ndarray]:
        """The ideal virtual Kinect at T_world_camera: per-pixel depth z and tile id."""
        return self.scene.cast(T_world_camera, intrinsics)

    def distances(self, points: np.ndarray) -> np.ndarray:
        """Each (N, 3) world point's distance to the nearest tile surface of S_a."""
        return self.surface.distances(points)

    def target_cloud(self, spacing_m: float = TARGET_SPACING_M):
        """Points on every tile's surface with its face normals, about `spacing_m` apart: the
        ICP's target (built once per spacing; open3d builds a search tree of it per ICP run,
        so the search stages use a coarser one)."""
        if spacing_m not in self._targets:
            o3d = require("open3d", "vision")

            mesh = o3d.geometry.TriangleMesh()
            for vertices, triangles in self._meshes.values():
                mesh += o3d.geometry.TriangleMesh(o3d.utility.Vector3dVector(vertices), o3d.utility.Vector3iVector(triangles))
            mesh.compute_triangle_normals()
            o3d.utility.random.seed(0)  # the same target, so the same inspection, every run
            count = max(1000, int(mesh.get_surface_area() / spacing_m**2))
            self._targets[spacing_m] = mesh.sample_points_uniformly(number_of_points=count, use_triangle_normal=True)
        return self._targets[spacing_m]
