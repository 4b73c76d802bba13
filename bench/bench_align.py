"""Benchmark of the LRF alignment and the cache pickup on the simulated robot: final error
against the truth pose and time to align, from several starts, with and without range noise;
then, aligned at the arm's reach, whether the tile was taken and lifted, and where.

The real Create and URG drivers run against `m3lab.mocks.fake_robot` (a Create whose URG
rides on its wheels); only this script reads the simulator's truth.

    .venv/bin/python bench/bench_align.py [--json]
"""

from __future__ import annotations

import argparse
import json
import math
import statistics
import sys

from m3lab.behaviours.align import AlignSettings
from m3lab.behaviours.pickup import PICKUP_DISTANCE_M
from m3lab.behaviours.runner import run_alignment, run_pickup
from m3lab.drivers.crustcrawler.arm import Arm
from m3lab.drivers.create_oi.device import Create
from m3lab.drivers.urg_lrf.device import Urg
from m3lab.mocks.fake_robot import DEFAULT_LASER_MOUNT, FakeRobot

CACHE_FACE_X = 1.35  # default scene: the parts cache's front face
TARGET_M = 0.30
STARTS = [(0.3, 0.75, 0.15), (0.1, 0.85, -0.3), (0.5, 0.9, -0.1), (0.2, 0.7, 0.25), (0.4, 0.8, 0.0)]


def one(start, noise_mm: float, target_m: float = TARGET_M, pickup: bool = False) -> dict:
    with FakeRobot.build(start=start, noise_mm=noise_mm) as robot:
        with Create(robot.paths["create"]) as create, Urg(robot.paths["urg"], sync_clock=False) as urg:
            create.safe()
            outcome = run_alignment(create, urg, AlignSettings(target_m=target_m))
        x, _, yaw = robot.pose
        picked = None
        if pickup and outcome.aligned:
            with Arm(robot.paths["arm"]) as arm:
                picked = run_pickup(arm, outcome.face, DEFAULT_LASER_MOUNT)
        tile = robot.arm.tiles[0]
    laser_x = x + DEFAULT_LASER_MOUNT[0] * math.cos(yaw)
    result = {"start": start, "noise_mm": noise_mm, "aligned": outcome.aligned, "elapsed_s": outcome.elapsed_s,
              "distance_error_m": CACHE_FACE_X - laser_x - target_m, "yaw_error_rad": yaw, "scans": outcome.scans}
    if pickup:
        result.update(holding=bool(picked and picked.holding), tile_held=tile.held,
                      tile_z_m=float(tile.position[2]), pickup_s=picked.elapsed_s if picked else None,
                      reason=picked.reason if picked else outcome.reason)
    return result


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--json", action="store_true")
    args = ap.parse_args()
    runs = []
    for noise in (0.0, 10.0):
        for start in STARTS:
            runs.append(one(start, noise))
            if not args.json:
                r = runs[-1]
                print(f"noise {noise:4.0f} mm, start {start}: {'aligned' if r['aligned'] else 'FAILED'} in "
                      f"{r['elapsed_s']:.1f} s, distance error {r['distance_error_m'] * 1000:+.1f} mm, "
                      f"yaw error {r['yaw_error_rad']:+.4f} rad", file=sys.stderr, flush=True)
    summary = {}
    for noise in (0.0, 10.0):
        mine = [r for r in runs if r["noise_mm"] == noise]
        summary[f"noise_{noise:g}_mm"] = {
            "aligned": f"{sum(r['aligned'] for r in mine)}/{len(mine)}",
            "median_elapsed_s": statistics.median(r["elapsed_s"] for r in mine),
            "max_abs_distance_error_mm": max(abs(r["distance_error_m"]) for r in mine) * 1000,
            "max_abs_yaw_error_rad": max(abs(r["yaw_error_rad"]) for r in mine)}
    picks = []
    for noise in (0.0, 10.0):
        for start in STARTS:
            picks.append(one(start, noise, PICKUP_DISTANCE_M, pickup=True))
            if not args.json:
                r = picks[-1]
                print(f"pickup, noise {noise:4.0f} mm, start {start}: {'holding' if r['holding'] else 'FAILED'}"
                      f" (truth: {'held' if r['tile_held'] else 'not held'}, tile at z {r['tile_z_m']:.3f} m) {r['reason']}",
                      file=sys.stderr, flush=True)
    for noise in (0.0, 10.0):
        mine = [r for r in picks if r["noise_mm"] == noise]
        summary[f"pickup_noise_{noise:g}_mm"] = {
            "holding": f"{sum(r['holding'] for r in mine)}/{len(mine)}",
            "truth_held_and_lifted": f"{sum(r['tile_held'] and r['tile_z_m'] > 0.14 for r in mine)}/{len(mine)}",
            "median_pickup_s": statistics.median(r["pickup_s"] for r in mine if r["pickup_s"] is not None)}
    if args.json:
        json.dump({"runs": runs, "pickups": picks, "summary": summary}, sys.stdout, indent=2)
        print()
    else:
        print("LRF alignment on the simulated robot (truth pose), target 0.30 m, tolerance 5 mm / 0.02 rad:")
        for key, s in summary.items():
            if key.startswith("pickup"):
                continue
            print(f"  {key}: aligned {s['aligned']}, median {s['median_elapsed_s']:.1f} s, "
                  f"|distance error| <= {s['max_abs_distance_error_mm']:.1f} mm, |yaw error| <= {s['max_abs_yaw_error_rad']:.4f} rad")
        print(f"cache pickup after aligning at {PICKUP_DISTANCE_M} m (the tile 4 cm behind the face, grasp reach 15 mm):")
        for key, s in summary.items():
            if key.startswith("pickup"):
                print(f"  {key}: behaviour says holding {s['holding']}, truth held and lifted {s['truth_held_and_lifted']}, "
                      f"median {s['median_pickup_s']:.1f} s of arm motion")
    return 0


if __name__ == "__main__":
    sys.exit(main())
