"""Inspection with clutter (issue 15): another robot standing beside the structure, a tile in a gripper.

    .venv/bin/python bench/bench_inspect_clutter.py [--scenes N] [--quick] [--json]

The scenes are the issue's, so that nobody picks the noise:
- the Kinect noise model as it stands (`KinectNoise()` defaults) and the default intrinsics;
- six patrol views 0.8 m from the structure's centre (first view at a random angle);
- believed poses off by up to 5 cm (uniform in the disc) and 10 degrees (uniform);
- the testbed and cube:3 of 5 cm cubes, alternately; S_a a random moment of the build (as in
  bench_inspect.py: a down-closed set of tiles, in most scenes one just-placed tile missing);
- clutter: another robot, a box of 0.33 x 0.33 x 0.10 m with a 5 x 5 x 40 cm column (its arm) at
  the side nearest the structure, standing 3, 5, 8, 15 or 30 cm (in turn) from the nearest tile
  of S_a, on a random side, so that some views see it in front of tiles;
- every fifth scene also a tile-sized box hanging 5 cm above the structure (a tile in a gripper).

The inspection gets only the frames, the believed poses and S_a; the truth scores it. A view
the inspection refuses (not aligned, or an InspectionError) counts as refused. Prints, per
clutter distance: missing tiles found, standing tiles called missing (goal 0), standing tiles
left undetermined, views refused, and views accepted more than 1 cm or 1 degree off.
"""

from __future__ import annotations

import argparse
import dataclasses
import json
import math
import os
import sys
import time
from pathlib import Path

import numpy as np

REPO = Path(__file__).resolve().parent.parent
sys.path.insert(0, str(REPO))
sys.path.insert(0, str(REPO / "bench"))

from bench_inspect import random_state  # noqa: E402

from m3lab.behaviours.patrol import PatrolPlan  # noqa: E402
from m3lab.drivers.kinect_freenect.calibration import KinectCalibration  # noqa: E402
from m3lab.perception.inspection import TileState, VirtualStructure, inspect_view, merge_states  # noqa: E402
from m3lab.perception.inspection.pipeline import InspectionError, pose_error  # noqa: E402
from m3lab.perception.inspection.views import KinectMount  # noqa: E402
from m3lab.perception.kinect_render import CLUTTER, KinectNoise, KinectScene, render_frame, structure_meshes  # noqa: E402
from m3lab.structure.loader import load_structure  # noqa: E402
from m3lab.structure.model import Structure  # noqa: E402

DISTANCES_M = (0.03, 0.05, 0.08, 0.15, 0.30)
ROBOT_BASE = (0.33, 0.33, 0.10)
ROBOT_ARM = (0.05, 0.05, 0.40)
GRIPPER_GAP_M = 0.05
POSITION_BOUND_M, YAW_BOUND_DEG = 0.05, 10.0


def scaled(structure: Structure, factor: float, name: str) -> Structure:
    """The same structure with every length multiplied by `factor` (cube:3 of 5 cm cubes)."""
    types = {k: dataclasses.replace(v, footprint=tuple((x * factor, y * factor) for x, y in v.footprint), height=v.height * factor)
             for k, v in structure.tile_types.items()}
    tiles = {k: dataclasses.replace(t, position=tuple(c * factor for c in t.position)) for k, t in structure.tiles.items()}
    return dataclasses.replace(structure, name=name, tile_types=types, tiles=tiles)


def _segment_distance(p: np.ndarray, a: np.ndarray, b: np.ndarray) -> float:
    t = float(np.clip(np.dot(p - a, b - a) / np.dot(b - a, b - a), 0.0, 1.0))
    return float(np.linalg.norm(p - (a + t * (b - a))))


def polygon_gap(p: np.ndarray, q: np.ndarray) -> float:
    """The distance between two convex polygons that do not overlap (vertex to edge, both ways)."""
    best = math.inf
    for one, other in ((p, q), (q, p)):
        for v in one:
            for i in range(len(other)):
                best = min(best, _segment_distance(v, other[i], other[(i + 1) % len(other)]))
    return best


def robot_footprint(centre: np.ndarray, yaw: float) -> np.ndarray:
    hx, hy = ROBOT_BASE[0] / 2, ROBOT_BASE[1] / 2
    c, s = math.cos(yaw), math.sin(yaw)
    corners = np.array([(-hx, -hy), (hx, -hy), (hx, hy), (-hx, hy)])
    return corners @ np.array([[c, s], [-s, c]]) + centre


