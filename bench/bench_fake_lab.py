"""What `--speedup` the real behaviours tolerate on the simulated lab (`m3lab fake lab`).

For each K, a FakeLab of examples/lab.yaml runs in this process with its devices' physics K
times faster than real time, and a real `m3lab behave cycle` (its own process, the real
drivers) fetches a tile for m3-2 from the first cache and lays it on the structure's base.
Judged by the World's truth: the cycle's word, the released tile standing, where it stands
against the behaviour's place (4 cm behind the base's face, in its middle), and the wall time.

    .venv/bin/python bench/bench_fake_lab.py [--speedups 1,2,4,8] [--runs 2] [--json]

`--speedups` lists K (servos and wheels alike) or SERVOS:WHEELS pairs (`8:1.5`).
"""

from __future__ import annotations

import argparse
import json
import math
import os
import statistics
import subprocess
import sys
import tempfile
import time
from pathlib import Path

from m3lab.labconfig import load_lab_config
from m3lab.mocks.fake_lab import FakeLab

LAB = Path(__file__).resolve().parent.parent / "examples" / "lab.yaml"
ROBOT, START = "m3-2", "0.3,0.8,0"
STRUCTURE_APPROACH = "0.9,1.0,0"
PLACE = (1.5 - 0.085 + 0.04, 1.0)   # the base's face at x 1.415 m, 4 cm behind it, in its middle


def one_cycle(speedup: float, wheel_speedup: float) -> dict:
    with tempfile.TemporaryDirectory() as tmp:
        lab = load_lab_config(LAB)
        with FakeLab(lab, tmp, speedup=speedup, wheel_speedup=wheel_speedup, sensors=False) as sim:
            path = sim.write(Path(tmp) / "sim.yaml")
            t0 = time.monotonic()
            proc = subprocess.run([sys.executable, "-m", "m3lab.cli.main", "behave", "cycle", "--lab", str(path),
                                   "--robot", ROBOT, "--start", START, "--structure-approach", STRUCTURE_APPROACH,
                                   "--json"], capture_output=True, text=True, timeout=600, env=os.environ.copy())
            wall = time.monotonic() - t0
            releases = [r for r in sim.world.releases if r.robot_id == ROBOT]
            laid = [t for t in sim.world.snapshot().tiles if t.state in ("standing", "floor") and t.id is None]
    outcome = json.loads(proc.stdout) if proc.returncode == 0 and proc.stdout.strip() else {}
    done = outcome.get("done", False)
    tile = laid[0] if laid else None
    return {"speedup": speedup, "wheel_speedup": wheel_speedup, "done": done, "wall_s": wall,
            "reason": "" if done else (proc.stderr.strip().splitlines() or [""])[-1],
            "tile_state": tile.state if tile else None, "released": len(releases),
            "place_error_m": math.hypot(tile.centre[0] - PLACE[0], tile.centre[1] - PLACE[1]) if tile else None,
            "steps": {s["step"]: round(s["elapsed_s"], 2) for s in outcome.get("steps", [])}}


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--speedups", default="1,2,4,8")
    parser.add_argument("--runs", type=int, default=2)
    parser.add_argument("--json", action="store_true")
    args = parser.parse_args()
    pairs = [tuple(float(v) for v in (k.split(":") if ":" in k else (k, k))) for k in args.speedups.split(",")]
    results = [one_cycle(*pair) for pair in pairs for _ in range(args.runs)]
    if args.json:
        print(json.dumps(results))
        return 0
    print(f"load: {os.getloadavg()[0]:.1f} (1 min)")
    print(f"{'servos:wheels':>13} {'done':>6} {'standing':>9} {'cycle s (median of done)':>25} {'place error mm (max)':>21}")
    for k in dict.fromkeys((r["speedup"], r["wheel_speedup"]) for r in results):
        rs = [r for r in results if (r["speedup"], r["wheel_speedup"]) == k]
        errors = [r["place_error_m"] for r in rs if r["place_error_m"] is not None]
        print(f"{f'{k[0]:g}:{k[1]:g}':>13} {sum(r['done'] for r in rs):>3}/{len(rs):<2} {sum(r['tile_state'] == 'standing' for r in rs):>6}/{len(rs):<2}"
              f" {statistics.median([r['wall_s'] for r in rs if r['done']] or [float('nan')]):>25.1f}"
              f" {max(errors) * 1000 if errors else float('nan'):>21.1f}")
        for r in rs:
            if not r["done"]:
                print(f"      failed: {r['reason']}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
