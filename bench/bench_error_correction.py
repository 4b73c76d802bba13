"""Error correction benchmark (section 3.5): missed placements found, auctioned and placed again.

    .venv/bin/python bench/bench_error_correction.py [--seeds K] [--json]

1. The paper's testbed experiment (section 6, Table 3): the 14-tile structure with two robots
   on the preplanned plan, tiles 7, 4, 5, 8 and 13 removed after their first placement. Prints
   each robot's placements in order, with the removals, as Table 3 does.
2. Ex. 3 (125 tiles, 7 robots, preplanned plan) with each placement failing with probability
   0, 0.05, 0.1 and 0.2, seeds 0..K-1: misses, misses found, makespan against the run without
   misses from the same draws, the delay from a miss to its detection, error-correction
   messages per tile, violations and whether every tile stands at the end.
3. Error correction with node trading: Ex. 3 with 5, 10 and 20 % of placements missed, the
   default method (m3lab's trading) against the preplanned plan, from the same build-time draws
   and the same misses (a placement's miss depends on the seed, the tile and the attempt only),
   seeds 0..K-1: makespan with trading / makespan preplanned, mean [min, max].
The scanning robot takes 10 s per inspection (--scan-s).
"""

from __future__ import annotations

import argparse
import json
import statistics
import sys
from dataclasses import replace
from pathlib import Path

REPO = Path(__file__).resolve().parent.parent
sys.path.insert(0, str(REPO))

from m3lab.coordinator.methods import DEFAULT_METHOD, method_settings
from m3lab.sim.engine import PlacementFaults
from m3lab.sim.run import SimConfig, no_trading, run
from m3lab.structure.loader import load_structure

TABLE3_REMOVED = (7, 4, 5, 8, 13)


def config(robots: int, seed: int, scan_s: float, **faults) -> SimConfig:
    cfg = no_trading(SimConfig(robots=robots, seed=seed))
    return replace(cfg, agent=replace(cfg.agent, error_correction=True), faults=PlacementFaults(scan_s=scan_s, **faults))


def trading_config(robots: int, seed: int, scan_s: float, **faults) -> SimConfig:
    agent = replace(method_settings(DEFAULT_METHOD), error_correction=True)
    return SimConfig(robots=robots, seed=seed, agent=agent, faults=PlacementFaults(scan_s=scan_s, **faults))


def with_trading(seeds: int, scan_s: float) -> list[dict]:
    """Makespan of the default method over the preplanned plan's, same draws and misses."""
    structure = load_structure("cube:5")
    out = []
    for p in (0.05, 0.1, 0.2):
        ratios, runs = [], []
        for s in range(seeds):
            pre, _ = run(structure, config(7, s, scan_s, probability=p))
            tr, _ = run(structure, trading_config(7, s, scan_s, probability=p))
            ratios.append(tr["makespan"] / pre["makespan"])
            runs.append((pre, tr))
        out.append({
            "p": p,
            "ratio": [statistics.fmean(ratios), min(ratios), max(ratios)],
            "makespan_preplanned": statistics.fmean(pre["makespan"] for pre, _ in runs),
            "makespan_trading": statistics.fmean(tr["makespan"] for _, tr in runs),
            "misses_preplanned": statistics.fmean(pre["placements_failed"] for pre, _ in runs),
            "misses_trading": statistics.fmean(tr["placements_failed"] for _, tr in runs),
            "violations": sum(pre["violations"] + tr["violations"] + tr["order_violations"] for pre, tr in runs),
            "all_stand": all(pre["built_once"] and tr["built_once"] for pre, tr in runs),
        })
    return out


def detection_delays(trace) -> list[float]:
    out = []
    for found_at, tile in trace.inspector.missing_found:
        ends = [p.end for p in trace.placements if p.tile == tile and p.end <= found_at]
        out.append(found_at - max(ends))
    return out


def table3(scan_s: float) -> dict:
    structure = load_structure("testbed")
    result, trace = run(structure, config(2, 0, scan_s, first_fails=frozenset(TABLE3_REMOVED)))
    rows = {r: [] for r in range(2)}
    found = sorted(trace.inspector.missing_found)
    for p in trace.placements:
        rows[p.robot].append((p.end, f"{structure.tiles[p.tile].type} {p.tile}"))
    for t, tile in found:
        owner = next(p.robot for p in reversed(trace.placements) if p.tile == tile and p.end <= t)
        rows[owner].append((t, f"removed tile {tile}"))
    return {"result": result, "rows": {r: [label for _, label in sorted(v)] for r, v in rows.items()},
            "awards": [(tile, winner) for _, tile, winner in trace.inspector.awards]}


