"""Inspection benchmark (section 3.4): missing tiles found, pose recovered, time per view.

    .venv/bin/python bench/bench_inspect.py [--trials N] [--quick] [--json]

Each trial is a moment of a build of the testbed structure: S_a, the tiles believed placed, is
a random prefix of a build order (supports first; the base tiles 1 and 2 always in), and in
most trials one tile just placed (one that nothing in S_a stands on) is in fact missing. The
scanning robot takes the six patrol views (0.8 m from the centre, Kinect 0.55 m up, 30 degrees
down) and believes poses that are off by the overhead system's error, at two levels:
- "m3lab": within 2 cm and 3 degrees (m3lab's overhead localization is within 5 mm and 0.5
  degree at p95; the rest is the Kinect mount's uncertainty on the base);
- "paper": within 5 cm and 10 degrees, the paper's overhead system (section 3.4.1).
Frames are rendered with the Kinect v1 noise model. The inspection gets only the frames, the
believed poses and S_a; the truth scores it afterwards.

Prints per level: the share of missing tiles found (merged over the views), present tiles
called missing (false alarms), present tiles left undetermined (occluded in every view), views
left out as not aligned, the pose error of the aligned views after ICP (median, p95, max) and
the time per view (median).
"""

from __future__ import annotations

import argparse
import json
import math
import os
import statistics
import sys
import time
from pathlib import Path

import numpy as np

REPO = Path(__file__).resolve().parent.parent
sys.path.insert(0, str(REPO))

from m3lab.behaviours.patrol import PatrolPlan
from m3lab.drivers.kinect_freenect.calibration import KinectCalibration
from m3lab.perception.inspection import TileState, VirtualStructure, inspect_views
from m3lab.perception.inspection.pipeline import pose_error
from m3lab.perception.inspection.views import KinectMount
from m3lab.perception.kinect_render import KinectNoise, KinectScene, render_frame
from m3lab.structure.loader import load_structure

LEVELS = {"m3lab": (0.02, 3.0), "paper": (0.05, 10.0)}  # position bound m, yaw bound deg


def random_state(structure, rng: np.random.Generator) -> tuple[list[int], list[int]]:
    """(S_a, missing): a random down-closed set of tiles and at most one just-placed tile of it absent."""
    supports = structure.supports
    built = set(structure.prebuilt)
    order = []
    while len(built) < len(structure.tiles):
        ready = sorted(t for t in structure.tiles if t not in built and all(p in built for p in supports.predecessors(t)))
        t = int(rng.choice(ready))
        built.add(t)
        order.append(t)
    size = int(rng.integers(3, len(order) + 1))
    s_a = sorted(set(structure.prebuilt) | set(order[:size]))
    tops = [t for t in s_a if t not in structure.prebuilt and not any(s in s_a for s in supports.successors(t))]
    missing = [int(rng.choice(tops))] if tops and rng.random() < 0.8 else []
    return s_a, missing


def trial(structure, seed: int, level: tuple[float, float], cal: KinectCalibration, mount: KinectMount) -> dict:
    rng = np.random.default_rng(seed)
    s_a, missing = random_state(structure, rng)
    scene = KinectScene()
    scene.add_floor()
    scene.add_structure(structure, tiles=[t for t in s_a if t not in missing])
    plan = PatrolPlan(structure.centroid(), 0.8, 6, first_angle_rad=float(rng.uniform(0, 2 * math.pi)))
    views, truth = [], []
    bound_m, bound_deg = level
    for pose in plan.viewpoints():
        T_true = mount.T_world_camera(pose)
        raw = render_frame(scene, T_true, cal.intrinsics("depth"), KinectNoise(), rng=rng).raw
        r, a = bound_m * math.sqrt(rng.random()), rng.uniform(0, 2 * math.pi)  # uniform in the disc
        believed = (pose[0] + r * math.cos(a), pose[1] + r * math.sin(a), pose[2] + math.radians(rng.uniform(-bound_deg, bound_deg)))
        views.append((cal.depth_model.raw_to_metres(raw), mount.T_world_camera(believed)))
        truth.append(T_true)
    virtual = VirtualStructure(structure, s_a)
    t0, c0 = time.perf_counter(), time.process_time()
    done, merged = inspect_views(views, virtual, cal)
    per_view = (time.perf_counter() - t0) / len(views)
    cpu_per_view = (time.process_time() - c0) / len(views)
    errors = [pose_error(v.T_icp, T) for v, T in zip(done, truth)]
    present = [t for t in s_a if t not in missing]
    return {
        "seed": seed, "built": len(s_a), "missing": missing,
        "found": [t for t in missing if merged[t] is TileState.MISSING],
        "false_missing": [t for t in present if merged[t] is TileState.MISSING],
        "undetermined": [t for t in present if merged[t] is TileState.OCCLUDED],
        "present": len(present),
        "aligned": [v.aligned for v in done],
        "errors": [(e[0], math.degrees(e[1])) for e, v in zip(errors, done) if v.aligned],
        "accepted_wrong": sum(1 for e, v in zip(errors, done) if v.aligned and e[0] > 0.01),
        "s_per_view": per_view, "cpu_s_per_view": cpu_per_view, "scan_s": per_view * len(views),
        "stages_s": [v.timings_s for v in done],
    }


