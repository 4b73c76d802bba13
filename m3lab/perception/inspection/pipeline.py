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

import dataclasses
import math
import time
from collections.abc import Sequence
from dataclasses import dataclass, field

import numpy as np

from m3lab.calibration.floor import CalibrationError, FloorFitSettings, fit_floor
from m3lab.drivers.kinect_freenect.calibration import Intrinsics, KinectCalibration
from m3lab.drivers.kinect_freenect.pointcloud import depth_to_points, transform_points
from m3lab.errors import M3labError
from m3lab.perception.inspection.align import IcpStage, icp, near_surface, pose_search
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
    point_stride: int = 2               # the alignment uses every 2nd pixel of every 2nd row
    floor_stride: int = 4               # ... and the floor fit every 4th (as accurate here as every pixel: 0.57 mm, 0.034 deg p95)
    top_margin_m: float = 0.02          # ... and at most this above S_a's top
    search_margin_m: float = 0.25       # the search looks this far around the box (the guess may be 20 cm off)
    search_yaw_deg: float = 12.0        # ... over turns about the Kinect within this of the guess
    search_step_deg: float = 3.0
    search_shift_m: float = 0.08        # ... and shifts in x and y within this
    search_shift_step_m: float = 0.02
    search_voxel_m: float = 0.02        # ... on the readings thinned to one per voxel
    search_distance_m: float = 0.015    # ... each pose scored by the share of readings this close to S_a
    search_keep: int = 3                # the best poses of the search go on to ICP
    icp_stages: tuple[tuple[float, int], ...] = ((0.03, 6), (0.015, 4))  # their ICP: (max correspondence m, iterations)
    score_distance_m: float = 0.006     # ... and the one that puts most readings this close to S_a wins
    neighbourhood_m: float = 0.02       # C_1 for the final ICP: the readings this close to S_a at the search's pose
    final_voxel_m: float = 0.002        # ... thinned to one per voxel (coarser costs accuracy: p95 0.95 mm at 5 mm)
    final_icp: tuple[float, int] = (0.02, 1)   # the final ICP in x, y, yaw on C_1 (closest points from the grid)
    final_exact_iterations: int = 3     # ... then with exact closest points
    min_candidates: int = 200
    min_alignment: float = 0.8          # a view that puts fewer of C_1 within score_distance_m of S_a is not trusted
    min_explained: float = 0.5          # ... or fewer of the readings in S_a's box (grown by 1 cm) within neighbourhood_m of it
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
    explained: float = 1.0    # share of the readings in S_a's box that lie near S_a
    timings_s: dict[str, float] = field(default_factory=dict)  # per stage: floor, candidates, icp, virtual, classify

    def to_json(self) -> dict:
        return {
            "T_world_camera": {"guess": self.T_guess.tolist(), "floor_corrected": self.T_floor.tolist(), "icp": self.T_icp.tolist()},
            "candidates": self.candidates, "icp_fitness": self.icp_fitness, "icp_rmse_m": self.icp_rmse_m,
            "alignment": self.alignment, "explained": self.explained, "aligned": self.aligned,
            "tiles": {str(t): {"state": s.value, "physical_support": self.physical.get(t, 0), "virtual_support": self.virtual.get(t, 0)}
                      for t, s in sorted(self.states.items())},
        }


def camera_heading(T_world_camera: np.ndarray) -> float:
    """The yaw of the Kinect body: its optical axis (z) projected on the floor."""
    z = np.asarray(T_world_camera)[:3, 2]
    return math.atan2(z[1], z[0])


def thinned(depth_m: np.ndarray, intrinsics: Intrinsics, stride: int) -> tuple[np.ndarray, Intrinsics]:
    """Every `stride`-th pixel of every `stride`-th row, and the camera that sees exactly those pixels."""
    if stride == 1:
        return depth_m, intrinsics
    h, w = depth_m[::stride, ::stride].shape
    return depth_m[::stride, ::stride], dataclasses.replace(
        intrinsics, fx=intrinsics.fx / stride, fy=intrinsics.fy / stride,
        cx=intrinsics.cx / stride, cy=intrinsics.cy / stride, width=w, height=h)