def sweep(seeds: int, scan_s: float) -> list[dict]:
    structure = load_structure("cube:5")
    out = []
    base = {s: run(structure, config(7, s, scan_s))[0]["makespan"] for s in range(seeds)}
    for p in (0.0, 0.05, 0.1, 0.2):
        runs = []
        for s in range(seeds):
            result, trace = run(structure, config(7, s, scan_s, probability=p))
            runs.append({"result": result, "ratio": result["makespan"] / base[s], "delays": detection_delays(trace)})
        delays = [d for r in runs for d in r["delays"]]
        out.append({
            "p": p,
            "misses": statistics.fmean(r["result"]["placements_failed"] for r in runs),
            "found": statistics.fmean(r["result"]["missing_detected"] for r in runs),
            "ratio": [statistics.fmean(r["ratio"] for r in runs), min(r["ratio"] for r in runs), max(r["ratio"] for r in runs)],
            "detection_s": statistics.fmean(delays) if delays else None,
            "messages_per_tile": statistics.fmean(r["result"]["error_correction_messages"] / r["result"]["structure_size"] for r in runs),
            "violations": sum(r["result"]["violations"] for r in runs),
            "all_stand": all(r["result"]["built_once"] for r in runs),
        })
    return out


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--seeds", type=int, default=10)
    parser.add_argument("--scan-s", type=float, default=PlacementFaults.scan_s)
    parser.add_argument("--json", action="store_true")
    args = parser.parse_args()
    t3, rows, traded = table3(args.scan_s), sweep(args.seeds, args.scan_s), with_trading(args.seeds, args.scan_s)
    if args.json:
        print(json.dumps({"table3": {k: v for k, v in t3.items() if k != "result"}, "ex3": rows,
                          "ex3_trading": traded}, indent=2))
        return 0
    print(f"1. The testbed, 2 robots, preplanned plan, tiles {', '.join(map(str, TABLE3_REMOVED))} removed once (Table 3)")
    r = t3["result"]
    for robot, labels in t3["rows"].items():
        print(f"   robot {robot + 1}: " + ", ".join(labels))
    print("   awards: " + ", ".join(f"tile {t} -> robot {w + 1}" for t, w in t3["awards"]))
    print(f"   makespan {r['makespan']:.1f} s, violations {r['violations']}, every tile stands once: {r['built_once']}")
    print(f"\n2. Ex. 3 (cube:5, 125 tiles, 7 robots, preplanned plan), seeds 0-{args.seeds - 1}, scan {args.scan_s:g} s")
    print(f"   {'p(miss)':>7s} {'misses':>7s} {'found':>6s} {'makespan / no misses, mean [min, max]':>38s} {'detected after (s)':>19s}"
          f" {'EC msgs / tile':>15s} {'violations':>10s} {'all stand':>9s}")
    for row in rows:
        ratio = row["ratio"]
        det = f"{row['detection_s']:.1f}" if row["detection_s"] is not None else "-"
        print(f"   {row['p']:>7.2f} {row['misses']:>7.1f} {row['found']:>6.1f} {f'{ratio[0]:.3f} [{ratio[1]:.3f}, {ratio[2]:.3f}]':>38s}"
              f" {det:>19s} {row['messages_per_tile']:>15.2f} {row['violations']:>10d} {row['all_stand']!s:>9s}")
    print(f"\n3. Ex. 3 with trading ({DEFAULT_METHOD}'s method) against the preplanned plan, same draws and misses, "
          f"seeds 0-{args.seeds - 1}")
    print(f"   {'p(miss)':>7s} {'trading / preplanned, mean [min, max]':>38s} {'makespan pre / trading (s)':>27s}"
          f" {'misses pre / trading':>21s} {'violations':>10s} {'all stand':>9s} {'bar (mean <= 1)':>15s}")
    for row in traded:
        ratio = row["ratio"]
        print(f"   {row['p']:>7.2f} {f'{ratio[0]:.3f} [{ratio[1]:.3f}, {ratio[2]:.3f}]':>38s}"
              f" {row['makespan_preplanned']:>13.1f} / {row['makespan_trading']:<11.1f}"
              f" {row['misses_preplanned']:>10.1f} / {row['misses_trading']:<8.1f} {row['violations']:>10d}"
              f" {row['all_stand']!s:>9s} {'ok' if ratio[0] <= 1.0 else 'FAIL':>15s}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
