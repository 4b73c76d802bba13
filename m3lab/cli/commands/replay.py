"""`m3lab replay`: read a run log of `m3lab sim --log`, `m3lab team --log` or `m3lab run --log`, summarize it, and check it."""

from __future__ import annotations

import argparse
import sys
from pathlib import Path
from typing import TYPE_CHECKING

from m3lab.cli.commands.sim import ADDED_SETTINGS, RUN_SETTINGS, add_view_arguments, check_view_outputs, simulate_from
from m3lab.cli.commands.team import TEAM_SETTINGS
from m3lab.cli.output import print_json
from m3lab.cli.paths import prepare_output
from m3lab.coordinator.messages import MsgType
from m3lab.errors import ConfigError

if TYPE_CHECKING:
    from m3lab.sim.runlog import RunLog

#: what the settings line of `m3lab run --log` holds (m3lab.schema.runlog.LabSettings)
LAB_SETTINGS = ("structure", "robots", "robot_ids", "method", "lab", "run_id")


def register(sub: argparse._SubParsersAction) -> None:
    p = sub.add_parser("replay", help="summarize a run log of `m3lab sim --log` or `m3lab team --log`, and check it",
                       description="Reads a run log (settings, every delivered message, every placement, the "
                                   "result) and prints what happened per robot and per message type. --verify "
                                   "runs a simulator log again from the logged settings and checks that every "
                                   "message and placement comes out the same; a `m3lab team` log, in wall time, "
                                   "cannot be repeated, so --verify checks its placements: every tile once, none "
                                   "before its supports, one at a time per robot. --plot draws the timeline.")
    p.add_argument("log", type=Path, metavar="FILE.jsonl", help="a log written by `m3lab sim --log` or `m3lab team --log`")
    p.add_argument("--verify", action="store_true",
                   help="run a simulator log again (a team log: check its placements); exit 1 naming what differs")
    p.add_argument("--plot", type=Path, metavar="FILE.png", help="draw every placement on its robot's row")
    add_view_arguments(p)
    p.add_argument("--overwrite", action="store_true", help="replace the --plot, --record and --report files if they exist")
    p.add_argument("--json", action="store_true", help="machine-readable output")
    p.set_defaults(func=run)


def run(args: argparse.Namespace) -> int:
    from m3lab.sim.runlog import RunLogWriter, check_placements, first_difference, parse_run_log, read_run_log
    from m3lab.structure.loader import load_structure

    if args.plot:
        prepare_output(args.plot, overwrite=args.overwrite, flag="--plot")
    check_view_outputs(args)
    log = read_run_log(args.log)
    runner = log.settings.get("runner")
    team = runner in ("team", "lab")   # wall time over a network: check placements, never run again
    needed = {"team": TEAM_SETTINGS, "lab": LAB_SETTINGS}.get(runner, RUN_SETTINGS)
    missing = [k for k in needed if k not in log.settings and k not in ADDED_SETTINGS]
    if missing:
        raise ConfigError(f"{args.log}: the settings line lacks {', '.join(missing)}")
    report = summarize(log)
    report.update(_show(log, args))
    if not log.complete:
        # a killed run: summarize what it has, say so in one line, and exit 1 (nothing to verify)
        report["cut_short_at_s"] = log.last_time_s()
        if args.plot:
            _plot(log, args.plot)
            report["plot"] = str(args.plot)
        print_json(report) if args.json else _print(report)
        print(f"m3lab replay: {args.log}: the run was cut short at {report['cut_short_at_s']:.1f} s "
              "(the last time logged): the log has no result line", file=sys.stderr)
        return 1
    if args.verify and team:
        # a run in wall time over a network cannot be repeated exactly: check what it did instead
        from m3lab.runtime.events import LAB_CLOCK_TOLERANCE_S

        # a lab's robots each start their clock at their receipt of Start: a few ms apart
        tolerance_s = LAB_CLOCK_TOLERANCE_S if runner == "lab" else 1e-6
        problems = check_placements(log, load_structure(log.settings["structure"]), tolerance_s)
        report["verify"] = {"checked": "placements", "ok": not problems, "problems": problems}
    elif args.verify:
        settings = argparse.Namespace(**{**ADDED_SETTINGS, **log.settings})
        again = RunLogWriter(None, log.settings)
        _, result, _ = simulate_from(settings, sink=again)
        again.summary(result)
        difference = first_difference(log, parse_run_log(again.text(), "the run again"))
        report["verify"] = {"checked": "ran again", "ok": difference is None,
                            "identical": difference is None, "difference": difference}
    if args.plot:
        _plot(log, args.plot)
        report["plot"] = str(args.plot)
    if args.json:
        print_json(report)
    else:
        _print(report)
    return 1 if args.verify and not report["verify"]["ok"] else 0


