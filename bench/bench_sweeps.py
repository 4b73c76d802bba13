"""Benchmark of the sweep engines: the wide wait-after sweep of bench_sim on 1 and 2 worker processes, and on Ray.

The work is the runs of `bench_sim.py --wide-seeds N` (m3lab's method on Table 5's Ex. 3-6 and
Table 6's Ex. 7-10, seeds 0..N-1, one map_runs call: `bench_sim.wide_runs`), timed in this
process; the pool's start-up (spawning workers, or starting Ray on its first sweep) is inside
the wall time, the serial summary after the runs (the floors) is not. Prints, per engine, the
wall time of each repeat and their median, the ratio to one worker, the machine's load average
before and after, and checks that every engine gives the same figures.

    .venv/bin/python bench/bench_sweeps.py [--seeds 300] [--repeats 3] [--no-ray] [--json]
"""

from __future__ import annotations

import argparse
import json
import os
import statistics
import sys
import time
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parent))

from bench_sim import WIDE_CASES, wide_runs  # noqa: E402  (the bench's own sweep, not a copy of it)

from m3lab.cli.output import print_table
from m3lab.errors import M3labError  # noqa: E402

ENGINES = {  # name -> map_runs options
    "1 worker (in-process)": {"workers": 1},
    "2 worker processes": {"workers": 2},
    "local Ray, 2 CPUs": {"workers": 2, "ray_address": "local"},
}


def load() -> float:
    return os.getloadavg()[0]


def time_engine(seeds: int, sweep: dict, repeats: int) -> dict:
    walls: list[float] = []
    loads: list[tuple[float, float]] = []
    figures = None
    for _ in range(repeats):
        before = load()
        t0 = time.perf_counter()
        results = wide_runs(seeds, sweep)
        walls.append(time.perf_counter() - t0)
        rows = [{k: v for k, v in r.runs["m3lab"][i].items() if k != "sim_wall_s"}  # all but the timing
                for r in results for i in range(len(r.runs["m3lab"]))] + [r.failures for r in results]
        loads.append((before, load()))
        figures = figures or rows
        if rows != figures:
            raise SystemExit(f"bench_sweeps: {sweep} gave different figures between repeats")
        print(f"{sweep}: {walls[-1]:.1f} s (load {before:.1f} -> {loads[-1][1]:.1f})", file=sys.stderr)
    return {"walls_s": walls, "median_s": statistics.median(walls), "loads": loads, "figures": figures}


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--seeds", type=int, default=300, help="seeds per case, as bench_sim --wide-seeds (default 300)")
    ap.add_argument("--repeats", type=int, default=3, help="timed runs per engine, median (default 3)")
    ap.add_argument("--no-ray", action="store_true", help="leave out the local Ray instance")
    ap.add_argument("--json", action="store_true", help="print the figures as JSON on stdout")
    args = ap.parse_args()
    engines = {k: v for k, v in ENGINES.items() if not (args.no_ray and "ray_address" in v)}

    results = {name: time_engine(args.seeds, sweep, args.repeats) for name, sweep in engines.items()}
    reference = next(iter(results.values()))
    same = all(r["figures"] == reference["figures"] for r in results.values())
    one = results["1 worker (in-process)"]["median_s"]
    cases = sum(len(only) for _, only in WIDE_CASES)
    runs = args.seeds * cases
    if args.json:
        json.dump({"seeds": args.seeds, "runs": runs, "repeats": args.repeats, "cpus": os.cpu_count(),
                   "same_figures": same,
                   "engines": {k: {**{f: v for f, v in r.items() if f != "figures"}, "speedup": one / r["median_s"]}
                               for k, r in results.items()}}, sys.stdout, indent=2)
        print()
        return 0 if same else 1
    print(f"the wide wait-after sweep of bench_sim (--wide-seeds {args.seeds}): {runs} runs of m3lab's method "
          f"on {cases} cases; wall time of one map_runs call, start-up included, median of {args.repeats}; "
          f"{os.cpu_count()} CPUs")
    print_table(["engine", "median s", "repeats s", "1 worker / this", "load (1 min) before -> after"],
                [[name, f"{r['median_s']:.1f}", ", ".join(f"{w:.1f}" for w in r["walls_s"]),
                  f"{one / r['median_s']:.2f}", ", ".join(f"{a:.1f} -> {b:.1f}" for a, b in r["loads"])]
                 for name, r in results.items()])
    print(f"figures identical on every engine: {'yes' if same else 'NO'}")
    return 0 if same else 1


if __name__ == "__main__":
    try:
        sys.exit(main())
    except M3labError as exc:  # a missing extra, a bad --workers or --ray: one line, as the CLI says it
        print(f"bench_sweeps: error: {exc}", file=sys.stderr)
        sys.exit(2)
