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
from collections.abc import Sequence
from dataclasses import dataclass, field

import numpy as np

from m3lab.calibration.floor import CalibrationError, FloorFitSettings, fit_floor
from m3lab.drivers.kinect_freenect.calibration import KinectCalibration
from m3lab.drivers.kinect_freenect.pointcloud import depth_to_points, transform_points
from m3lab.errors import M3labError
from m3lab.extras import require
from m3lab.perception.inspection.classify import (
    ClassifySettings,
    TileState,
    classify,
    merge_states,
)
from m3lab.perception.inspection.virtual import VirtualStructure

__all__ = ["InspectionError", "InspectionSettings", "ViewInspection", "align_to_structure", "inspect_view", "inspect_views", "pose_error"]


class InspectionError(M3labError):
    """A view cannot be inspected: no floor, or no point of the structure in it."""


@dataclass(frozen=True)
class InspectionSettings:
    margin_m: float = 0.05              # candidates C_1: inside S_a's bounding box grown by this
    floor_band_m: float = 0.01          # ... and higher than this above the corrected floor
    max_range_m: float = 3.0            # readings further away are too coarse to use
    search_margin_m: float = 0.25       # the yaw search looks this far around the box (the guess may be 20 cm off)
    search_yaw_deg: float = 12.0        # ... over yaw offsets within this of the guess
    search_step_deg: float = 3.0
    search_voxel_m: float = 0.008       # ... on the readings thinned to one per voxel
    search_target_m: float = 0.005      # ... against S_a sampled this coarsely
    score_distance_m: float = 0.006     # a seed is scored by the share of readings this close to S_a
    icp_stages: tuple[tuple[float, int], ...] = ((0.08, 15), (0.03, 10))  # the search's ICP: (max correspondence m, iterations)
    final_icp: tuple[float, int] = (0.02, 10)   # the paper's 6-D point-to-plane ICP on C_1
    min_candidates: int = 200
    min_alignment: float = 0.8          # a view that puts fewer of C_1 within score_distance_m of S_a is not trusted
    support_distance_m: float = 0.012   # a reading supports a tile when within this of the virtual depth
    classify: ClassifySettings = field(default_factory=ClassifySettings)
    floor: FloorFitSettings = field(default_factory=FloorFitSettings)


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
    alignment: float = 0.0    # share of C_1 within score_distance_m of S_a after ICP
    aligned: bool = True      # alignment >= min_alignment; a view that is not aligned classifies nothing

    def to_json(self) -> dict:
        return {
            "T_world_camera": {"guess": self.T_guess.tolist(), "floor_corrected": self.T_floor.tolist(), "icp": self.T_icp.tolist()},
            "candidates": self.candidates, "icp_fitness": self.icp_fitness, "icp_rmse_m": self.icp_rmse_m,
            "alignment": self.alignment, "aligned": self.aligned,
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


def candidate_points(points_world: np.ndarray, virtual: VirtualStructure, settings: InspectionSettings,
                     margin_m: float | None = None) -> np.ndarray:
    """C_1: readings inside S_a's bounding box (grown by the margin) and off the floor."""
    grow = settings.margin_m if margin_m is None else margin_m
    lo, hi = virtual.aabb
    lo = lo - grow
    hi = hi + grow
    inside = np.all((points_world >= lo) & (points_world <= hi), axis=1)
    return points_world[inside & (points_world[:, 2] > settings.floor_band_m)]


def _icp(source, target, distance: float, iterations: int, T: np.ndarray) -> np.ndarray:
    o3d = require("open3d", "vision")

    reg = o3d.pipelines.registration
    result = reg.registration_icp(source, target, distance, T, reg.TransformationEstimationPointToPlane(),
                                  reg.ICPConvergenceCriteria(max_iteration=iterations))
    return np.asarray(result.transformation)


def _yaw_about(xy: tuple[float, float], angle: float) -> np.ndarray:
    """A turn by `angle` about the vertical axis through (x, y)."""
    c, s = math.cos(angle), math.sin(angle)
    T = np.eye(4)
    T[:2, :2] = ((c, -s), (s, c))
    T[:2, 3] = np.array(xy) - T[:2, :2] @ np.array(xy)
    return T


def align_to_structure(points_world: np.ndarray, virtual: VirtualStructure, camera_xy: tuple[float, float],
                       settings: InspectionSettings) -> tuple[np.ndarray, int, float, float, float]:
    """T_ICP that aligns the floor-corrected readings to S_a: (T, |C_1|, fitness, RMS, alignment):
    fitness is the share of C_1 within the final ICP's correspondence distance and RMS theirs;
    alignment is the share within `score_distance_m`, which tells a wrong fit from a right one.

    The overhead system leaves the pose up to 5 cm and 10 degrees off (section 3.4.1), which
    moves a view of tiles a few centimetres across by more than their size: a local ICP from
    there finds the wrong faces. So ICP is seeded from yaw offsets about the Kinect, on the
    readings around the structure thinned out, and the seed whose result puts most readings
    within a few millimetres of S_a wins; then the paper's 6-D point-to-plane ICP runs on C_1
    (the readings inside the structure's box) from there.
    """
    o3d = require("open3d", "vision")

    wide = candidate_points(points_world, virtual, settings, settings.search_margin_m)
    if len(wide) < settings.min_candidates:
        raise InspectionError(f"only {len(wide)} readings near the structure (need {settings.min_candidates}): "
                              "is it in view, and is the pose guess within about 20 cm?")
    coarse = o3d.geometry.PointCloud(o3d.utility.Vector3dVector(wide)).voxel_down_sample(settings.search_voxel_m)
    coarse_points = np.asarray(coarse.points)
    search_target = virtual.target_cloud(settings.search_target_m)
    steps = round(settings.search_yaw_deg / settings.search_step_deg)
    best: tuple[float, np.ndarray] | None = None
    for k in range(-steps, steps + 1):
        T = _yaw_about(camera_xy, math.radians(k * settings.search_step_deg))
        for distance, iterations in settings.icp_stages:
            T = _icp(coarse, search_target, distance, iterations, T)
        score = float(np.mean(virtual.distances(transform_points(coarse_points, T)) < settings.score_distance_m))
        if best is None or score > best[0]:
            best = (score, T)
    assert best is not None
    T = best[1]
    # C_1 at the aligned pose: the readings inside the box, found again now that they line up
    c1 = candidate_points(transform_points(points_world, T), virtual, settings)
    if len(c1) < settings.min_candidates:
        raise InspectionError(f"only {len(c1)} readings on the structure after alignment (need {settings.min_candidates})")
    source = o3d.geometry.PointCloud(o3d.utility.Vector3dVector(c1))
    distance, iterations = settings.final_icp
    delta = _icp(source, virtual.target_cloud(), distance, iterations, np.eye(4))
    residual = virtual.distances(transform_points(c1, delta))
    inliers = residual < distance
    rmse = float(np.sqrt(np.mean(residual[inliers] ** 2))) if inliers.any() else float("inf")
    alignment = float(np.mean(residual < settings.score_distance_m))
    return delta @ T, len(c1), float(np.mean(inliers)), rmse, alignment


def support_counts(depth_m: np.ndarray, T_world_camera: np.ndarray, virtual: VirtualStructure,
                   calibration: KinectCalibration, settings: InspectionSettings,
                   intrinsics_mode: str = "depth") -> tuple[dict[int, int], dict[int, int]]:
    """(p_i, v_i) per tile of S_a: see the module's notes for how they are counted."""
    cast = virtual.cast(T_world_camera, calibration.intrinsics(intrinsics_mode))
    seen = np.isfinite(depth_m)
    tiles = cast["tile_ids"]
    agree = seen & (np.abs(np.where(seen, depth_m, 0.0) - cast["z"]) < settings.support_distance_m)
    on_tiles = tiles >= 0  # not the floor, not a miss
    size = max(virtual.tiles) + 1
    seen_per_tile = np.bincount(tiles[on_tiles & seen], minlength=size)
    agree_per_tile = np.bincount(tiles[on_tiles & agree], minlength=size)
    return ({t: int(agree_per_tile[t]) for t in virtual.tiles}, {t: int(seen_per_tile[t]) for t in virtual.tiles})


def inspect_view(depth_m: np.ndarray, T_guess: np.ndarray, virtual: VirtualStructure,
                 calibration: KinectCalibration | None = None, settings: InspectionSettings = InspectionSettings(),
                 intrinsics_mode: str = "depth") -> ViewInspection:
    """Inspect one depth frame (metres, NaN = no reading) taken from about T_guess."""
    cal = calibration or KinectCalibration()
    depth = np.where(depth_m <= settings.max_range_m, depth_m, np.nan)
    T_floor = floor_corrected(depth, np.asarray(T_guess, dtype=np.float64), cal, settings)
    points = depth_to_points(depth, cal.intrinsics(intrinsics_mode))
    points = points[np.isfinite(points[:, 2])]
    camera_xy = (float(T_floor[0, 3]), float(T_floor[1, 3]))
    T_align, candidates, fitness, rmse, score = align_to_structure(transform_points(points, T_floor), virtual, camera_xy, settings)
    T_icp = T_align @ T_floor
    physical, virtual_support = support_counts(depth, T_icp, virtual, cal, settings, intrinsics_mode)
    aligned = score >= settings.min_alignment
    # a view that did not line up says nothing about any tile: every tile is occluded in it
    states = {t: classify(physical[t], virtual_support[t], settings.classify) if aligned else TileState.OCCLUDED
              for t in virtual.tiles}
    return ViewInspection(np.asarray(T_guess, dtype=np.float64), T_floor, T_icp, candidates, fitness, rmse,
                          physical, virtual_support, states, score, aligned)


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