def _show(log: RunLog, args: argparse.Namespace) -> dict[str, str]:
    """--record and --report of the logged run (m3lab.viz): what it wrote, by name."""
    if not (args.record or args.report):
        return {}
    from m3lab.structure.loader import load_structure
    from m3lab.viz.from_runlog import feed_run_log, replan
    from m3lab.viz.views import RunViews

    structure = load_structure(log.settings["structure"])
    s = log.settings
    views = RunViews(structure, log.ids, record=args.record, report=args.report, overwrite=args.overwrite,
                     title=f"m3lab replay {args.log.name}: {structure.name}, {s['robots']} robots, seed {s['seed']}")
    with views:
        feed_run_log(views.runlog, log, replan(log, structure))
        return views.finish(log.summary)


def summarize(log: RunLog) -> dict:
    per_robot = []
    for r in log.ids.assembly:
        mine = [p for p in log.placements if p["robot"] == r]
        per_robot.append({"robot": r, "placements": len(mine),
                          "first_start_s": min((p["start"] for p in mine), default=None),
                          "last_end_s": max((p["end"] for p in mine), default=None),
                          "busy_s": sum(p["end"] - p["start"] for p in mine),
                          "messages_received": sum(1 for m in log.messages if m["dst"] == r)})
    by_type = {_type_name(t): n for t, n in log.messages_by_type().items()}
    return {"log": log.settings, "m3lab_logged": log.m3lab_version, "complete": log.complete,
            "deliveries": len(log.messages),
            "deliveries_by_type": by_type, "placements": len(log.placements),
            "makespan_s": max((p["end"] for p in log.placements), default=0.0), "robots": per_robot,
            "summary": log.summary}


def _type_name(t: int) -> str:
    try:
        return f"{t} {MsgType(t).name.lower()}"
    except ValueError:
        return str(t)


def _print(report: dict) -> None:
    s = report["log"]
    if s.get("runner") == "lab":
        head = f"{s['structure']}, {s['robots']} robots on lab {s['lab']} (run {s['run_id']}), method {s['method']}"
    else:
        where = (f"over Zenoh in wall time, speedup {s['speedup']:g}" if s.get("runner") == "team"
                 else f"loss {s['loss']:g}")
        head = f"{s['structure']}, {s['robots']} robots, seed {s['seed']}, method {s['method']}, {where}"
    print(f"{head} (logged by m3lab {report['m3lab_logged'] or '?'})")
    print(f"  {report['placements']} placements, makespan {report['makespan_s']:.1f} s; "
          f"{report['deliveries']} deliveries (acks and broadcasts included)")
    print("  deliveries by type: " + ", ".join(f"{k}: {v}" for k, v in report["deliveries_by_type"].items()))
    for r in report["robots"]:
        end = "-" if r["last_end_s"] is None else f"{r['last_end_s']:.1f} s"
        print(f"  robot {r['robot']}: {r['placements']} placements, busy {r['busy_s']:.1f} s, done at {end}, "
              f"{r['messages_received']} deliveries received")
    if "verify" in report:
        v = report["verify"]
        if v["checked"] == "placements":
            print("  verify: placements checked, " + ("every tile once, none before its supports, one at a time per robot"
                                                      if v["ok"] else "PROBLEMS: " + "; ".join(v["problems"])))
        else:
            print("  verify: " + ("ran again, identical" if v["ok"] else f"ran again, DIFFERS: {v['difference']}"))
    if "plot" in report:
        print(f"  timeline written to {report['plot']}")
    for key in ("recording", "report"):
        if key in report:
            print(f"  {key} written to {report[key]}")


def _plot(log: RunLog, path: Path) -> None:
    from m3lab.sim.plots import gantt

    s = log.settings
    row = log.ids.assembly.index
    bars = [(row(p["robot"]), p["tile"], p["start"], p["end"], p["robot"] != p["planned_owner"])
            for p in log.placements if p["robot"] in log.ids.assembly]
    gantt(bars, int(s["robots"]), f"{s['structure']}, {s['robots']} robots, seed {s.get('seed', '-')}, {s['method']}", path)
