"""`m3lab experiments`: the paper's simulation tables (5, 6 and 1), ours beside the paper's."""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

from m3lab.cli.output import print_json, print_table
from m3lab.cli.sweep import add_sweep_flags, sweep_options
from m3lab.errors import ConfigError
from m3lab.sim.experiments import METHOD_LABEL, CaseResult, run_table, summarize_case
from m3lab.sim.paper import EX12_LOPSIDED_ROBOT_BUILT, EX13_NODES_BUILT, FIGURES, LABEL, RESULT_KEY
from m3lab.sim import plots
from m3lab.sim.buildtimes import PAPER_DISTRIBUTION, BuildTimeDistribution
from m3lab.sim.network import NetworkSettings
from m3lab.sim.run import SimConfig

TABLE_TITLE = {5: "Table 5: variable size cubes built with seven robots",
               6: "Table 6: variable numbers of robots on a structure with 512 nodes",
               1: "Table 1: examples demonstrating flexibility"}
WITH_RANGE = {"wait_after_mean"}  # figures shown with [min, max] over the seeds


def register(subparsers: argparse._SubParsersAction) -> None:
    p = subparsers.add_parser(
        "experiments",
        help="run the paper's simulation tables (5, 6, 1) and print ours beside the paper's",
        description="Run the paper's cases for every seed with the paper's method (trading), m3lab's method "
        "(trading with splits, asks for tiles that others wait on and placements told two at a time) and no "
        "trading, from the same build-time "
        "draws, and print the paper's figures beside ours (means over the seeds) with makespan / lower bound "
        "for the ideal central list schedule and each method. Progress goes to stderr.",
    )
    p.add_argument("--table", type=int, required=True, metavar="5|6|1", help="which of the paper's tables to run")
    p.add_argument("--seeds", type=int, default=10, metavar="K", help="seeds per case: 0..K-1 (default 10)")
    p.add_argument("--first-seed", type=int, default=0, metavar="S", help="start the seeds at S (default 0)")
    p.add_argument("--case", action="append", metavar="EX", help="run only this case, e.g. 'Ex. 6' (repeatable)")
    p.add_argument("--loss", type=float, default=0.0, metavar="P",
                   help="drop this fraction of all transmissions, acks included (default 0)")
    p.add_argument("--build-time", default=str(PAPER_DISTRIBUTION), metavar="SPEC",
                   help=f"build-time distribution: tnormal:MEAN,SD or fixed:S (default {PAPER_DISTRIBUTION}, the paper's)")
    p.add_argument("--plot", type=Path, metavar="DIR", help="write Fig. 5/6 and per-case Gantt charts (PNG) into DIR")
    p.add_argument("--overwrite", action="store_true", help="allow --plot to replace existing PNGs")
    p.add_argument("--json", action="store_true", help="print every figure, per seed too, as JSON")
    add_sweep_flags(p)
    p.set_defaults(func=run)


def run(args: argparse.Namespace) -> int:
    if args.table not in TABLE_TITLE:
        raise ConfigError(f"--table {args.table}: the paper's simulation tables are 5, 6 and 1")
    if args.seeds < 1:
        raise ConfigError(f"--seeds {args.seeds}: need at least one seed")
    if args.first_seed < 0:
        raise ConfigError(f"--first-seed {args.first_seed}: seeds are non-negative")
    if not 0.0 <= args.loss < 1.0:
        raise ConfigError(f"--loss {args.loss}: a fraction in [0, 1)")
    base = SimConfig(distribution=BuildTimeDistribution.parse(args.build_time),
                     network=NetworkSettings(loss=args.loss))
    seeds = list(range(args.first_seed, args.first_seed + args.seeds))
    targets = plot_targets(args)
    results = run_table(args.table, seeds, m3lab=True, base=base, only=args.case, **sweep_options(args))
    summaries = [summarize_case(r) for r in results]
    written = write_plots(args.table, results, summaries, targets) if args.plot else []
    if args.json:
        print_json({"table": args.table, "seeds": seeds, "loss": args.loss, "build_time": args.build_time,
                    "cases": summaries, "plots": [str(p) for p in written]})
    else:
        if args.loss or args.build_time != str(PAPER_DISTRIBUTION):
            print(f"note: run with --loss {args.loss:g} --build-time {args.build_time}; the paper's runs had "
                  f"{PAPER_DISTRIBUTION} over a real wireless network")
        print_report(args.table, summaries)
        for path in written:
            print(f"wrote {path}", file=sys.stderr)
    return 0


# ---- plots -----------------------------------------------------------------------------------

def _gantt_name(example: str) -> str:
    return "gantt_" + example.lower().replace(". ", "").replace(" ", "") + ".png"


def plot_targets(args: argparse.Namespace) -> dict[str, Path]:
    """Every PNG this run will write; refuses before running if one exists (unless --overwrite)."""
    if args.plot is None:
        return {}
    from m3lab.sim.experiments import cases

    directory: Path = args.plot
    if directory.exists() and not directory.is_dir():
        raise ConfigError(f"--plot {directory}: exists and is not a directory")
    names = {c.example: directory / _gantt_name(c.example) for c in cases(args.table)
             if not args.case or c.example in args.case}
    if args.table in (5, 6):
        names["figure"] = directory / f"fig{args.table}.png"
    existing = [str(p) for p in names.values() if p.exists()]
    if existing and not args.overwrite:
        raise ConfigError(f"--plot: {', '.join(existing)} already exist{'s' if len(existing) == 1 else ''}; "
                          "choose another DIR or pass --overwrite")
    return names


