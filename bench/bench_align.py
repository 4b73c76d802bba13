"""Benchmark of the LRF alignment on the simulated robot: final error against the truth pose,
and time to align, from several starts, with and without range noise.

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
from m3lab.behaviours.runner import run_alignment
from m3lab.drivers.create_oi.device import Create
from m3lab.drivers.urg_lrf.device import Urg
from m3lab.mocks.fake_robot import DEFAULT_LASER_MOUNT, FakeRobot

CACHE_FACE_X = 1.35  # default scene: the parts cache's front face
TARGET_M = 0.30
STARTS = [(0.3, 0.75, 0.15), (0.1, 0.85, -0.3), (0.5, 0.9, -0.1), (0.2, 0.7, 0.25), (0.4, 0.8, 0.0)]


def one(start, noise_mm: float) -> dict:
    with FakeRobot.build(start=start, noise_mm=noise_mm) as robot:
        with Create(robot.paths["create"]) as create, Urg(robot.paths["urg"], sync_clock=False) as urg:
            create.safe()
            outcome = run_alignment(create, urg, AlignSettings(target_m=TARGET_M))
        x, _, yaw = robot.pose
    laser_x = x + DEFAULT_LASER_MOUNT[0] * math.cos(yaw)
    return {"start": start, "noise_mm": noise_mm, "aligned": outcome.aligned, "elapsed_s": outcome.elapsed_s,
            "distance_error_m": CACHE_FACE_X - laser_x - TARGET_M, "yaw_error_rad": yaw, "scans": outcome.scans}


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
    if args.json:
        json.dump({"runs": runs, "summary": summary}, sys.stdout, indent=2)
        print()
    else:
        print("LRF alignment on the simulated robot (truth pose), target 0.30 m, tolerance 5 mm / 0.02 rad:")
        for key, s in summary.items():
            print(f"  {key}: aligned {s['aligned']}, median {s['median_elapsed_s']:.1f} s, "
                  f"|distance error| <= {s['max_abs_distance_error_mm']:.1f} mm, |yaw error| <= {s['max_abs_yaw_error_rad']:.4f} rad")
    return 0


if __name__ == "__main__":
    sys.exit(main())
