"""The online trading's options against the paper's method, on the cases the issue bars.

For Table 5 and 6 cases with 125 tiles or more: makespan / lower bound, mean wait after
construction and messages sent, mean [min, max] over seeds, for
- the paper's method (the default: trade when below the N1 average by 2 mean build times);
- `--split` (the paper's future work, type 9);
- `--split --trigger max --trigger-factor 3` (compare with the busiest N1 neighbour instead);
- `--built-batch 2` alone (placements told to N1 two at a time), and m3lab's method
  (`--m3lab`: `--split --built-batch 2`);
- `--m3lab --trigger-factor 1` (trade sooner: better balance, more messages).

Run: .venv/bin/python bench/bench_trading_options.py [--seeds K] [--first-seed S] [--json]
"""

from __future__ import annotations

import argparse
import json
import sys
from dataclasses import replace

from m3lab.coordinator.methods import METHODS
from m3lab.sim.experiments import spread
from m3lab.sim.paper import PAPER_MEAN_BUILD_TIME_S, paper_case
from m3lab.sim.run import SimConfig, prepare, run
from m3lab.structure.cube import cube

CASES = [(5, "Ex. 3", 5, 7), (5, "Ex. 4", 6, 7), (5, "Ex. 5", 7, 7), (5, "Ex. 6", 8, 7),
         (6, "Ex. 7", 8, 3), (6, "Ex. 8", 8, 4), (6, "Ex. 9", 8, 5), (6, "Ex. 10", 8, 6)]
OPTIONS = {
    "paper": {},
    "split": {"split": True},
    "split, max x3": {"split": True, "compare_with": "max", "below_average_factor": 3.0},
    "notices by 2": {"built_batch": 2},
    "m3lab": METHODS["m3lab"],
    "m3lab, x1": {**METHODS["m3lab"], "below_average_factor": 1.0},
}

def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--seeds", type=int, default=10)
    ap.add_argument("--first-seed", type=int, default=0, help="seeds run from this one (default 0)")
    ap.add_argument("--json", action="store_true")
    args = ap.parse_args()
    out: dict[str, dict] = {}
    paper_messages = {name: paper_case(table, name).messages_sent for table, name, _, _ in CASES}
    for _, name, n, robots in CASES:
        s = cube(n)
        base = SimConfig(robots=robots)
        prepared = prepare(s, base)
        out[name] = {}
        for label, options in OPTIONS.items():
            rows = []
            for seed in range(args.first_seed, args.first_seed + args.seeds):
                cfg = replace(base, seed=seed, agent=replace(base.agent, **options))
                r, _ = run(s, cfg, prepared)
                assert r["built_once"] and r["violations"] == 0, (name, label, seed)
                rows.append(r)
            out[name][label] = {k: spread([r[k] for r in rows]) for k in ("makespan_over_lb", "wait_after_mean", "messages_sent")}
        print(f"  {name} done", file=sys.stderr)
    if args.json:
        json.dump(out, sys.stdout, indent=2)
        print()
        return 0
    print(f"mean [min, max] over {args.seeds} seeds; bars: makespan/LB <= 1.10, wait after <= {PAPER_MEAN_BUILD_TIME_S} s, "
          "messages <= the paper's")
    head = f"{'case':7} {'option':14} {'makespan / LB':>22} {'wait after (s)':>20} {'messages':>20} {'paper msgs':>10}"
    print(head)
    print("-" * len(head))
    for name, by_option in out.items():
        for label, f in by_option.items():
            m, w, g = f["makespan_over_lb"], f["wait_after_mean"], f["messages_sent"]
            print(f"{name:7} {label:14} {m['mean']:8.3f} [{m['min']:.3f}, {m['max']:.3f}] "
                  f"{w['mean']:6.1f} [{w['min']:4.1f}, {w['max']:4.1f}] "
                  f"{g['mean']:7.0f} [{g['min']:4.0f}, {g['max']:4.0f}] {paper_messages[name]:>10}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
