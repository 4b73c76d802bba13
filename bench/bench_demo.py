"""Issue 16's figures: `m3lab demo` with its defaults, run as a user runs it, N times.

    python bench/bench_demo.py [--runs N] [--first-seed S] [--out DIR] [--json] [-- DEMO ARGS...]

Each run is `m3lab demo --json --out DIR/run-K --seed K` (its own processes: the simulated lab,
the localizer, three `m3lab robot`, `m3lab run`), then from what it wrote:
- wall time (median), tiles standing at the end by the World's truth, violations (mean, min, max);
- tiles taken away, found missing by the scanning robot, given out again and rebuilt;
- placement error by the truth (median, max of the releases that stood at their planned place);
- the arm's failures, from the recording's behaviour transitions: places failed (out of the arm's reach:
  the robot backs to the approach and aligns again, twice at most), pickups failed (came up empty);
- localization error by the truth (p50, p95 of the localizer's poses against the picture each
  came from: `m3lab fake lab --truth`);
- the discrete-event simulator given the run's measured times (m3lab.runtime.demo_sim: each tile's
  work, its time at the structure's face, each scan's): the same allocation? the completion's
  difference (`python bench/bench_demo_sim.py RUN_LOG` for one log, tile by tile).
The machine's load (1-minute average) is printed with each run. A run that did not complete is
shown with its robots' states and the end of `m3lab run`'s output: the figures are never guessed.
"""

from __future__ import annotations

import argparse
import json
import os
import statistics
import subprocess
import sys
import time
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))

from m3lab.runtime.demo_sim import comparison_summary, describe  # noqa: E402
from m3lab.runtime.simlab import CLI  # noqa: E402


def one_run(folder: Path, seed: int, extra: list[str]) -> dict:
    load = os.getloadavg()[0]
    t0 = time.monotonic()
    done = subprocess.run([*CLI, "demo", "--json", "--out", str(folder), "--overwrite", "--seed", str(seed), *extra],
                          capture_output=True, text=True)
    (folder / "demo.err").write_text(done.stderr)
    out = {"seed": seed, "load_1min": load, "exit": done.returncode, "bench_wall_s": time.monotonic() - t0}
    lines = [x for x in done.stdout.splitlines() if x.startswith("{")]
    if lines:
        out.update(json.loads(lines[-1]))
    else:
        out["problem"] = done.stderr.strip().splitlines()[-3:]
    log = folder / "run.jsonl"
    if "simulator" not in out and log.exists():  # a demo that ended without its line: its log still compares
        out["simulator"] = comparison_summary(log, seed)
    out["arm_failures"] = arm_failures(folder / "run.mcap")
    return out


def arm_failures(recording: Path) -> dict[str, int] | None:
    """How often a Placement or a CachePickup machine failed in a run's MCAP recording (None
    without one), read up to a tear: a run stopped by its timeout leaves a recording with no summary."""
    from m3lab.viz.recording import RecordingMessages

    if not recording.exists():
        return None
    counts = {"Placement": 0, "CachePickup": 0}
    for topic, data in RecordingMessages(recording):
        if topic.endswith("/behaviour"):
            t = json.loads(data)
            if t["machine"] in counts and t["event"] == "fail":
                counts[t["machine"]] += 1
    return counts


def spread(values: list[float]) -> str:
    if not values:
        return "-"
    return f"mean {statistics.mean(values):.2f} (min {min(values):g}, max {max(values):g})"


def mm(v: float | None) -> str:
    return "-" if v is None else f"{1000 * v:.1f} mm"


def main() -> int:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--runs", type=int, default=1)
    p.add_argument("--first-seed", type=int, default=0, help="seeds FIRST .. FIRST+RUNS-1 (default 0)")
    p.add_argument("--out", type=Path, default=Path("bench-demo-out"))
    p.add_argument("--json", action="store_true")
    p.add_argument("demo_args", nargs="*", help="more `m3lab demo` flags (after --)")
    args = p.parse_args()
    runs = [one_run(args.out / f"run-{k}", k, args.demo_args)
            for k in range(args.first_seed, args.first_seed + args.runs)]
    if args.json:
        print(json.dumps(runs))
        return 0
    for r in runs:
        sim = r.get("simulator", {})
        print(f"seed {r['seed']} (load {r['load_1min']:.1f}): exit {r['exit']}, completed {r.get('completed')}, "
              f"placed {r.get('placed')}/{r.get('structure_size')}, violations {r.get('violations')}, "
              f"taken away {r.get('taken_away')}, found {r.get('missing_detected')}, re-awarded {r.get('tiles_reawarded')}, "
              f"wall {r.get('wall_s', r['bench_wall_s']):.0f} s")
        print(f"  placement error median {mm(r.get('placement_error_median_m'))}, max {mm(r.get('placement_error_max_m'))}; "
              f"localization p50 {mm(r.get('localization_error_p50_m'))}, p95 {mm(r.get('localization_error_p95_m'))} "
              f"({r.get('localization_samples')} poses); near misses {r.get('near_misses')}, collisions {r.get('collisions')}")
        failed = r["arm_failures"]
        print("  arm: no recording" if failed is None else
              f"  arm: {failed['Placement']} places failed, {failed['CachePickup']} pickups failed")
        print("  " + describe(sim))
        if "problem" in r:
            print("  problem:", " | ".join(r["problem"]))
    done = [r for r in runs if r.get("completed")]
    print(f"\n{len(done)} of {len(runs)} runs completed; wall time median "
          f"{statistics.median([r['wall_s'] for r in done]):.0f} s" if done else f"\n0 of {len(runs)} runs completed")
    print("placed:", spread([r["placed"] for r in runs if r.get("placed") is not None]))
    print("places failed:", spread([r["arm_failures"]["Placement"] for r in runs if r["arm_failures"] is not None]))
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