def floor_corrected(depth_m: np.ndarray, T_guess: np.ndarray, calibration: KinectCalibration,
                    settings: InspectionSettings, intrinsics_mode: str = "depth") -> np.ndarray:
    """P_p: the guess's x, y and yaw with the height, pitch and roll that the frame's floor gives
    (T_f has no yaw component, and moves the Kinect vertically only)."""
    depth, intrinsics = thinned(depth_m, calibration.intrinsics(intrinsics_mode), settings.floor_stride)
    thin = dataclasses.replace(calibration, depth=intrinsics)
    try:
        fit = fit_floor([depth], thin, settings=settings.floor)
    except CalibrationError as exc:
        raise InspectionError(f"floor correction: {exc}") from None
    x, y = float(T_guess[0, 3]), float(T_guess[1, 3])
    return fit.calibration.T_world_camera(x, y, camera_heading(T_guess))


def candidate_points(points_world: np.ndarray, virtual: VirtualStructure, settings: InspectionSettings,
                     margin_m: float | None = None) -> np.ndarray:
    """The readings inside S_a's bounding box (grown sideways by the margin), off the floor and at
    most top_margin_m above S_a's top (nothing higher belongs to a tile: an arm, a tile in a gripper)."""
    grow = settings.margin_m if margin_m is None else margin_m
    lo, hi = virtual.aabb
    inside = np.all((points_world[:, :2] >= lo[:2] - grow) & (points_world[:, :2] <= hi[:2] + grow), axis=1)
    z = points_world[:, 2]
    return points_world[inside & (z > settings.floor_band_m) & (z <= hi[2] + min(grow, settings.top_margin_m))]


def voxel_thinned(points: np.ndarray, voxel_m: float) -> np.ndarray:
    """One point per voxel (the first), so that dense near surfaces do not outweigh far ones."""
    if len(points) == 0:
        return points  # an alignment that moved every reading off S_a: the caller refuses the view
    cells = np.floor(points / voxel_m).astype(np.int64)
    cells -= cells.min(axis=0)
    span = cells.max(axis=0) + 1
    keys = (cells[:, 0] * span[1] + cells[:, 1]) * span[2] + cells[:, 2]
    _, first = np.unique(keys, return_index=True)
    return points[np.sort(first)]


@dataclass
class Alignment:
    T: np.ndarray          # T_ICP: moves the floor-corrected readings onto S_a
    candidates: int        # |C_1|, the readings near S_a that the final ICP used
    fitness: float
    rmse_m: float
    alignment: float       # share of C_1 within score_distance_m of S_a
    explained: float       # share of the readings in S_a's box (grown by 1 cm) near S_a


