"""How far to the side of its approach a robot ends a structure alignment (docs/demo.md row 31).

On the simulated lab of examples/demo-lab.yaml, m3-2 starts at the testbed face's approach
(0.9 m before the base's face, turned `--yaw-deg`), with some of the testbed's tiles standing at
their planned places (put there by hand), and a real `m3lab behave align` (its own process, the
real drivers) squares up and drives to the placing distance. Judged by the World's truth: how far
the robot ends to the side of where it started, and its yaw against the face. The alignment
cannot move sideways: whatever it drifts, the arm must reach.

    .venv/bin/python bench/bench_align_face.py [--wheel-speedup 4] [--runs 3] [--json]
"""

from __future__ import annotations

import argparse
import dataclasses
import json
import math
import statistics
import subprocess
import sys
import tempfile
import time
from pathlib import Path

from m3lab.labconfig import load_lab_config
from m3lab.mocks.fake_lab import FakeLab
from m3lab.world.lab import world_from_lab
from m3lab.world.poses import wrap

LAB = Path(__file__).resolve().parent.parent / "examples" / "demo-lab.yaml"
ROBOT = "m3-2"
APPROACH = (0.315, 1.0)        # the testbed's base's middle, 1.1 m before it, on the demo lab (structure at 1.5, 1.0):
#                                where the figures of docs/demo.md row 31 were taken (the station is 4.5 cm left)
PLACE_ALIGN_M = 0.06           # the laser's distance to the face for the testbed's placements
#: the tiles standing beside the base's face: none, each that pulled the old fit, and together
SETS = {"bare base": (), "tile 7 (trapezoid, -y)": (7,), "tile 6 (trapezoid, +y)": (6,),
        "tile 9 (square, 4 cm behind)": (9,), "tiles 5, 6, 7, 9": (5, 6, 7, 9), "level 0 and 1": (3, 4, 5, 6, 7, 9)}


def one(standing: tuple[int, ...], wheel_speedup: float, yaw_deg: float) -> dict:
    with tempfile.TemporaryDirectory() as tmp:
        lab = load_lab_config(LAB)
        start = (*APPROACH, math.radians(yaw_deg))
        lab = dataclasses.replace(lab, robots=tuple(dataclasses.replace(r, start_pose=start) if r.id == ROBOT else r
                                                    for r in lab.robots))
        world = world_from_lab(lab)
        for tile in standing:
            planned = world.planned(tile)
            world.add_tile(planned.type.name, planned.position, wrap(planned.yaw), state="standing", tile_id=tile)
        with FakeLab(lab, tmp, speedup=8, wheel_speedup=wheel_speedup, sensors=False, world=world) as sim:
            path = sim.write(Path(tmp) / "sim.yaml")
            t0 = time.monotonic()
            proc = subprocess.run([sys.executable, "-m", "m3lab.cli.main", "behave", "align", "--lab", str(path),
                                   "--robot", ROBOT, "--target-m", str(PLACE_ALIGN_M), "--json"],
                                  capture_output=True, text=True, timeout=300)
            wall = time.monotonic() - t0
            x, y, yaw = sim.world.robot_pose(ROBOT)
    outcome = json.loads(proc.stdout) if proc.returncode in (0, 1) and proc.stdout.strip() else {}
    return {"aligned": bool(outcome.get("aligned")), "sideways_m": y - APPROACH[1], "yaw_rad": wrap(yaw),
            "wall_s": wall, "reason": "" if outcome.get("aligned") else (proc.stderr.strip().splitlines() or [""])[-1]}


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--wheel-speedup", type=float, default=4.0, help="the robots' dilated time, as m3lab demo's")
    parser.add_argument("--runs", type=int, default=3, help="runs per set, each from another starting yaw")
    parser.add_argument("--json", action="store_true")
    args = parser.parse_args()
    yaws = [0.8, -1.5, 2.5][: args.runs] + [0.0] * max(0, args.runs - 3)
    rows = []
    for name, standing in SETS.items():
        runs = [one(standing, args.wheel_speedup, yaw) for yaw in yaws]
        side = [abs(r["sideways_m"]) for r in runs]
        rows.append({"tiles standing": name, "aligned": sum(r["aligned"] for r in runs), "runs": len(runs),
                     "sideways_median_m": statistics.median(side), "sideways_max_m": max(side),
                     "yaw_max_rad": max(abs(r["yaw_rad"]) for r in runs),
                     "wall_median_s": statistics.median(r["wall_s"] for r in runs),
                     "reasons": sorted({r["reason"] for r in runs if r["reason"]})})
        if not args.json:
            r = rows[-1]
            print(f"{name:30s} aligned {r['aligned']}/{r['runs']}  sideways median {r['sideways_median_m'] * 100:.1f} cm"
                  f" max {r['sideways_max_m'] * 100:.1f} cm  yaw max {math.degrees(r['yaw_max_rad']):.2f} deg"
                  f"  wall {r['wall_median_s']:.1f} s {'; '.join(r['reasons'])}", flush=True)
    if args.json:
        print(json.dumps({"wheel_speedup": args.wheel_speedup, "rows": rows}))
    return 0


if __name__ == "__main__":
    sys.exit(main())
