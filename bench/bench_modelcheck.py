"""The model check of the coordination protocol's core (m3lab.coordinator.modelcheck).

For each scenario (pair, end, trade with type 6 forwarding, split, award) and each k (losses
and duplicates allowed), breadth first over every interleaving with state hashing and sleep
sets, up to --max-states states: states, transitions executed, transitions the sleep sets left
out, terminal states, whether the search was complete (else the depth up to which every
execution was explored), wall time, the message types delivered, and the states first reached
at each depth (how the space grows). --compare also runs each complete search without the
reduction (the same states must come out).

    .venv/bin/python bench/bench_modelcheck.py [--k 0,2] [--max-states 5000] [--scenario trade] [--compare]
"""

from __future__ import annotations

import argparse

from m3lab.coordinator.messages import MsgType
from m3lab.coordinator.modelcheck import SCENARIOS, Violation, check


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--k", default="0,2", help="comma-separated loss/duplicate budgets (default 0,2)")
    ap.add_argument("--max-states", type=int, default=5_000)
    ap.add_argument("--scenario", action="append", choices=sorted(SCENARIOS))
    ap.add_argument("--compare", action="store_true", help="complete searches again without sleep sets")
    args = ap.parse_args()
    failed = 0
    print(f"{'scenario':<8} {'k':>2} {'states':>8} {'executed':>9} {'slept':>7} {'terminal':>8} "
          f"{'complete':>13} {'wall s':>7}  types delivered; states by depth")
    for name in args.scenario or list(SCENARIOS):
        for k in (int(x) for x in args.k.split(",")):
            for reduce in (True, False) if args.compare else (True,):
                try:
                    r = check(name, k, args.max_states, reduce=reduce)
                except Violation as v:
                    failed += 1
                    print(f"{name:<8} {k:>2} VIOLATION: {v.what}")
                    print("   " + "\n   ".join(v.trace[-30:]))
                    continue
                if not reduce and r.truncated:
                    continue
                depth = f"to depth {r.complete_depth}" if r.truncated else f"yes ({r.max_depth})"
                types = ",".join(str(t) for t in sorted(r.delivered_types) if t != int(MsgType.ACK))
                label = name if reduce else f"{name}-full"
                print(f"{label:<8} {k:>2} {r.states:>8} {r.transitions:>9} {r.slept:>7} {r.terminal:>8} "
                      f"{depth:>13} {r.wall_s:>7.0f}  {types}; {r.by_depth}", flush=True)
    return 1 if failed else 0


if __name__ == "__main__":
    raise SystemExit(main())
