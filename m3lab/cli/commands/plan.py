"""`m3lab plan`: the preplan of section 3.1, printed as the paper's Table 2."""

from __future__ import annotations

import argparse
import time
from itertools import zip_longest
from pathlib import Path

from m3lab.cli.argtypes import positive_int
from m3lab.cli.output import print_json
from m3lab.cli.paths import prepare_output
from m3lab.errors import ConfigError
from m3lab.ids import RobotIds


def register(sub: argparse._SubParsersAction) -> None:
    p = sub.add_parser("plan", help="partition a structure into one task tree per robot (section 3.1)",
                       description="Phase I multi-root Dijkstra, Phase II balancing trades, then sequencing. "
                                   "Prints each robot's tiles in build order, as the paper's Table 2.")
    p.set_defaults(func=run)
    p.defer(_add_arguments)


def _add_arguments(p: argparse.ArgumentParser) -> None:
    add_structure_arguments(p)
    p.add_argument("--no-balance", action="store_true", help="skip Phase II (show the Phase I partition)")
    p.add_argument("--plot", metavar="FILE.png", help="draw each robot's tiles in its own colour")
    p.add_argument("--overwrite", action="store_true", help="replace the --plot file if it exists")
    p.add_argument("--json", action="store_true", help="machine-readable output")


def add_structure_arguments(p: argparse.ArgumentParser) -> None:
    from m3lab.sim.buildtimes import PAPER_DISTRIBUTION

    p.add_argument("--structure", required=True, metavar="S", help="cube:N, testbed, example11, or a structure YAML file")
    p.add_argument("--robots", type=positive_int, required=True, metavar="N", help="number of assembly robots")
    p.add_argument("--build-time", default=str(PAPER_DISTRIBUTION), metavar="SPEC",
                   help="build-time distribution: tnormal:MEAN,SD or fixed:S (default %(default)s)")


def run(args: argparse.Namespace) -> int:
    from m3lab.planning.context import PlanningContext
    from m3lab.planning.planner import PlannerSettings, make_plan
    from m3lab.sim.buildtimes import BuildTimeDistribution, expected_times
    from m3lab.structure.loader import load_structure

    if args.plot:
        if Path(args.plot).suffix.lower() != ".png":
            raise ConfigError(f"--plot {args.plot}: the plot is a PNG file, name it FILE.png")
        prepare_output(args.plot, overwrite=args.overwrite, flag="--plot")
    t0 = time.perf_counter()
    structure = load_structure(args.structure)
    dist = BuildTimeDistribution.parse(args.build_time)
    ctx = PlanningContext.of(structure, expected_times(structure, dist))
    t1 = time.perf_counter()
    result = make_plan(ctx, args.robots, PlannerSettings(balance=not args.no_balance))
    t2 = time.perf_counter()
    plan = result.plan
    ids = RobotIds.default(plan.robots)
    loads = plan.workloads(ctx.expected)
    first = result.phase1.workloads(ctx.expected)
    robots = [
        {"robot": ids.name(r), "root": plan.roots[r], "build_order": plan.order[r],
         "types": [structure.tiles[t].type for t in plan.order[r]],
         "workload_s": loads[r], "phase1_workload_s": first[r]}
        for r in range(plan.robots)
    ]
    if args.plot:
        from m3lab.structure.plot import plot_allocation

        plot_allocation(structure, plan.owner, args.plot, order=plan.order, robot_ids=ids,
                        title=f"{structure.name}: {plan.robots} robots", overwrite=True)
    if args.json:
        print_json({"structure": structure.name, "structure_size": len(ctx.to_build), "robot_count": plan.robots,
                    "robots": robots,
                    "phase2_trades": len(result.trades), "load_s": t1 - t0, "plan_s": t2 - t1,
                    "plot": args.plot})
        return 0
    print(f"{structure.name}: {len(ctx.to_build)} tiles to build, {plan.robots} robots, "
          f"{len(result.trades)} Phase II trades, planned in {t2 - t1:.2f} s")
    print("workload (s): " + ", ".join(f"robot {r['robot']} {r['workload_s']:.1f} (Phase I {r['phase1_workload_s']:.1f})"
                                      for r in robots))
    if len(ctx.to_build) > 200:
        for r in robots:
            print(f"robot {r['robot']}: root {r['root']}, {len(r['build_order'])} tiles, first {r['build_order'][:10]}")
        return 0
    header = []
    for r in robots:
        header += [f"Robot {r['robot']}", "Tile ID"]
    rows = []
    for line in zip_longest(*[list(zip(r["types"], r["build_order"])) for r in robots], fillvalue=("", "")):
        row = []
        for kind, tile in line:
            row += [kind.replace("_", " ").title() if kind else "", str(tile)]
        rows.append(row)
    widths = [max(len(h), *(len(row[i]) for row in rows)) for i, h in enumerate(header)]
    print("  ".join(h.ljust(w) for h, w in zip(header, widths)))
    for row in rows:
        print("  ".join(c.ljust(w) for c, w in zip(row, widths)).rstrip())
    return 0
