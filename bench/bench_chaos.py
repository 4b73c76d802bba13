"""The chaos suite and the coordinator's figures under a lossy, duplicating, reordering network.

Prints:
- the chaos suite's counts (m3lab.sim.chaos: --runs seeded runs, loss and duplication 0-50 %,
  jitter to 10 s, missed placements with error correction, both methods, cube:3-8, the testbed
  and example11, 2-7 robots; every agent's invariants checked after every event): hangs,
  invariant breaks, support and order violations, runs where a tile does not stand exactly once;
- Ex. 3 (cube:5, 7 robots, the default method, 1 s jitter) against the loss rate: completion time
  and messages, mean [min, max] over --loss-seeds seeds, plotted with --plot DIR;
- makespan / lower bound of the default method on Ex. 3-6 with 30 % loss and 1 s jitter, mean
  [min, max] over seeds 0-9 (bar <= 1.10).

    .venv/bin/python bench/bench_chaos.py [--runs 1000] [--workers N] [--ray ADDRESS] [--plot DIR] [--json]
"""

from __future__ import annotations

import argparse
import json
import statistics
import sys
import time

from m3lab.cli.paths import prepare_output
from m3lab.sim.chaos import ChaosSpec, chaos_specs, passed, run_suite, tally

LOSS_LEVELS = (0.0, 0.1, 0.2, 0.3, 0.4, 0.5)
CASES = (("Ex. 3", "cube:5"), ("Ex. 4", "cube:6"), ("Ex. 5", "cube:7"), ("Ex. 6", "cube:8"))
RATIO_BAR = 1.10


def spread(values: list[float]) -> dict[str, float]:
    return {"mean": statistics.fmean(values), "min": min(values), "max": max(values)}


def fmt(s: dict[str, float], digits: int = 3) -> str:
    return f"{s['mean']:.{digits}f} [{s['min']:.{digits}f}, {s['max']:.{digits}f}]"


def loss_sweep(seeds: list[int], workers, ray) -> list[dict]:
    specs = [ChaosSpec(i, "cube:5", 7, seed, "m3lab", True, loss, 0.0, 1.0)
             for i, (loss, seed) in enumerate((l, s) for l in LOSS_LEVELS for s in seeds)]
    out = run_suite(specs, workers, ray)
    rows = []
    for loss in LOSS_LEVELS:
        runs = [o for o in out if o["spec"]["loss"] == loss and o["outcome"] == "ok"]
        rows.append({"loss": loss, "runs": len(runs), "failed": sum(o["spec"]["loss"] == loss for o in out) - len(runs),
                     "makespan_s": spread([o["makespan"] for o in runs]),
                     "messages_sent": spread([o["messages_sent"] for o in runs]),
                     "retransmissions": spread([o["retransmissions"] for o in runs])})
    return rows


def lossy_cases(seeds: list[int], workers, ray) -> list[dict]:
    specs = [ChaosSpec(i, structure, 7, seed, "m3lab", True, 0.3, 0.0, 1.0)
             for i, ((_, structure), seed) in enumerate((c, s) for c in CASES for s in seeds)]
    out = run_suite(specs, workers, ray)
    rows = []
    for example, structure in CASES:
        runs = [o for o in out if o["spec"]["structure"] == structure]
        ok = [o for o in runs if o["outcome"] == "ok"]
        ratio = spread([o["makespan_over_lb"] for o in ok]) if ok else None
        rows.append({"example": example, "structure": structure, "runs": len(ok), "failed": len(runs) - len(ok),
                     "makespan_over_lb": ratio, "violations": sum(o["violations"] + o["order_violations"] for o in ok),
                     "built_once": all(o["built_once"] for o in ok),
                     "ok": bool(ok) and len(ok) == len(runs) and ratio["mean"] <= RATIO_BAR})
    return rows


