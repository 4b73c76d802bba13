"""Benchmark of the behaviours on the simulated robot: the LRF alignment (final error against
the truth pose, time), the cache pickup (taken and lifted, by the behaviour's word and by the
truth), and whole fetch-and-place cycles (where the tile really ends up against its place),
from several starts, with and without range noise.

The real Create and URG drivers run against `m3lab.mocks.fake_robot` (a Create whose URG
rides on its wheels); only this script reads the simulator's truth.

    .venv/bin/python bench/bench_behaviours.py [--json]     # about 8 minutes
"""

from __future__ import annotations

import argparse
import json
import math
import statistics
import sys

import numpy as np

from m3lab.behaviours.align import AlignSettings
from m3lab.behaviours.cycle import Layout
from m3lab.behaviours.pickup import PICKUP_DISTANCE_M
from m3lab.behaviours.runner import run_alignment, run_fetch_and_place, run_pickup
from m3lab.drivers.create_oi.device import Create
from m3lab.drivers.crustcrawler.arm import Arm
from m3lab.drivers.urg_lrf.device import Urg
from m3lab.mocks.fake_robot import DEFAULT_LASER_MOUNT, FakeRobot

CACHE_FACE_X = 1.35  # default scene: the parts cache's front face
TARGET_M = 0.30
STARTS = [(0.3, 0.75, 0.15), (0.1, 0.85, -0.3), (0.5, 0.9, -0.1), (0.2, 0.7, 0.25), (0.4, 0.8, 0.0)]
CYCLE_STARTS = [(0.3, 0.6, 0.2), (0.1, 1.0, -0.4), (0.5, 0.3, 0.5)]
PLACE = np.array([1.94, 0.0, 0.05])  # 4 cm behind the middle of the base's face, 5 cm up (the default scene)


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


def cycle(start, noise_mm: float) -> dict:
    with FakeRobot.build(start=start, noise_mm=noise_mm) as robot:
        with Create(robot.paths["create"]) as create, Urg(robot.paths["urg"], sync_clock=False) as urg, \
                Arm(robot.paths["arm"]) as arm:
            create.safe()
            outcome = run_fetch_and_place(create, urg, arm, Layout.default_scene(), start, DEFAULT_LASER_MOUNT)
        tile = robot.arm.tiles[0]
    return {"start": start, "noise_mm": noise_mm, "done": outcome.done, "reason": outcome.reason,
            "elapsed_s": outcome.elapsed_s, "steps": outcome.steps, "tile_m": [float(v) for v in tile.position],
            "placement_error_m": float(np.linalg.norm(tile.position - PLACE))}


NOISES_MM = (0.0, 10.0)


def sweep(starts, run, describe, quiet: bool) -> list[dict]:
    """`run(start, noise)` for every start at every noise level, each described on stderr."""
    runs = []
    for noise in NOISES_MM:
        for start in starts:
            runs.append(run(start, noise))
            if not quiet:
                print(f"noise {noise:4.0f} mm, start {start}: {describe(runs[-1])}", file=sys.stderr, flush=True)
    return runs


def by_noise(runs: list[dict], summarize) -> dict[str, dict]:
    return {f"noise_{noise:g}_mm": summarize([r for r in runs if r["noise_mm"] == noise]) for noise in NOISES_MM}


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--json", action="store_true")
    args = ap.parse_args()
    aligns = sweep(STARTS, one, lambda r: f"aligned {r['aligned']} in {r['elapsed_s']:.1f} s, distance error "
                   f"{r['distance_error_m'] * 1000:+.1f} mm, yaw error {r['yaw_error_rad']:+.4f} rad", args.json)
    picks = sweep(STARTS, lambda start, noise: one(start, noise, PICKUP_DISTANCE_M, pickup=True),
                  lambda r: f"pickup: holding {r['holding']} (truth: held {r['tile_held']}, tile at z "
                  f"{r['tile_z_m']:.3f} m) {r['reason']}", args.json)
    cycles = sweep(CYCLE_STARTS, cycle, lambda r: f"cycle: done {r['done']} in {r['elapsed_s']:.1f} s, tile "
                   f"{r['placement_error_m'] * 1000:.1f} mm from its place {r['reason']}", args.json)
    summary = {
        "alignment": by_noise(aligns, lambda mine: {
            "aligned": f"{sum(r['aligned'] for r in mine)}/{len(mine)}",
            "median_elapsed_s": statistics.median(r["elapsed_s"] for r in mine),
            "max_abs_distance_error_mm": max(abs(r["distance_error_m"]) for r in mine) * 1000,
            "max_abs_yaw_error_rad": max(abs(r["yaw_error_rad"]) for r in mine)}),
        "pickup": by_noise(picks, lambda mine: {
            "holding": f"{sum(r['holding'] for r in mine)}/{len(mine)}",
            "truth_held_and_lifted": f"{sum(r['tile_held'] and r['tile_z_m'] > 0.14 for r in mine)}/{len(mine)}",
            "median_pickup_s": statistics.median(r["pickup_s"] for r in mine if r["pickup_s"] is not None)}),
        "cycle": by_noise(cycles, lambda mine: {
            "done": f"{sum(r['done'] for r in mine)}/{len(mine)}",
            "median_s": statistics.median(r["elapsed_s"] for r in mine),
            "max_placement_error_mm": max(r["placement_error_m"] for r in mine) * 1000}),
    }
    if args.json:
        json.dump({"alignments": aligns, "pickups": picks, "cycles": cycles, "summary": summary}, sys.stdout, indent=2)
        print()
        return 0
    print("LRF alignment on the simulated robot (truth pose), target 0.30 m, tolerance 5 mm / 0.02 rad:")
    for key, s in summary["alignment"].items():
        print(f"  {key}: aligned {s['aligned']}, median {s['median_elapsed_s']:.1f} s, |distance error| <= "
              f"{s['max_abs_distance_error_mm']:.1f} mm, |yaw error| <= {s['max_abs_yaw_error_rad']:.4f} rad")
    print(f"cache pickup after aligning at {PICKUP_DISTANCE_M} m (the tile 4 cm behind the face, grasp reach 15 mm):")
    for key, s in summary["pickup"].items():
        print(f"  {key}: behaviour says holding {s['holding']}, truth held and lifted {s['truth_held_and_lifted']}, "
              f"median {s['median_pickup_s']:.1f} s of arm motion")
    print("fetch and place (to the cache, align, pick, back out, to the structure, align, place), "
          "truth: the tile's distance from its place:")
    for key, s in summary["cycle"].items():
        print(f"  {key}: done {s['done']}, median {s['median_s']:.1f} s, placement error <= "
              f"{s['max_placement_error_mm']:.1f} mm")
    return 0


if __name__ == "__main__":
    sys.exit(main())
