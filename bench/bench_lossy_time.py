"""Where the time goes under loss and jitter: Ex. 3 (cube:5, 7 robots, the default method).

For each network (loss, jitter) and each retransmission schedule, over seeds 0-9 (and 10-29
with --more-seeds): makespan / lower bound, mean [min, max], and each robot's idle time split by
what it waited for before its next placement (summed over the 7 robots, mean over seeds):
- wait_real: a support of the next tile was still being placed (by the truth);
- notice_lat: its supports all stood, the robot had not heard yet;
- trade_gap / own_gap: nothing it owned was ready: it waited on a trade or split answer (the tile
  came to it from another robot) or on its own tree;
- after: from its last placement to the makespan.

    .venv/bin/python bench/bench_lossy_time.py [--more-seeds]
"""

from __future__ import annotations

import argparse
import statistics
from collections import defaultdict
from dataclasses import replace

from m3lab.coordinator.reliable import RetrySettings
from m3lab.sim.chaos import ChaosSpec, _prepared, config_of
from m3lab.sim.run import run
from m3lab.structure.loader import load_structure

NETWORKS = ((0.0, 0.005), (0.0, 1.0), (0.3, 0.005), (0.3, 1.0))
SCHEDULES = {
    "0.5 s x2 to 8 s (before)": RetrySettings(0.5, 2.0, 8.0),
    "0.25 s x2 to 8 s (default)": RetrySettings(),
    "0.5 s x1.5 to 8 s": RetrySettings(0.5, 1.5, 8.0),
    "0.5 s fixed": RetrySettings(0.5, 1.0, 0.5),
    "1.0 s x2 to 8 s": RetrySettings(1.0, 2.0, 8.0),
    "0.05 s fixed (a floor)": RetrySettings(0.05, 1.0, 0.05),
}


def one(structure: str, seed: int, loss: float, jitter: float, retry: RetrySettings) -> tuple[dict, dict]:
    cfg = replace(config_of(ChaosSpec(0, structure, 7, seed, "m3lab", True, loss, 0.0, jitter)), check_invariants=False)
    cfg = replace(cfg, agent=replace(cfg.agent, retry=retry))
    ctx, plan = _prepared(structure, 7)
    result, trace = run(load_structure(structure), cfg, prepared=(ctx, plan))
    end = {p.tile: p.end for p in trace.placements}
    idle: dict[str, float] = defaultdict(float)
    by_robot = defaultdict(list)
    for p in trace.placements:
        by_robot[p.robot].append(p)
    for robot, ps in by_robot.items():
        prev = 0.0
        for p in sorted(ps, key=lambda p: p.start):
            if p.start > prev:
                support = max((end.get(s, 0.0) for s in ctx.cons_pred[p.tile]), default=0.0)
                if support > prev:
                    idle["wait_real"] += min(support, p.start) - prev
                    idle["notice_lat"] += max(0.0, p.start - support)
                else:
                    idle["trade_gap" if trace.initial_owner[p.tile] != robot else "own_gap"] += p.start - prev
            prev = p.end
        idle["after"] += result["makespan"] - prev
    return result, idle


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--more-seeds", action="store_true", help="also seeds 10-29")
    ap.add_argument("--structure", default="cube:5")
    args = ap.parse_args()
    seed_sets = [range(10)] + ([range(10, 30)] if args.more_seeds else [])
    print(f"{args.structure}, 7 robots, m3lab; makespan / LB mean [min, max]; idle s summed over robots, mean over seeds")
    for name, retry in SCHEDULES.items():
        for loss, jitter in NETWORKS:
            for seeds in seed_sets:
                runs = [one(args.structure, s, loss, jitter, retry) for s in seeds]
                ratio = [r["makespan_over_lb"] for r, _ in runs]
                idle = {k: statistics.fmean(i.get(k, 0.0) for _, i in runs)
                        for k in ("wait_real", "notice_lat", "trade_gap", "own_gap", "after")}
                print(f"{name:<26} loss {loss:.1f} jitter {jitter:<5} seeds {seeds.start}-{seeds.stop - 1}: "
                      f"{statistics.fmean(ratio):.3f} [{min(ratio):.3f}, {max(ratio):.3f}]  "
                      f"rtx {statistics.fmean(r['retransmissions'] for r, _ in runs):.0f}  "
                      + " ".join(f"{k} {v:.1f}" for k, v in idle.items()), flush=True)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