def summarize(runs: list[dict]) -> dict:
    missing = sum(len(r["missing"]) for r in runs)
    present = sum(r["present"] for r in runs)
    errors = [e for r in runs for e in r["errors"]]
    views = [a for r in runs for a in r["aligned"]]
    pos = sorted(e[0] * 1000 for e in errors)
    rot = sorted(e[1] for e in errors)

    def pct(values: list[float], q: float) -> float:
        return float(np.percentile(values, q)) if values else float("nan")

    return {
        "trials": len(runs),
        "missing_tiles": missing,
        "missing_found": sum(len(r["found"]) for r in runs),
        "present_tiles": present,
        "false_missing": sum(len(r["false_missing"]) for r in runs),
        "undetermined": sum(len(r["undetermined"]) for r in runs),
        "views": len(views),
        "views_not_aligned": views.count(False),
        "views_accepted_but_wrong": sum(r["accepted_wrong"] for r in runs),
        "position_error_mm": {"p50": pct(pos, 50), "p95": pct(pos, 95), "max": max(pos, default=float("nan"))},
        "rotation_error_deg": {"p50": pct(rot, 50), "p95": pct(rot, 95), "max": max(rot, default=float("nan"))},
        "s_per_view_median": statistics.median(r["s_per_view"] for r in runs),
        "cpu_s_per_view_median": statistics.median(r["cpu_s_per_view"] for r in runs),
        "scan_s_median": statistics.median(r["scan_s"] for r in runs),
        "stage_s_median": {k: statistics.median(v[k] for r in runs for v in r["stages_s"]) for k in runs[0]["stages_s"][0]},
    }


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--trials", type=int, default=20, help="trials per error level (default: %(default)s)")
    parser.add_argument("--quick", action="store_true", help="4 trials per level")
    parser.add_argument("--json", action="store_true")
    args = parser.parse_args()
    trials = 4 if args.quick else args.trials
    structure = load_structure("testbed")
    cal, mount = KinectCalibration(), KinectMount()
    out = {}
    for name, level in LEVELS.items():
        runs = []
        for seed in range(trials):
            runs.append(trial(structure, seed, level, cal, mount))
            print(f"\r{name}: trial {seed + 1}/{trials}", end="", file=sys.stderr, flush=True)
        print(file=sys.stderr)
        out[name] = summarize(runs)
    if args.json:
        print(json.dumps(out, indent=2))
        return 0
    print(f"load average at the end: {os.getloadavg()[0]:.1f}")
    print(f"Inspection of the testbed structure, {trials} trials per level, 6 views each (Kinect v1 noise model)")
    print(f"{'pose guess within':28s} {'missing found':>14s} {'false missing':>14s} {'undetermined':>13s} {'views left out':>15s}"
          f" {'pos err p50/p95/max mm':>23s} {'rot err p50/p95/max deg':>24s} {'s/view':>7s}")
    for name, s in out.items():
        b_m, b_deg = LEVELS[name]
        p, r = s["position_error_mm"], s["rotation_error_deg"]
        print(f"{name + f' ({b_m * 100:.0f} cm, {b_deg:.0f} deg)':28s} {s['missing_found']:>6d} of {s['missing_tiles']:<5d}"
              f" {s['false_missing']:>5d} of {s['present_tiles']:<6d} {s['undetermined']:>13d} {s['views_not_aligned']:>6d} of {s['views']:<6d}"
              f" {p['p50']:>7.2f} {p['p95']:>6.2f} {p['max']:>7.2f} {r['p50']:>8.3f} {r['p95']:>6.3f} {r['max']:>7.3f} {s['s_per_view_median']:>7.2f}")
        print(f"  time per view: median {s['s_per_view_median'] * 1000:.0f} ms wall clock ({s['cpu_s_per_view_median'] * 1000:.0f} ms CPU,"
              f" all threads); six-view scan {s['scan_s_median']:.2f} s; by stage (median ms): "
              + ", ".join(f"{k} {v * 1000:.0f}" for k, v in s["stage_s_median"].items()))
        if s["views_accepted_but_wrong"]:
            print(f"  {s['views_accepted_but_wrong']} aligned views were more than 1 cm off")
    return 0


if __name__ == "__main__":
    sys.exit(main())