def place_robot(structure: Structure, tiles: list[int], gap_m: float, angle: float) -> tuple[np.ndarray, float]:
    """The robot's centre and yaw: on the ray from the structure's centre at `angle`, facing the
    centre (its arm on the near side), `gap_m` from the nearest tile's footprint."""
    footprints = [vertices[: len(vertices) // 2, :2] for vertices, _ in structure_meshes(structure, tiles=tiles).values()]
    centre = np.array(structure.centroid())
    direction = np.array([math.cos(angle), math.sin(angle)])
    yaw = angle + math.pi  # +x (the arm's side) toward the structure

    def gap(r: float) -> float:  # -1 where the box overlaps a tile
        box = robot_footprint(centre + r * direction, yaw)
        if any(_inside(f, box).any() or _inside(box, f).any() for f in footprints):
            return -1.0
        return min(polygon_gap(box, f) for f in footprints)

    lo, hi = 0.0, 2.0  # over the centre the box overlaps; 2 m out it is clear: bisect gap(r) = gap_m
    for _ in range(40):
        mid = (lo + hi) / 2
        lo, hi = (mid, hi) if gap(mid) < gap_m else (lo, mid)
    return centre + hi * direction, yaw


def _inside(points: np.ndarray, polygon: np.ndarray) -> np.ndarray:
    """Which points lie strictly inside a convex polygon (either winding)."""
    edges = np.roll(polygon, -1, axis=0) - polygon
    rel = points[:, None, :] - polygon[None, :, :]
    cross = edges[None, :, 0] * rel[..., 1] - edges[None, :, 1] * rel[..., 0]
    return np.all(cross > 1e-12, axis=1) | np.all(cross < -1e-12, axis=1)


def scene_for(structure: Structure, s_a: list[int], missing: list[int], gap_m: float, gripper: bool,
              rng: np.random.Generator) -> tuple[KinectScene, dict]:
    standing = [t for t in s_a if t not in missing]
    scene = KinectScene()
    scene.add_floor()
    scene.add_structure(structure, tiles=standing)
    centre, yaw = place_robot(structure, s_a, gap_m, float(rng.uniform(0, 2 * math.pi)))
    scene.add_robot(centre, yaw, ROBOT_BASE, ROBOT_ARM)
    info = {"robot_xy": centre.tolist(), "robot_yaw": yaw}
    if gripper:
        tile = structure.tiles[int(rng.choice(s_a))]
        kind = structure.tile_types[tile.type]
        fp = np.asarray(kind.footprint)
        size = (*(fp.max(axis=0) - fp.min(axis=0)), kind.height)
        top = max(structure.tiles[t].position[2] + structure.tile_types[structure.tiles[t].type].height for t in s_a)
        z = top + GRIPPER_GAP_M + size[2] / 2
        scene.add_box((tile.position[0], tile.position[1], z), size, tile.yaw, CLUTTER)
        info["gripper_tile_xy"] = [tile.position[0], tile.position[1]]
    return scene, info


def run_scene(structures: list[Structure], index: int, cal: KinectCalibration, mount: KinectMount) -> dict:
    rng = np.random.default_rng(1000 + index)
    structure = structures[index % len(structures)]
    gap_m = DISTANCES_M[(index // len(structures)) % len(DISTANCES_M)]
    gripper = index % 5 == 4
    s_a, missing = random_state(structure, rng)
    scene, info = scene_for(structure, s_a, missing, gap_m, gripper, rng)
    plan = PatrolPlan(structure.centroid(), 0.8, 6, first_angle_rad=float(rng.uniform(0, 2 * math.pi)))
    virtual = VirtualStructure(structure, s_a)
    views, errors, refused, wrong, times, stages = [], [], 0, 0, [], []
    for pose in plan.viewpoints():
        T_true = mount.T_world_camera(pose)
        raw = render_frame(scene, T_true, cal.intrinsics("depth"), KinectNoise(), rng=rng).raw
        r, a = POSITION_BOUND_M * math.sqrt(rng.random()), rng.uniform(0, 2 * math.pi)
        believed = (pose[0] + r * math.cos(a), pose[1] + r * math.sin(a),
                    pose[2] + math.radians(rng.uniform(-YAW_BOUND_DEG, YAW_BOUND_DEG)))
        depth = cal.depth_model.raw_to_metres(raw)
        t0 = time.perf_counter()
        try:
            result = inspect_view(depth, mount.T_world_camera(believed), virtual, cal)
        except InspectionError:
            times.append(time.perf_counter() - t0)
            refused += 1
            continue
        times.append(time.perf_counter() - t0)
        stages.append(getattr(result, "timings_s", {}))
        if not result.aligned:
            refused += 1
            continue
        e_pos, e_rot = pose_error(result.T_icp, T_true)
        errors.append((e_pos, math.degrees(e_rot)))
        wrong += e_pos > 0.01 or math.degrees(e_rot) > 1.0
        views.append({t: (result.states[t], result.virtual[t]) for t in result.states})
    merged = merge_states(views)
    state = {t: merged.get(t, TileState.OCCLUDED) for t in s_a}
    present = [t for t in s_a if t not in missing]
    return {
        "index": index, "structure": structure.name, "gap_m": gap_m, "gripper": gripper, **info,
        "missing": missing, "found": [t for t in missing if state[t] is TileState.MISSING],
        "false_missing": [t for t in present if state[t] is TileState.MISSING],
        "undetermined": [t for t in present if state[t] is TileState.OCCLUDED],
        "present": len(present), "views": 6, "refused": refused, "accepted_wrong": wrong,
        "errors": errors, "s_per_view": times, "stages_s": stages,
    }


def summarize(runs: list[dict]) -> dict:
    pos = [e[0] * 1000 for r in runs for e in r["errors"]]
    rot = [e[1] for r in runs for e in r["errors"]]
    pct = (lambda v, q: float(np.percentile(v, q)) if v else float("nan"))
    return {
        "scenes": len(runs),
        "missing_tiles": sum(len(r["missing"]) for r in runs),
        "missing_found": sum(len(r["found"]) for r in runs),
        "present_tiles": sum(r["present"] for r in runs),
        "false_missing": sum(len(r["false_missing"]) for r in runs),
        "undetermined": sum(len(r["undetermined"]) for r in runs),
        "views": sum(r["views"] for r in runs),
        "views_refused": sum(r["refused"] for r in runs),
        "views_accepted_but_wrong": sum(r["accepted_wrong"] for r in runs),
        "position_error_mm_p95": pct(pos, 95), "rotation_error_deg_p95": pct(rot, 95),
        "s_per_view_median": float(np.median([t for r in runs for t in r["s_per_view"]])),
    }


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--scenes", type=int, default=100, help="scenes (default: %(default)s; 10 per distance and structure)")
    parser.add_argument("--quick", action="store_true", help="10 scenes")
    parser.add_argument("--json", action="store_true")
    args = parser.parse_args()
    count = 10 if args.quick else args.scenes
    structures = [load_structure("testbed"), scaled(load_structure("cube:3"), 0.05, "cube:3 (5 cm)")]
    cal, mount = KinectCalibration(), KinectMount()
    runs = []
    for index in range(count):
        runs.append(run_scene(structures, index, cal, mount))
        print(f"\rscene {index + 1}/{count}", end="", file=sys.stderr, flush=True)
    print(file=sys.stderr)
    by_gap = {f"{g * 100:.0f} cm": summarize([r for r in runs if r["gap_m"] == g]) for g in DISTANCES_M}
    out = {"by_distance": by_gap, "all": summarize(runs),
           "gripper_scenes": summarize([r for r in runs if r["gripper"]]) if any(r["gripper"] for r in runs) else None}
    if args.json:
        print(json.dumps(out, indent=2))
        return 0
    print(f"Inspection with clutter: {count} scenes (testbed and cube:3 of 5 cm), 6 views each, poses off <= 5 cm and 10 deg")
    print(f"{'clutter distance':17s} {'missing found':>14s} {'standing called missing':>24s} {'undetermined':>13s}"
          f" {'views refused':>14s} {'accepted >1cm off':>18s} {'pos p95 mm':>11s} {'rot p95 deg':>12s}")
    for name, s in [*by_gap.items(), ("all", out["all"]), ("with gripper box", out["gripper_scenes"])]:
        if s is None or not s["scenes"]:
            continue
        print(f"{name:17s} {s['missing_found']:>6d} of {s['missing_tiles']:<6d} {s['false_missing']:>12d} of {s['present_tiles']:<9d}"
              f" {s['undetermined']:>13d} {s['views_refused']:>6d} of {s['views']:<6d} {s['views_accepted_but_wrong']:>18d}"
              f" {s['position_error_mm_p95']:>11.2f} {s['rotation_error_deg_p95']:>12.3f}")
    print(f"time per view, median: {out['all']['s_per_view_median'] * 1000:.0f} ms wall clock; load average {os.getloadavg()[0]:.1f}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