def align_to_structure(points_world: np.ndarray, virtual: VirtualStructure, camera_xy: tuple[float, float],
                       settings: InspectionSettings) -> Alignment:
    """T_ICP that aligns the floor-corrected readings to S_a, moving x, y and yaw.

    The overhead system leaves the pose up to 5 cm and 10 degrees off (section 3.4.1), which
    moves a view of tiles a few centimetres across by more than their size: a local ICP from
    there finds the wrong faces. So ICP is seeded from yaw offsets about the Kinect, on the
    readings around the structure thinned out, and the seed whose result puts most readings
    within a few millimetres of S_a wins. The final ICP runs on C_1, the readings within
    `neighbourhood_m` of S_a there (not S_a's box: another robot standing beside the structure
    would be in it). Height, roll and pitch stay the floor's (the search holds them; a last
    6-D step may correct them by at most a little).
    """
    wide = candidate_points(points_world, virtual, settings, settings.search_margin_m)
    if len(wide) < settings.min_candidates:
        raise InspectionError(f"only {len(wide)} readings near the structure (need {settings.min_candidates}): "
                              "is it in view, and is the pose guess within about 20 cm?")
    coarse = voxel_thinned(wide, settings.search_voxel_m)
    field = virtual.field
    steps = round(settings.search_yaw_deg / settings.search_step_deg)
    yaws = [math.radians(k * settings.search_step_deg) for k in range(-steps, steps + 1)]
    candidates = pose_search(coarse, field, camera_xy, yaws, settings.search_shift_m, settings.search_shift_step_m,
                             settings.search_distance_m, settings.search_keep)
    best: tuple[float, np.ndarray] | None = None
    for _, T in candidates:
        T = icp(coarse, field, T, [IcpStage(d, n) for d, n in settings.icp_stages])
        score = float(np.mean(near_surface(transform_points(coarse, T), field, settings.score_distance_m)))
        if best is None or score > best[0]:
            best = (score, T)
    assert best is not None
    T = best[1]
    # C_1 at the aligned pose: the readings near S_a's surface, found again now that they line up
    wide = transform_points(wide, T)
    box = candidate_points(wide, virtual, settings, 0.01)
    fine = voxel_thinned(candidate_points(wide, virtual, settings), settings.final_voxel_m)
    c1 = fine[near_surface(fine, field, settings.neighbourhood_m)]
    if len(c1) < settings.min_candidates:
        raise InspectionError(f"only {len(c1)} readings on the structure after alignment (need {settings.min_candidates})")
    distance, iterations = settings.final_icp
    delta = icp(c1, field, np.eye(4), [IcpStage(distance, iterations), IcpStage(distance, settings.final_exact_iterations, exact=True)])
    moved = transform_points(c1, delta)
    residual = np.linalg.norm(moved - field.closest(moved)[0], axis=1)
    inliers = residual < distance
    rmse = float(np.sqrt(np.mean(residual[inliers] ** 2))) if inliers.any() else float("inf")
    explained = float(np.mean(near_surface(transform_points(box, delta), field, settings.neighbourhood_m))) if len(box) else 0.0
    return Alignment(delta @ T, len(c1), float(np.mean(inliers)), rmse, float(np.mean(residual < settings.score_distance_m)), explained)


def structure_window(T_world_camera: np.ndarray, virtual: VirtualStructure,
                     intrinsics: Intrinsics) -> tuple[tuple[int, int, int, int], Intrinsics]:
    """The image rectangle (u0, v0, u1, v1) that S_a's bounding box projects into, and the camera
    of that window: only its pixels can see a tile, so only they are ray cast."""
    lo, hi = virtual.aabb
    corners = np.array([[x, y, z] for x in (lo[0], hi[0]) for y in (lo[1], hi[1]) for z in (lo[2], hi[2])])
    T_camera_world = np.linalg.inv(T_world_camera)
    p = corners @ T_camera_world[:3, :3].T + T_camera_world[:3, 3]
    full = (0, 0, intrinsics.width, intrinsics.height)
    if np.any(p[:, 2] < 0.05):  # a corner beside or behind the camera: cast everything
        return full, intrinsics
    u = intrinsics.fx * p[:, 0] / p[:, 2] + intrinsics.cx
    v = intrinsics.fy * p[:, 1] / p[:, 2] + intrinsics.cy
    u0, u1 = (int(np.clip(np.floor(u.min()) - 1, 0, intrinsics.width)), int(np.clip(np.ceil(u.max()) + 2, 0, intrinsics.width)))
    v0, v1 = (int(np.clip(np.floor(v.min()) - 1, 0, intrinsics.height)), int(np.clip(np.ceil(v.max()) + 2, 0, intrinsics.height)))
    if u1 <= u0 or v1 <= v0:
        u0, v0, u1, v1 = 0, 0, 1, 1  # the box is outside the image: one pixel, which sees no tile
    window = dataclasses.replace(intrinsics, cx=intrinsics.cx - u0, cy=intrinsics.cy - v0, width=u1 - u0, height=v1 - v0)
    return (u0, v0, u1, v1), window


