"""The model check of the coordination protocol's core (m3lab.coordinator.modelcheck).

For each scenario (end, trade with type 6 forwarding, split, award) and each k (losses and
duplicates allowed), breadth first over every interleaving up to --max-states states: states,
transitions, terminal states, the depth up to which every execution was explored (all of it
when the search completed), and the message types delivered somewhere in the search.

    .venv/bin/python bench/bench_modelcheck.py [--k 0,2] [--max-states 20000] [--scenario trade]
"""

from __future__ import annotations

import argparse
import time

from m3lab.coordinator.messages import MsgType
from m3lab.coordinator.modelcheck import SCENARIOS, Violation, check


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--k", default="0,2", help="comma-separated loss/duplicate budgets (default 0,2)")
    ap.add_argument("--max-states", type=int, default=20_000)
    ap.add_argument("--scenario", action="append", choices=sorted(SCENARIOS))
    args = ap.parse_args()
    failed = 0
    print(f"{'scenario':<8} {'k':>2} {'states':>8} {'transitions':>11} {'terminal':>8} {'complete to depth':>17} "
          f"{'wall s':>7}  message types delivered")
    for name in args.scenario or sorted(SCENARIOS):
        for k in (int(x) for x in args.k.split(",")):
            t0 = time.perf_counter()
            try:
                r = check(name, k, args.max_states)
            except Violation as v:
                failed += 1
                print(f"{name:<8} {k:>2} VIOLATION: {v.what}")
                print("   " + "\n   ".join(v.trace[-30:]))
                continue
            depth = f"{r.complete_depth} (truncated)" if r.truncated else f"all ({r.max_depth})"
            types = ",".join(str(t) for t in sorted(r.delivered_types) if t != int(MsgType.ACK))
            print(f"{name:<8} {k:>2} {r.states:>8} {r.transitions:>11} {r.terminal:>8} {depth:>17} "
                  f"{time.perf_counter() - t0:>7.0f}  {types}", flush=True)
    return 1 if failed else 0


if __name__ == "__main__":
    raise SystemExit(main())
