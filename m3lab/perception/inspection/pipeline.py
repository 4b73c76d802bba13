"""One view through section 3.4: floor correction, point-to-plane ICP, ray tracing, classification.

Where this departs from the paper, and why:
- The physical support p_i is counted per pixel: a reading supports the tile that the virtual
  Kinect sees at that pixel when their depths agree within `support_distance_m`. The paper
  projects points onto S_a's faces instead; but a missing tile's bottom face lies exactly on
  the top of the tile under it, so the points of that top would be counted as the missing
  tile's support.
- The virtual support v_i counts only pixels where the real Kinect gave a reading: a pixel
  with no reading (an edge, a dropout) is evidence of nothing, and counting it would let a
  small tile's edges alone make it look missing.
"""

from __future__ import annotations

import math
from collections.abc import Iterable, Sequence
from dataclasses import dataclass, field

import numpy as np

from m3lab.calibration.floor import CalibrationError, FloorFitSettings, fit_floor
from m3lab.drivers.kinect_freenect.calibration import KinectCalibration
from m3lab.drivers.kinect_freenect.pointcloud import depth_to_points, transform_points
from m3lab.errors import M3labError
from m3lab.perception.inspection.classify import ClassifySettings, TileState, classify, merge_states
from m3lab.perception.inspection.virtual import VirtualStructure


class InspectionError(M3labError):
    """A view cannot be inspected: no floor, or no point of the structure in it."""


@dataclass(frozen=True)
class InspectionSettings:
    margin_m: float = 0.05              # candidates C_1: inside S_a's bounding box grown by this
    floor_band_m: float = 0.01          # ... and higher than this above the corrected floor
    max_range_m: float = 3.0            # readings further away are too coarse to use
    icp_stages: tuple[tuple[float, int], ...] = ((0.06, 10), (0.02, 10))  # (max correspondence m, iterations)
    min_candidates: int = 200
    support_distance_m: float = 0.012   # a reading supports a tile when within this of the virtual depth
    classify: ClassifySettings = ClassifySettings()
    floor: FloorFitSettings = FloorFitSettings()


@dataclass
class ViewInspection:
    T_guess: np.ndarray       # the pose given: overhead x, y, yaw on a nominal mount
    T_floor: np.ndarray       # P_p: after the floor-based correction (height, pitch, roll from the frame)
    T_icp: np.ndarray         # P_v: after ICP
    candidates: int           # |C_1|
    icp_fitness: float        # share of C_1 within the last stage's correspondence distance
    icp_rmse_m: float
    physical: dict[int, int]  # p_i
    virtual: dict[int, int]   # v_i
    states: dict[int, TileState] = field(default_factory=dict)

    def to_json(self) -> dict:
        return {
            "T_world_camera": {"guess": self.T_guess.tolist(), "floor_corrected": self.T_floor.tolist(), "icp": self.T_icp.tolist()},
            "candidates": self.candidates, "icp_fitness": self.icp_fitness, "icp_rmse_m": self.icp_rmse_m,
            "tiles": {str(t): {"state": s.value, "physical_support": self.physical.get(t, 0), "virtual_support": self.virtual.get(t, 0)}
                      for t, s in sorted(self.states.items())},
        }


def camera_heading(T_world_camera: np.ndarray) -> float:
    """The yaw of the Kinect body: its optical axis (z) projected on the floor."""
    z = np.asarray(T_world_camera)[:3, 2]
    return math.atan2(z[1], z[0])


def floor_corrected(depth_m: np.ndarray, T_guess: np.ndarray, calibration: KinectCalibration,
                    settings: InspectionSettings) -> np.ndarray:
    """P_p: the guess's x, y and yaw with the height, pitch and roll that the frame's floor gives
    (T_f has no yaw component, and moves the Kinect vertically only)."""
    try:
        fit = fit_floor([depth_m], calibration, settings=settings.floor)
    except CalibrationError as exc:
        raise InspectionError(f"floor correction: {exc}") from None
    x, y = float(T_guess[0, 3]), float(T_guess[1, 3])
    return fit.calibration.T_world_camera(x, y, camera_heading(T_guess))


def candidate_points(points_world: np.ndarray, virtual: VirtualStructure, settings: InspectionSettings) -> np.ndarray:
    """C_1: readings inside S_a's bounding box (grown by the margin) and off the floor."""
    lo, hi = virtual.aabb
    lo = lo - settings.margin_m
    hi = hi + settings.margin_m
    inside = np.all((points_world >= lo) & (points_world <= hi), axis=1)
    return points_world[inside & (points_world[:, 2] > settings.floor_band_m)]