def support_counts(depth_m: np.ndarray, T_world_camera: np.ndarray, virtual: VirtualStructure,
                   calibration: KinectCalibration, settings: InspectionSettings,
                   intrinsics_mode: str = "depth") -> tuple[dict[int, int], dict[int, int]]:
    """(p_i, v_i) per tile of S_a: see the module's notes for how they are counted.

    A reading nearer than the virtual surface (by more than support_distance_m) is something
    in front of the tile that S_a does not hold, another robot, a tile in a gripper: that pixel
    says nothing about the tile, so it counts in neither (the tile is occluded there, never
    missing). A reading behind the virtual surface is the evidence of a missing tile.
    """
    (u0, v0, u1, v1), intrinsics = structure_window(T_world_camera, virtual, calibration.intrinsics(intrinsics_mode))
    depth_m = depth_m[v0:v1, u0:u1]
    cast = virtual.cast(T_world_camera, intrinsics)
    seen = np.isfinite(depth_m)
    tiles = cast["tile_ids"]
    gap = np.where(seen, depth_m, np.inf) - cast["z"]  # > 0: the reading is behind the virtual surface
    agree = seen & (np.abs(gap) < settings.support_distance_m)
    unoccluded = seen & (gap > -settings.support_distance_m)
    on_tiles = tiles >= 0  # not the floor, not a miss
    size = max(virtual.tiles) + 1
    seen_per_tile = np.bincount(tiles[on_tiles & unoccluded], minlength=size)
    agree_per_tile = np.bincount(tiles[on_tiles & agree], minlength=size)
    return ({t: int(agree_per_tile[t]) for t in virtual.tiles}, {t: int(seen_per_tile[t]) for t in virtual.tiles})


def inspect_view(depth_m: np.ndarray, T_guess: np.ndarray, virtual: VirtualStructure,
                 calibration: KinectCalibration | None = None, settings: InspectionSettings = InspectionSettings(),
                 intrinsics_mode: str = "depth") -> ViewInspection:
    """Inspect one depth frame (metres, NaN = no reading) taken from about T_guess."""
    cal = calibration or KinectCalibration()
    clock = [time.perf_counter()]
    timings: dict[str, float] = {}

    def lap(stage: str) -> None:
        clock.append(time.perf_counter())
        timings[stage] = clock[-1] - clock[-2]

    depth = np.where(depth_m <= settings.max_range_m, depth_m, np.nan)
    T_floor = floor_corrected(depth, np.asarray(T_guess, dtype=np.float64), cal, settings, intrinsics_mode)
    lap("floor")
    points = depth_to_points(*thinned(depth, cal.intrinsics(intrinsics_mode), settings.point_stride))
    points = transform_points(points[np.isfinite(points[:, 2])], T_floor)
    lap("candidates")
    camera_xy = (float(T_floor[0, 3]), float(T_floor[1, 3]))
    fit = align_to_structure(points, virtual, camera_xy, settings)
    T_icp = fit.T @ T_floor
    lap("icp")
    physical, virtual_support = support_counts(depth, T_icp, virtual, cal, settings, intrinsics_mode)
    lap("virtual")
    aligned = fit.alignment >= settings.min_alignment and fit.explained >= settings.min_explained
    # a view that did not line up says nothing about any tile: every tile is occluded in it
    states = {t: classify(physical[t], virtual_support[t], settings.classify) if aligned else TileState.OCCLUDED
              for t in virtual.tiles}
    lap("classify")
    return ViewInspection(np.asarray(T_guess, dtype=np.float64), T_floor, T_icp, fit.candidates, fit.fitness, fit.rmse_m,
                          physical, virtual_support, states, fit.alignment, aligned, fit.explained, timings)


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

