"""`m3lab run --lab LAB`: the operator's command: plan, hand each robot process its part, start,
follow, log, and end with Appendix A's summary (m3lab.runtime.operator does the work)."""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

from m3lab.cli.argtypes import positive_float
from m3lab.cli.output import print_json
from m3lab.errors import ConfigError


def register(sub: argparse._SubParsersAction) -> None:
    p = sub.add_parser("run", help="run the lab: plan, start every `m3lab robot`, follow it, log it, summarize",
                       description="Plans the structure for the lab's assembly robots, waits until every robot of "
                                   "the lab file is present (its `m3lab robot` process holds its Zenoh liveliness "
                                   "token), hands each its plan, starts the run and shows its progress; writes the "
                                   "run log from the robots' reports as they come (`m3lab replay --verify` checks "
                                   "it) and ends with the Appendix A summary. After `m3lab stop` or `m3lab estop`, "
                                   "--resume --log FILE goes on from what stands by that log.")
    p.set_defaults(func=run)
    p.defer(_add_arguments)


def _add_arguments(p: argparse.ArgumentParser) -> None:
    from m3lab.cli.method_args import add_method_arguments

    p.add_argument("--lab", metavar="FILE", required=True, help="the lab file")
    p.add_argument("--structure", metavar="S", help="cube:N, testbed, example11 or a structure file (default: the lab file's)")
    add_method_arguments(p)
    p.add_argument("--no-trading", action="store_true", help="follow the preplanned order, no trades")
    p.add_argument("--log", metavar="FILE.jsonl", help="write the run log as the run goes (with --resume: the log to go on with)")
    from m3lab.cli.argtypes import tcp_port
    from m3lab.cli.commands.sim import add_view_arguments

    add_view_arguments(p)
    p.add_argument("--live-view", type=tcp_port, default=None, metavar="PORT",
                   help="serve the run live to the Foxglove app at ws://127.0.0.1:PORT (m3lab.viz; docs/viz.md)")
    p.add_argument("--overwrite", action="store_true", help="replace the --log, --record and --report files if they exist")
    p.add_argument("--timeout-s", type=positive_float, default=60.0, metavar="S",
                   help="wait this long for the robots to be present and for each to confirm a command (default 60)")
    p.add_argument("--resume", action="store_true",
                   help="go on after a stop or an estop from what stands by --log, appending to it")
    p.add_argument("--json", action="store_true", help="the summary as JSON, with the keys of `m3lab sim --json`")
    p.add_argument("--truth", metavar="FILE.jsonl", default=None,
                   help="a simulated lab's truth file (`m3lab fake lab --truth`): show its true poses in the live "
                        "view and the recording beside the estimated ones")


def run(args: argparse.Namespace) -> int:
    from m3lab.labconfig import load_lab_config
    from m3lab.runtime.operator import RunFailed, RunRequest, run_on_lab

    lab = load_lab_config(args.lab)
    if args.truth and not Path(args.truth).parent.is_dir():
        raise ConfigError(f"--truth {args.truth}: no folder {Path(args.truth).parent} (the simulated lab's truth file is written there)")
    request = RunRequest(lab, args.structure, args.method, args.split, args.built_batch, args.no_trading,
                         args.log, args.overwrite, args.timeout_s, args.resume, show=_shower(),
                         views=views_of(args, lab), truth_file=Path(args.truth) if args.truth else None)
    try:
        outcome = run_on_lab(request)
    except RunFailed as exc:
        print(f"m3lab run: {exc}", file=sys.stderr)
        return exc.exit_code
    result = outcome.result
    if args.json:
        print_json({**result, "completed": outcome.completed})
    else:
        _print(result, outcome.completed)
    if not outcome.completed:
        states = ", ".join(f"{r} {s}" for r, s in result["robot_states"].items())
        hint = f" --log {args.log}" if args.log else " --log FILE (this run kept none)"
        print(f"m3lab run: run {outcome.run_id} did not complete ({states}); "
              f"`m3lab run --lab {args.lab} --resume{hint}` goes on", file=sys.stderr)
        return 1
    return 0 if result["built_once"] else 1


def views_of(args: argparse.Namespace, lab):  # type: ignore[no-untyped-def]
    """The factory of the run's live view, recording and report (m3lab.viz), or None without them."""
    if not (args.record or args.report or args.live_view is not None):
        return None

    def views(structure, ids, plan):  # type: ignore[no-untyped-def]
        from m3lab.viz.events import Pose2D
        from m3lab.viz.from_runlog import plan_order
        from m3lab.viz.views import RunViews

        made = RunViews(structure, ids, record=args.record, report=args.report, live_port=args.live_view,
                        overwrite=args.overwrite, title=f"m3lab run: {structure.name} on {lab.path.name}",
                        structure_pose=Pose2D(*lab.floor.structure_pose))
        if made.live_port is not None:
            print(f"m3lab run: live view on ws://127.0.0.1:{made.live_port} (open it in the Foxglove app)",
                  file=sys.stderr, flush=True)
        made.runlog.start(plan_order(plan, ids))
        return made
    return views


def _shower():  # type: ignore[no-untyped-def]
    """Progress on stderr: one redrawn line on a terminal, a line per change otherwise."""
    tty = sys.stderr.isatty()

    def show(line: str) -> None:
        sys.stderr.write(f"\r{line}\033[K" if tty else f"{line}\n")
        sys.stderr.flush()
    return show


def _print(result: dict, completed: bool) -> None:
    from m3lab.cli.commands.sim import CORRECTION_ROWS, ROWS

    print(f"\n{result['structure']} on the lab, run {result['run_id']}: "
          + ("completed" if completed else "NOT completed") + f", {result['placed']}/{result['structure_size']} tiles placed")
    rows = [row for row in ROWS + CORRECTION_ROWS if row[0] in result]
    width = max(len(label) for _, label, _ in rows)
    for key, label, fmt in rows:
        print(f"  {label.ljust(width)}  {fmt.format(result[key])}")
    print(f"  {'Every tile built once'.ljust(width)}  {'yes' if result['built_once'] else 'NO: ' + '; '.join(result['problems'])}")
    print(f"  {'Messages counted from'.ljust(width)}  {result['messages_counted_from']}")