def plot(rows: list[dict], directory) -> list[str]:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    written = []
    for key, label, name in (("makespan_s", "completion time (makespan), s", "completion_vs_loss.png"),
                             ("messages_sent", "messages sent (types 1-6, 8-10)", "messages_vs_loss.png")):
        fig, ax = plt.subplots(figsize=(5, 3.5))
        x = [100 * r["loss"] for r in rows]
        mean = [r[key]["mean"] for r in rows]
        lo = [r[key]["mean"] - r[key]["min"] for r in rows]
        hi = [r[key]["max"] - r[key]["mean"] for r in rows]
        ax.errorbar(x, mean, yerr=[lo, hi], marker="o", capsize=3)
        ax.set_xlabel("message loss, % of transmissions (acks too)")
        ax.set_ylabel(label)
        ax.set_title("Ex. 3 (cube:5, 7 robots), m3lab, 1 s jitter")
        ax.grid(alpha=0.3)
        fig.tight_layout()
        path = directory / name
        fig.savefig(path, dpi=120)
        plt.close(fig)
        written.append(str(path))
    return written


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--runs", type=int, default=1000, help="chaos runs (default 1000)")
    ap.add_argument("--seed", type=int, default=0, help="the suite's seed (default 0)")
    ap.add_argument("--loss-seeds", type=int, default=10, help="seeds per loss level (default 10)")
    ap.add_argument("--workers", type=int, default=None, help="worker processes (default: one per CPU)")
    ap.add_argument("--ray", default=None, metavar="ADDRESS", help="run on a Ray cluster ('local' starts one)")
    ap.add_argument("--plot", default=None, metavar="DIR", help="write the loss plots here")
    ap.add_argument("--overwrite", action="store_true", help="let --plot replace existing PNGs")
    ap.add_argument("--skip-suite", action="store_true", help="only the loss figures")
    ap.add_argument("--json", action="store_true")
    args = ap.parse_args()
    plot_dir = prepare_output(args.plot, overwrite=args.overwrite, flag="--plot", directory=True) if args.plot else None

    t0 = time.perf_counter()
    counts = None
    if not args.skip_suite:
        counts = tally(run_suite(chaos_specs(args.runs, args.seed), args.workers, args.ray))
    suite_s = time.perf_counter() - t0
    sweep = loss_sweep(list(range(args.loss_seeds)), args.workers, args.ray)
    cases = lossy_cases(list(range(10)), args.workers, args.ray)
    plots = plot(sweep, plot_dir) if plot_dir else []
    if args.json:
        json.dump({"suite": counts, "suite_wall_s": suite_s, "loss_sweep": sweep, "lossy_cases": cases,
                   "plots": plots}, sys.stdout, indent=2)
        print()
        return 0
    if counts is not None:
        print(f"chaos suite: {counts['runs']} runs (seed {args.seed}), {suite_s:.0f} s wall")
        for key in ("completed", "hangs", "invariant_breaks", "crashes", "violations", "order_violations",
                    "not_built_once", "robots_gave_up_ending"):
            print(f"  {key.replace('_', ' ')}: {counts[key]}")
        print(f"  longest time from the last tile standing to the last robot stopping: "
              f"{counts['end_after_last_tile_max_s']:.1f} s")
        print(f"  bar (0 hangs, 0 violations of either kind, every tile once): {'ok' if passed(counts) else 'FAIL'}")
        for f in counts["failed_runs"][:20]:
            print(f"  FAILED #{f[0]}: {f[1]}: {f[2]}")
        print()
    print(f"Ex. 3 (cube:5, 7 robots), m3lab, 1 s jitter, against the loss rate; mean [min, max] over {args.loss_seeds} seeds")
    print(f"  {'loss':>5}  {'runs':>4}  {'completion (s)':<28} {'messages sent':<28} retransmissions")
    for r in sweep:
        print(f"  {r['loss']:>5.0%}  {r['runs']:>4}  {fmt(r['makespan_s'], 1):<28} {fmt(r['messages_sent'], 0):<28} "
              f"{fmt(r['retransmissions'], 0)}")
    print()
    print(f"makespan / lower bound, m3lab, 30 % loss, 1 s jitter, seeds 0-9 (bar: mean <= {RATIO_BAR})")
    for r in cases:
        ratio = fmt(r["makespan_over_lb"]) if r["makespan_over_lb"] else "-"
        print(f"  {r['example']} ({r['structure']}): {ratio}, {r['failed']} failed, {r['violations']} violations, "
              f"every tile once: {'yes' if r['built_once'] else 'NO'}: {'ok' if r['ok'] else 'FAIL'}")
    for p in plots:
        print(f"wrote {p}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
