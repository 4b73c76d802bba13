"""`m3lab team`: the same agents as `m3lab sim`, in wall time, over Eclipse Zenoh on loopback.

Every message is signed under the lab's key ($M3LAB_LAB_KEY_FILE or $M3LAB_LAB_KEY) or, without
one, a key made for this run; the result counts what the robots accepted and what they
rejected, by kind (forged, unsigned, replayed, truncated, oversized, garbage, ...).
"""

from __future__ import annotations

import argparse
import sys
from dataclasses import replace

from m3lab.cli.argtypes import positive_float, seed, tcp_port
from m3lab.cli.commands.plan import add_structure_arguments
from m3lab.cli.commands.sim import add_fault_arguments, add_view_arguments, check_view_outputs, correcting, faults_from
from m3lab.cli.method_args import add_method_arguments, agent_settings
from m3lab.cli.output import print_json
from m3lab.errors import ConfigError


def register(sub: argparse._SubParsersAction) -> None:
    p = sub.add_parser("team", help="run the team in wall time over Zenoh (loopback), placements timed",
                       description="Each robot gets its own Zenoh session (peer mode, explicit endpoints, "
                                   "no multicast) and its own thread; placements take the drawn build time "
                                   "divided by --speedup. This is the network path of the real testbed.")
    p.set_defaults(func=run)
    p.defer(_add_arguments)


def _add_arguments(p: argparse.ArgumentParser) -> None:
    add_structure_arguments(p)
    p.add_argument("--seed", type=seed, default=0, help="seed of the build-time draws (default 0)")
    p.add_argument("--speedup", type=positive_float, default=100.0, help="divide every build time by this (default 100)")
    p.add_argument("--port", type=tcp_port, default=None, help="first TCP port on 127.0.0.1, one per robot (default: free ports)")
    p.add_argument("--timeout-s", type=positive_float, default=300.0, metavar="S", help="give up after this long, s (default 300)")
    add_method_arguments(p)
    p.add_argument("--no-trading", action="store_true", help="follow the preplanned order, no trades")
    add_fault_arguments(p)
    p.add_argument("--fail", default="", metavar="R@T,...",
                   help="close assembly robot R's Zenoh session at time T (s at full scale, divided by --speedup "
                        "as the build times are); the placement it was making is lost; the others see its "
                        "liveliness token go and the scanning robot auctions its unbuilt tiles (turns on error "
                        "correction). The scanning robot's failure is out of scope")
    p.add_argument("--log", metavar="FILE.jsonl",
                   help="write the settings, every delivered message and every placement, in wall time, as "
                        "`m3lab sim --log` does (`m3lab replay FILE` reads it; --verify checks its placements)")
    add_view_arguments(p)
    p.add_argument("--live-view", type=tcp_port, default=None, metavar="PORT",
                   help="serve the run live to the Foxglove app at ws://127.0.0.1:PORT (m3lab.viz; docs/viz.md)")
    p.add_argument("--overwrite", action="store_true", help="replace the --log, --record and --report files if they exist")
    p.add_argument("--json", action="store_true", help="machine-readable output")


#: the options of `m3lab team` that a run log records
TEAM_SETTINGS = ("structure", "robots", "build_time", "seed", "method", "split", "built_batch", "speedup",
                 "no_trading", "missed_placements", "remove", "sensing_undetermined", "sensing_false_missing",
                 "scan_s", "take_away", "fail")


