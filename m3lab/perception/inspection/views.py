"""Views to inspect: what the scan patrol saves, read back; and a simulated scan that writes the same.

A view directory is what `m3lab behave patrol --kinect ... --out DIR` writes: `views.json`
(its `captured` list: index, the base pose the robot believed it had, the depth file, its format
and the tilt angle) and one `depth_NN.npy` per view. The Kinect's pose is guessed from the
believed base pose and the nominal mount; the floor correction and ICP then take it from there.

`simulate_views` renders such a directory on the simulated testbed: the structure as it really
stands (some tiles missing) seen by the virtual Kinect with its noise model, from believed poses
that are off by the overhead system's errors. It writes the truth beside the views in
`truth.json`, which only a benchmark reads: `m3lab inspect views` never does.
"""

from __future__ import annotations

import json
import math
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

from m3lab.drivers.kinect_freenect.calibration import KinectCalibration
from m3lab.drivers.kinect_freenect.pointcloud import mm_to_metres
from m3lab.drivers.kinect_freenect.pose import kinect_pose
from m3lab.config import load_json, validate
from m3lab.errors import ConfigError
from m3lab.schema.views import ViewsFile
from m3lab.structure.model import Structure

VIEWS_FILE = "views.json"
TRUTH_FILE = "truth.json"


@dataclass(frozen=True)
class KinectMount:
    """The Kinect on the scanning robot's base_link at tilt 0 (nominal: measure it on the robot)."""

    x_m: float = 0.10          # forward of base_link
    y_m: float = 0.0           # left of base_link
    z_m: float = 0.55          # optical centre above the floor
    pitch_deg: float = 30.0    # looking down

    def T_world_camera(self, base_pose: tuple[float, float, float], tilt_deg: float = 0.0) -> np.ndarray:
        """The optical frame's pose for a base at (x, y, yaw) in the world; tilt up is positive."""
        x, y, yaw = base_pose
        c, s = math.cos(yaw), math.sin(yaw)
        cx, cy = x + c * self.x_m - s * self.y_m, y + s * self.x_m + c * self.y_m
        return kinect_pose(self.z_m, math.radians(self.pitch_deg - tilt_deg), 0.0, cx, cy, yaw)

    @classmethod
    def parse(cls, text: str, where: str = "--kinect-mount") -> KinectMount:
        try:
            values = [float(v) for v in text.split(",")]
        except ValueError:
            values = []
        if len(values) != 4 or not all(math.isfinite(v) for v in values):
            raise ConfigError(f"{where} {text!r}: expected X,Y,Z,PITCH_DEG (metres on base_link, degrees down)")
        return cls(*values)


@dataclass
class View:
    index: int
    depth_m: np.ndarray
    believed_pose: tuple[float, float, float]
    tilt_deg: float


def load_views(directory: str | Path, calibration: KinectCalibration | None = None) -> list[View]:
    """The views of a patrol directory, depth in metres (NaN = no reading)."""
    root = Path(directory)
    index_path = root / VIEWS_FILE
    if not index_path.is_file():
        raise ConfigError(f"{root}: no {VIEWS_FILE} (expected the output of `m3lab behave patrol --kinect ... --out DIR`)")
    index = validate(load_json(index_path, "views.json"), ViewsFile, str(index_path))  # m3lab/schema/views.py
    cal = calibration or KinectCalibration()
    views = []
    for n, entry in enumerate(index.captured):
        where = f"{index_path}: captured[{n}]"
        if entry.depth is None:
            continue  # a viewpoint visited without a Kinect: nothing to inspect
        pose = entry.believed_pose
        path = root / entry.depth
        try:
            depth = np.load(path, allow_pickle=False)
        except (OSError, ValueError) as exc:
            raise ConfigError(f"{where}: cannot read depth file {path}: {exc}") from None
        if depth.ndim != 2:
            raise ConfigError(f"{path}: expected a 2-D depth image, got shape {depth.shape}")
        if entry.depth_format == "11bit":
            metres = cal.depth_model.raw_to_metres(depth)
        else:
            metres = mm_to_metres(depth)
        views.append(View(n if entry.index is None else entry.index, metres, pose, entry.tilt_deg or 0.0))
    if not views:
        raise ConfigError(f"{index_path}: no view has a depth frame")
    return views


def simulate_views(structure: Structure, out: str | Path, missing: list[int], views: int = 6, radius_m: float = 0.8,
                   mount: KinectMount = KinectMount(), position_error_m: float = 0.02, yaw_error_deg: float = 3.0,
                   seed: int = 0, centre: tuple[float, float] | None = None) -> dict[str, Any]:
    """Render a patrol's views of `structure` without the `missing` tiles into `out` (must be empty)."""
    from m3lab.behaviours.patrol import PatrolPlan
    from m3lab.perception.kinect_render import KinectNoise, KinectScene, render_frame

    unknown = [t for t in missing if t not in structure.tiles]
    if unknown:
        raise ConfigError(f"--missing {unknown}: not tiles of {structure.name!r}")
    for name, value in (("--position-error-m", position_error_m), ("--yaw-error-deg", yaw_error_deg)):
        if not (math.isfinite(value) and value >= 0):
            raise ConfigError(f"{name} {value}: must be a non-negative number")
    if centre is None:
        centre = structure.centroid()
    viewpoints = PatrolPlan(centre, radius_m, views).viewpoints()  # checked before anything is written
    root = Path(out)
    if root.exists() and any(root.iterdir()):
        raise ConfigError(f"--out {root}: the directory is not empty; m3lab does not overwrite views")
    root.mkdir(parents=True, exist_ok=True)
    rng = np.random.default_rng(seed)
    scene = KinectScene()
    scene.add_floor()
    scene.add_structure(structure, tiles=[t for t in structure.tiles if t not in set(missing)])
    cal = KinectCalibration()
    captured, truth_views = [], []
    for k, (x, y, yaw) in enumerate(viewpoints):
        T_true = mount.T_world_camera((x, y, yaw))
        rendered = render_frame(scene, T_true, cal.intrinsics("depth"), KinectNoise(), rng=rng)
        name = f"depth_{k:02d}.npy"
        np.save(root / name, rendered.raw)
        # the overhead system's error: position error_m RMS (split over x and y), yaw error_deg sigma
        off = rng.normal(0.0, position_error_m / math.sqrt(2), 2)
        believed = (x + float(off[0]), y + float(off[1]), yaw + math.radians(float(rng.normal(0.0, yaw_error_deg))))
        captured.append({"index": k, "believed_pose": list(believed), "depth": name, "depth_format": "11bit", "tilt_deg": 0.0})
        truth_views.append({"index": k, "pose": [x, y, yaw], "T_world_camera": T_true.tolist()})
    (root / VIEWS_FILE).write_text(json.dumps({"source": "m3lab inspect simulate", "captured": captured}, indent=2) + "\n")
    truth = {"structure": structure.name, "missing": sorted(missing), "views": truth_views, "seed": seed}
    (root / TRUTH_FILE).write_text(json.dumps(truth, indent=2) + "\n")
    return truth