def write_plots(table: int, results: list[CaseResult], summaries: list[dict], targets: dict[str, Path]) -> list[Path]:
    next(iter(targets.values())).parent.mkdir(parents=True, exist_ok=True)
    written: list[Path] = []
    if table in (5, 6) and any(not s["error"] for s in summaries):
        draw = plots.fig5 if table == 5 else plots.fig6
        written.append(draw(summaries, targets["figure"]))
    for result in results:
        if result.gantt:
            case = result.case
            title = (f"{case.example}: {case.spec}, {case.robots} robots, seed {result.seeds[0]}, "
                     f"paper's method (trading)")
            written.append(plots.gantt(result.gantt, case.robots, title, targets[case.example]))
    return written


# ---- text report -----------------------------------------------------------------------------

def _paper(value: float | None) -> str:
    """A paper figure as printed (a gap in the paper's table shows as '-')."""
    return "-" if value is None else f"{value:g}"


def _stat(stat: dict, digits: int = 1, with_range: bool = False) -> str:
    text = f"{stat['mean']:.{digits}f}"
    return f"{text} [{stat['min']:.{digits}f}, {stat['max']:.{digits}f}]" if with_range else text


def left_aligned(rows: list[list]) -> list[list]:
    """Pad the first column to one width, so that print_table's right-justification leaves it flush left."""
    width = max((len(str(r[0])) for r in rows), default=0)
    return [[str(r[0]).ljust(width), *r[1:]] for r in rows]


def print_node_spread(s: dict) -> None:
    """Table 1's cases are about how the work spreads: show it as section 5 describes it."""
    for m, counts in s["nodes_built_sorted"].items():
        print(f"nodes built per robot, {METHOD_LABEL[m]}, seed {s['seeds'][0]} (sorted): {counts[0]}")
    if "lopsided_robot_built" in s:
        paper = f"paper: {EX12_LOPSIDED_ROBOT_BUILT}"
        for m, stat in s["lopsided_robot_built"].items():
            print(f"robot {s['lopsided_robot']} (started with its root only) built, {METHOD_LABEL[m]}: "
                  f"{_stat(stat, 1, True)} ({paper})")
    if s["example"] == "Ex. 13":
        print(f"paper: {EX13_NODES_BUILT}")


def print_report(table: int, summaries: list[dict]) -> None:
    print(TABLE_TITLE[table])
    for s in summaries:
        print()
        print(f"{s['example']}: {s['structure']}, {s['robots']} robots, seeds {s['seeds'][0]}..{s['seeds'][-1]}")
        if s["error"]:
            print(f"  not run: {s['error']}")
            continue
        methods = list(s["methods"])
        headers = ["criterion", "paper"] + [METHOD_LABEL[m] for m in methods]
        rows = []
        for fig in FIGURES:
            digits = 2 if fig == "nodes_std" else 1
            rows.append([LABEL[fig], _paper(s["paper"][fig])]
                        + [_stat(s["methods"][m][RESULT_KEY[fig]], digits, fig in WITH_RANGE) for m in methods])
        rows.append(["completion / (W/m)", f"{s['paper_completion_over_work']:.2f}"]
                    + [_stat(s["methods"][m]["completion_over_work"], 2) for m in methods])
        rows.append(["violations / built once", "-"]
                    + [f"{s['methods'][m]['violations_total']} / {'yes' if s['methods'][m]['built_once_all'] else 'NO'}"
                       for m in methods])
        print_table(headers, left_aligned(rows))
        for f in s["failures"]:
            print(f"FAILED run: seed {f['seed']}, {METHOD_LABEL[f['method']]}: {f['error']} (left out of the means)")
        ratios = [f"{METHOD_LABEL[m]} {_stat(r, 3, True)}" for m, r in s["makespan_over_lb"].items()]
        print("makespan / lower bound: " + ", ".join(ratios))
        if table == 1:
            print_node_spread(s)
    print()
    print("makespan / lower bound, mean [min, max] over the seeds (lower bound = max(W/m, longest chain), same draws)")
    ran = [s for s in summaries if not s["error"]]
    if not ran:
        return
    methods = list(ran[0]["methods"])
    print_table(["case", "tiles", "robots", "central list"] + [METHOD_LABEL[m] for m in methods]
                + ["wait after (trading)", "messages: ours / paper"],
                left_aligned([[s["example"], s["structure_size"], s["robots"], _stat(s["central"]["makespan_over_lb"], 3, True)]
                              + [_stat(s["methods"][m]["makespan_over_lb"], 3, True) for m in methods]
                              + [_stat(s["methods"]["trading"]["wait_after_mean"], 1, True),
                                 f"{s['methods']['trading']['messages_sent']['mean']:.0f} / {s['paper']['messages_sent']}"]
                              for s in ran]))