def icp_refine(candidates: np.ndarray, virtual: VirtualStructure, settings: InspectionSettings) -> tuple[np.ndarray, float, float]:
    """T_ICP aligning C_1 to S_a by 6-D point-to-plane ICP (open3d), coarse to fine."""
    import open3d as o3d

    reg = o3d.pipelines.registration
    source = o3d.geometry.PointCloud(o3d.utility.Vector3dVector(candidates))
    target = virtual.target_cloud()
    T = np.eye(4)
    result = None
    for distance, iterations in settings.icp_stages:
        result = reg.registration_icp(source, target, distance, T, reg.TransformationEstimationPointToPlane(),
                                      reg.ICPConvergenceCriteria(max_iteration=iterations))
        T = np.asarray(result.transformation)
    assert result is not None
    return T, float(result.fitness), float(result.inlier_rmse)


def support_counts(depth_m: np.ndarray, T_world_camera: np.ndarray, virtual: VirtualStructure,
                   calibration: KinectCalibration, settings: InspectionSettings,
                   intrinsics_mode: str = "depth") -> tuple[dict[int, int], dict[int, int]]:
    """(p_i, v_i) per tile of S_a: see the module's notes for how they are counted."""
    cast = virtual.cast(T_world_camera, calibration.intrinsics(intrinsics_mode))
    seen = np.isfinite(depth_m)
    tiles = cast["tile_ids"]
    agree = seen & (np.abs(np.where(seen, depth_m, 0.0) - cast["z"]) < settings.support_distance_m)
    physical, virtual_support = {}, {}
    for t in virtual.tiles:
        on_tile = tiles == t
        virtual_support[t] = int(np.count_nonzero(on_tile & seen))
        physical[t] = int(np.count_nonzero(on_tile & agree))
    return physical, virtual_support


def inspect_view(depth_m: np.ndarray, T_guess: np.ndarray, virtual: VirtualStructure,
                 calibration: KinectCalibration | None = None, settings: InspectionSettings = InspectionSettings(),
                 intrinsics_mode: str = "depth") -> ViewInspection:
    """Inspect one depth frame (metres, NaN = no reading) taken from about T_guess."""
    cal = calibration or KinectCalibration()
    depth = np.where(depth_m <= settings.max_range_m, depth_m, np.nan)
    T_floor = floor_corrected(depth, np.asarray(T_guess, dtype=np.float64), cal, settings)
    points = depth_to_points(depth, cal.intrinsics(intrinsics_mode))
    points = points[np.isfinite(points[:, 2])]
    candidates = candidate_points(transform_points(points, T_floor), virtual, settings)
    if len(candidates) < settings.min_candidates:
        raise InspectionError(f"only {len(candidates)} readings near the structure (need {settings.min_candidates}): "
                              "is it in view, and is the pose guess within a few centimetres?")
    T_icp_delta, fitness, rmse = icp_refine(candidates, virtual, settings)
    T_icp = T_icp_delta @ T_floor
    physical, virtual_support = support_counts(depth, T_icp, virtual, cal, settings, intrinsics_mode)
    states = {t: classify(physical[t], virtual_support[t], settings.classify) for t in virtual.tiles}
    return ViewInspection(np.asarray(T_guess, dtype=np.float64), T_floor, T_icp, len(candidates), fitness, rmse,
                          physical, virtual_support, states)


def inspect_views(views: Sequence[tuple[np.ndarray, np.ndarray]], virtual: VirtualStructure,
                  calibration: KinectCalibration | None = None, settings: InspectionSettings = InspectionSettings(),
                  intrinsics_mode: str = "depth") -> tuple[list[ViewInspection], dict[int, TileState]]:
    """Inspect (depth_m, T_guess) views and merge them into one state per tile."""
    done = [inspect_view(d, T, virtual, calibration, settings, intrinsics_mode) for d, T in views]
    merged = merge_states({t: (v.states[t], v.virtual[t]) for t in v.states} for v in done)
    return done, merged


def pose_error(T_estimate: np.ndarray, T_true: np.ndarray) -> tuple[float, float]:
    """Position (m) and rotation (rad) error between two poses."""
    delta = np.linalg.inv(T_true) @ T_estimate
    angle = math.acos(max(-1.0, min(1.0, (np.trace(delta[:3, :3]) - 1) / 2)))
    return float(np.linalg.norm(T_estimate[:3, 3] - T_true[:3, 3])), angle


__all__: Iterable[str] = ["InspectionError", "InspectionSettings", "ViewInspection", "inspect_view", "inspect_views", "pose_error"]