def run(args: argparse.Namespace) -> int:
    from m3lab.coordinator.auth import load_lab_key
    from m3lab.coordinator.failure import FailureSettings, parse_failures
    from m3lab.coordinator.inspector import InspectorSettings
    from m3lab.ids import RobotIds
    from m3lab.coordinator.team import run_team
    from m3lab.planning.context import PlanningContext
    from m3lab.planning.planner import make_plan
    from m3lab.sim.buildtimes import BuildTimeDistribution, actual_times, expected_times
    from m3lab.structure.loader import load_structure

    ids = RobotIds.default(args.robots)
    fail = parse_failures(args.fail or "", ids)
    nodes = args.robots + (1 if args.missed_placements or args.remove or args.take_away or fail else 0)
    if args.port is not None and args.port + nodes - 1 > 65535:
        raise ConfigError(f"--port {args.port}: {nodes} robots need ports {args.port}..{args.port + nodes - 1}, "
                          "beyond 65535")
    key = load_lab_key()  # checked before any work starts; None: a key for this run only
    structure = load_structure(args.structure)
    dist = BuildTimeDistribution.parse(args.build_time)
    ctx = PlanningContext.of(structure, expected_times(structure, dist))
    plan = make_plan(ctx, args.robots).plan
    k = max(args.speedup, 1e-6)
    durations = {t: d / k for t, d in actual_times(structure, dist, args.seed).items()}
    s = agent_settings(args)
    if args.no_trading:
        s = replace(s, trading=False, split=False)
    faults = faults_from(args, structure)
    if faults.any or fail:
        s = correcting(s)
    if faults.take_away.any:  # a support may go after it was seen: look before every placement
        s = replace(s, check_before_placing=True)
    if fail:  # the liveliness tokens detect a failure: no heartbeats
        s = replace(s, failure=FailureSettings(heartbeats=False))
    take_away = replace(faults.take_away, named=tuple((t, when / k) for t, when in faults.take_away.named))
    retry = replace(s.retry, timeout_s=s.retry.timeout_s / k, max_timeout_s=s.retry.max_timeout_s / k)
    settings = replace(s, retry=retry, stuck_after_s=s.stuck_after_s / k, refused_cooldown_s=s.refused_cooldown_s / k,
                       end_repeat_s=s.end_repeat_s / k, grace_s=max(s.grace_s / k, 0.5))
    base = InspectorSettings()
    inspector = replace(base, bid_timeout_s=base.bid_timeout_s / k, rescan_s=base.rescan_s / k, retry=retry,
                        patrol_s=base.patrol_s / k)
    check_view_outputs(args)
    log = _open_log(args)
    try:
        views = _open_views(args, structure, plan)
    except BaseException:  # the live view could not listen: the log, still empty, is not left behind
        if log is not None:
            log.discard_if_unused()
            log.close()
        raise
    try:
        record = run_team(ctx, plan, durations, settings, base_port=args.port, timeout_s=args.timeout_s,
                          faults=replace(faults, scan_s=faults.scan_s / k, check_s=faults.check_s / k, take_away=take_away),
                          inspector_settings=inspector, seed=args.seed, key=key, sink=_sinks(log, views),
                          fail={r: at / k for r, at in fail.items()})
    except BaseException:
        if log is not None:
            log.close()
        if views is not None:
            views.close()
        raise
    misses = {t: record.failed.count(t) for t in set(record.failed)}
    for _, t in record.taken:  # a tile taken away stands again only if placed once more
        misses[t] = misses.get(t, 0) + 1
    ends = {}
    for placements in record.placements.values():
        for robot, _, end in placements:
            ends[robot] = max(ends.get(robot, 0.0), end)
    result = {"structure": structure.name, "robot_count": args.robots, "tiles": len(ctx.to_build),
              "placed": sum(len(p) for p in record.placements.values()),
              "built_once": all(len(p) == 1 + misses.get(t, 0) for t, p in record.placements.items())
                            and len(record.placements) == len(ctx.to_build),
              "placements_failed": len(record.failed),
              "missing_detected": len(record.inspector.missing_found) if record.inspector else 0,
              "tiles_reawarded": len(record.inspector.awards) if record.inspector else 0,
              **team_fault_summary(record, ids),
              "violations": record.violations, "order_violations": record.order_violations,
              "makespan_wall_s": max(ends.values(), default=0.0),
              "makespan_scaled_s": max(ends.values(), default=0.0) * k,
              "run_id": record.run_id, "messages_accepted": record.intake.accepted,
              "messages_rejected": {kind: n for kind, n in record.intake.rejected.items() if n}}
    if log is not None:
        log.summary(result)
        log.close()
    if views is not None:
        result.update(views.finish(result))
    if args.json:
        print_json(result)
    else:
        print(f"{result['structure']}: {result['placed']}/{result['tiles']} tiles placed by {args.robots} robots over Zenoh, "
              f"built once: {'yes' if result['built_once'] else 'NO'}, violations: {result['violations']}, "
              f"makespan {result['makespan_wall_s']:.2f} s wall = {result['makespan_scaled_s']:.0f} s at full scale")
        if result["messages_rejected"]:
            rejected = ", ".join(f"{n} {kind}" for kind, n in result["messages_rejected"].items())
            print(f"messages rejected and never acted on: {rejected}")
    return 0


def _open_views(args: argparse.Namespace, structure, plan):  # type: ignore[no-untyped-def]
    """The live view, recording and report of the run (m3lab.viz), opened before it starts."""
    if not (args.record or args.report or args.live_view is not None):
        return None
    from m3lab.ids import RobotIds
    from m3lab.viz.from_runlog import plan_order
    from m3lab.viz.views import RunViews

    ids = RobotIds.default(args.robots)
    views = RunViews(structure, ids, record=args.record, report=args.report, live_port=args.live_view,
                     overwrite=args.overwrite, title=f"m3lab team: {structure.name}, {args.robots} robots, "
                                                     f"seed {args.seed}, speedup {args.speedup:g} (wall time)")
    if views.live_port is not None:
        print(f"m3lab team: live view on ws://127.0.0.1:{views.live_port} (open it in the Foxglove app)",
              file=sys.stderr, flush=True)
    views.runlog.start(plan_order(plan, ids))
    return views


def _sinks(log, views):  # type: ignore[no-untyped-def]
    """The run's one sink: the log, the views, both or neither."""
    from m3lab.viz.from_runlog import RunSinks

    if views is None:
        return log
    return RunSinks(log, views.runlog)


def team_fault_summary(record, ids) -> dict:
    """The keys `sim --json` has for take-aways, checks and failures, from a team's record (the
    same summaries, on the team clock: wall seconds), with robot ids as the conventions give them."""
    from m3lab.sim.run import correction_summary, failure_summary

    fail = {r: record.failed_at.get(r, at) for r, at in record.fail_planned.items()}  # when it was, if it was
    failures = failure_summary(record.agents, fail)
    failures["robots_failed"] = [ids.name(r) for r in failures["robots_failed"]]
    return {**correction_summary(record), **failures, "placements_lost": len(record.lost)}


def _open_log(args: argparse.Namespace):
    """The run log, opened before the team starts and written as it goes (None without --log)."""
    from m3lab.cli.commands.sim import run_settings
    from m3lab.sim.runlog import RunLogWriter

    if not args.log:
        return None
    settings = {"runner": "team", **run_settings(args, TEAM_SETTINGS)}
    return RunLogWriter(args.log, settings, overwrite=getattr(args, "overwrite", False))
