"""`m3lab sim`: one simulated run of the online node trading, with Appendix A's quantities."""

from __future__ import annotations

import argparse
import sys
from dataclasses import replace
from pathlib import Path
from typing import TYPE_CHECKING

from m3lab.cli.argtypes import nonnegative_float, positive_float, rate_below_one, seed
from m3lab.cli.commands.plan import add_structure_arguments
from m3lab.cli.ids import parse_id_ranges
from m3lab.cli.method_args import add_method_arguments, agent_settings, describe_method
from m3lab.cli.output import print_json
from m3lab.cli.paths import prepare_output
from m3lab.coordinator.reliable import RetrySettings
from m3lab.errors import ConfigError, M3labError

if TYPE_CHECKING:
    from m3lab.coordinator.agent import AgentSettings
    from m3lab.sim.engine import PlacementFaults, RunTrace
    from m3lab.sim.run import SimConfig

ROWS = [
    ("structure_size", "Structure size", "{:.0f}"),
    ("robot_count", "# of robots", "{:.0f}"),
    ("nodes_per_robot_mean", "Ave. # of nodes", "{:.1f}"),
    ("nodes_per_robot_std", "St. Dev. of # of nodes", "{:.2f}"),
    ("nodes_traded", "# of nodes traded", "{:.0f}"),
    ("wait_during_mean", "Ave. wait time during construction (s)", "{:.1f}"),
    ("wait_after_mean", "Ave. wait time after construction (s)", "{:.1f}"),
    ("wait_after_stranded_mean", "  of it, while others still start tiles (s)", "{:.1f}"),
    ("completion_mean", "Ave. completion time (s)", "{:.1f}"),
    ("messages_sent", "# of messages sent", "{:.0f}"),
    ("messages_unacked", "# of messages not acknowledged", "{:.0f}"),
    ("makespan", "Makespan (s)", "{:.1f}"),
    ("lower_bound", "Lower bound max(W/m, L) (s)", "{:.1f}"),
    ("makespan_over_lb", "Makespan / lower bound", "{:.3f}"),
    ("central_list_makespan", "Ideal central list schedule (s)", "{:.1f}"),
    ("acks_sent", "Acknowledgements", "{:.0f}"),
    ("retransmissions", "Retransmissions", "{:.0f}"),
    ("broadcasts", "Start/end broadcasts and relays", "{:.0f}"),
    ("violations", "Placements before their supports", "{:.0f}"),
]
CORRECTION_ROWS = [
    ("placements_failed", "Placements that left no tile", "{:.0f}"),
    ("missing_detected", "Missing tiles found by the scanning robot", "{:.0f}"),
    ("tiles_reawarded", "Missing tiles auctioned and awarded", "{:.0f}"),
    ("error_correction_messages", "Error-correction messages (types 11-15)", "{:.0f}"),
]


def register(sub: argparse._SubParsersAction) -> None:
    p = sub.add_parser("sim", help="simulate the online node trading (sections 3.2 and 4)",
                       description="Runs one agent per robot over an in-memory network in simulated time "
                                   "and prints the quantities of the paper's Appendix A.")
    p.set_defaults(func=run_sim)
    p.defer(_add_arguments)


def _add_arguments(p: argparse.ArgumentParser) -> None:
    from m3lab.sim.network import NetworkSettings

    add_structure_arguments(p)
    p.add_argument("--seed", type=seed, default=0, help="seed of the build-time draws and the network (default 0)")
    p.add_argument("--loss", type=rate_below_one, default=0.0, help="probability that a message is lost")
    p.add_argument("--duplication", type=rate_below_one, default=0.0, help="probability that a message arrives twice")
    p.add_argument("--latency", type=nonnegative_float, default=NetworkSettings.latency_s, help="network latency, s")
    p.add_argument("--jitter", type=nonnegative_float, default=NetworkSettings.jitter_s, help="uniform extra latency, s")
    p.add_argument("--partition", default="", metavar="IDS|IDS@T1-T2",
                   help="cut the team into groups from T1 to T2 (s), then heal, like 1,2,3|4,5,6,7@100-160; several "
                        "separated by ';'; a robot in no group (the scanning robot unless named) reaches everyone")
    p.add_argument("--no-trading", action="store_true", help="follow the preplanned order, no trades")
    add_method_arguments(p)
    p.add_argument("--trigger", choices=("average", "max"), default="average",
                   help="trade when below the N1 average (the paper, default) or below the busiest N1 neighbour")
    p.add_argument("--trigger-factor", type=nonnegative_float, default=2.0, metavar="K",
                   help="... by at least K mean build times (default 2, the paper's)")
    retry = RetrySettings()
    p.add_argument("--rto", type=positive_float, default=retry.timeout_s, metavar="S",
                   help=f"first retransmission timeout, s (default {retry.timeout_s:g})")
    p.add_argument("--rto-max", type=positive_float, default=retry.max_timeout_s, metavar="S",
                   help=f"bound of the doubling timeout, s (default {retry.max_timeout_s:g})")
    add_fault_arguments(p)
    add_failure_arguments(p)
    p.add_argument("--log", metavar="FILE.jsonl",
                   help="write the run's settings, every delivered message and every placement, one JSON object "
                        "a line (`m3lab replay FILE` reads it and can run it again)")
    p.add_argument("--plot", metavar="FILE.png", help="draw the run's Gantt chart: every placement on its robot's row")
    add_view_arguments(p)
    p.add_argument("--overwrite", action="store_true",
                   help="replace the --log, --plot, --record and --report files if they exist")
    p.add_argument("--json", action="store_true", help="machine-readable output")


def add_view_arguments(p: argparse.ArgumentParser) -> None:
    p.add_argument("--record", metavar="FILE.mcap",
                   help="record the run for Foxglove: the tiles as a 3D scene by state, each robot's state, "
                        "every message (m3lab.viz; docs/viz.md)")
    p.add_argument("--report", metavar="FILE.html",
                   help="write the run's report: a timeline per robot, the floor, the allocation (Tables 2 and 3), "
                        "the placement times (Table 4), one self-contained HTML file")


#: the options of `m3lab sim` that decide a run; a run log records them, and replay reuses them
RUN_SETTINGS = ("structure", "robots", "build_time", "seed", "loss", "duplication", "latency", "jitter", "partition",
                "no_trading", "method", "split", "built_batch", "trigger", "trigger_factor", "rto", "rto_max",
                "missed_placements", "remove", "take_away", "sensing_undetermined", "sensing_false_missing",
                "perception", "scan_s", "fail", "heartbeat_s", "failure_after_s")


#: settings added since logs were first written, with the value that reproduces a log without them
#: (no partition, no take-away, the truth for scans)
ADDED_SETTINGS = {"partition": "", "take_away": "", "sensing_undetermined": 0.0, "sensing_false_missing": 0.0,
                  "perception": "model", "fail": "", "heartbeat_s": 2.0, "failure_after_s": 30.0}


def run_settings(args: argparse.Namespace, keys: tuple[str, ...] = RUN_SETTINGS) -> dict:
    """The run-deciding options, with a structure file's path made absolute so a log replays anywhere."""
    settings = {key: getattr(args, key) for key in keys}
    if Path(args.structure).is_file():
        settings["structure"] = str(Path(args.structure).resolve())
    return settings


def run_sim(args: argparse.Namespace) -> int:
    from m3lab.sim.results import public_result
    from m3lab.sim.runlog import RunLogWriter

    if args.plot:
        if Path(args.plot).suffix.lower() != ".png":
            raise ConfigError(f"--plot {args.plot}: the Gantt chart is a PNG file, name it FILE.png")
        prepare_output(args.plot, overwrite=args.overwrite, flag="--plot")
    check_view_outputs(args)
    log = RunLogWriter(args.log, run_settings(args), overwrite=args.overwrite) if args.log else None
    try:
        cfg, result, trace = simulate_from(args, record_log=bool(args.record or args.report), sink=log)
        if log is not None:
            log.summary(result)
    except M3labError:
        if log is not None:
            log.discard_if_unused()
        raise
    finally:
        if log is not None:
            log.close()
    written = show_sim_run(args, cfg, result, trace)
    result = {**public_result(result), **written}
    if args.plot:
        from m3lab.sim.plots import gantt, gantt_bars

        mode = "no trading" if args.no_trading else describe_method(cfg.agent)
        gantt(gantt_bars(trace), args.robots, f"{result['structure']}, {args.robots} robots, seed {args.seed}, {mode}",
              Path(args.plot))
    if args.json:
        print_json(result)
        return 0
    mode = "no trading" if args.no_trading else describe_method(cfg.agent)
    print(f"{result['structure']}, {args.robots} robots, seed {args.seed}, {mode}, loss {args.loss:g}")
    rows = ROWS + (CORRECTION_ROWS if cfg.agent.error_correction else [])
    width = max(len(label) for _, label, _ in rows)
    for key, label, fmt in rows:
        print(f"  {label.ljust(width)}  {fmt.format(result[key])}")
    print(f"  {'Every tile built once'.ljust(width)}  {'yes' if result['built_once'] else 'NO'}")
    print(f"  {'Simulated / wall time'.ljust(width)}  {result['makespan'] / max(result['sim_wall_s'], 1e-9):.0f}x")
    if args.plot:
        print(f"drew {args.plot}", file=sys.stderr)
    for key in ("recording", "report"):
        if key in result:
            print(f"wrote the {key} {result[key]}", file=sys.stderr)
    return 0


def check_view_outputs(args: argparse.Namespace) -> None:
    """--record FILE.mcap and --report FILE.html, checked before any work starts."""
    for flag, path, suffix in (("--record", getattr(args, "record", None), ".mcap"),
                               ("--report", getattr(args, "report", None), ".html")):
        if path:
            if Path(path).suffix.lower() != suffix:
                raise ConfigError(f"{flag} {path}: name it FILE{suffix}")
            prepare_output(path, overwrite=args.overwrite, flag=flag)


def show_sim_run(args: argparse.Namespace, cfg: SimConfig, result: dict, trace: RunTrace) -> dict[str, str]:
    """The finished run's --record and --report (m3lab.viz), written; their paths by name."""
    if not (getattr(args, "record", None) or getattr(args, "report", None)):
        return {}
    from m3lab.ids import RobotIds
    from m3lab.sim.results import public_result
    from m3lab.sim.run import prepare
    from m3lab.structure.loader import load_structure
    from m3lab.viz.from_runlog import feed_sim_run
    from m3lab.viz.views import RunViews

    structure = load_structure(args.structure)
    views = RunViews(structure, RobotIds.default(args.robots), record=args.record, report=args.report,
                     overwrite=args.overwrite,
                     title=f"m3lab sim: {result['structure']}, {args.robots} robots, seed {args.seed}")
    with views:
        feed_sim_run(views.runlog, run_settings(args), result, trace, prepare(structure, cfg)[1], cfg.faults, cfg.seed)
        return views.finish(public_result(result))


def add_failure_arguments(p: argparse.ArgumentParser) -> None:
    from m3lab.coordinator.failure import FailureSettings

    p.add_argument("--fail", default="", metavar="R@T,...",
                   help="assembly robot R (its id) goes silent at time T (s) and the placement it was making is "
                        "lost; its neighbours detect it by heartbeat and the scanning robot auctions its unbuilt "
                        "tiles (turns on error correction). The scanning robot's "
                        "failure is out of scope")
    p.add_argument("--heartbeat-s", type=positive_float, default=FailureSettings.heartbeat_s, metavar="S",
                   help=f"with --fail: each robot's heartbeat period, s (default {FailureSettings.heartbeat_s:g})")
    p.add_argument("--failure-after-s", type=positive_float, default=FailureSettings.failure_after_s, metavar="S",
                   help="with --fail: a peer silent this long is declared failed, s "
                        f"(default {FailureSettings.failure_after_s:g})")


def with_failures(cfg: SimConfig, args: argparse.Namespace) -> SimConfig:
    """--fail: the robots that go silent, heartbeats in the agents, and error correction, which
    auctions a failed robot's tiles."""
    from m3lab.coordinator.failure import FailureSettings, parse_failures
    from m3lab.ids import RobotIds

    fail = parse_failures(getattr(args, "fail", "") or "", RobotIds.default(args.robots))
    if not fail:
        return cfg
    heartbeat = getattr(args, "heartbeat_s", FailureSettings.heartbeat_s)
    after = getattr(args, "failure_after_s", FailureSettings.failure_after_s)
    if not after > heartbeat:
        raise ConfigError(f"--failure-after-s {after:g}: must be longer than --heartbeat-s {heartbeat:g} "
                          "(several heartbeats)")
    agent = replace(correcting(cfg.agent), failure=FailureSettings(heartbeat, after))
    return replace(cfg, agent=agent, fail=fail)


def with_faults(cfg: SimConfig, structure, args: argparse.Namespace) -> SimConfig:
    """Missed placements from --missed-placements / --remove turn on the error correction of section 3.5."""
    faults = faults_from(args, structure)
    if not faults.any:
        return cfg
    agent = correcting(cfg.agent)
    if faults.take_away.any:  # a support may go after it was seen: look before every placement
        agent = replace(agent, check_before_placing=True)
    return replace(cfg, agent=agent, faults=faults)


def correcting(settings: AgentSettings) -> AgentSettings:
    """The agents' settings with error correction on, with or without node trading
    (m3lab.coordinator.correction says how the two run together)."""
    return replace(settings, error_correction=True)


def add_fault_arguments(p: argparse.ArgumentParser) -> None:
    from m3lab.sim.engine import PlacementFaults
    from m3lab.sim.sensing import SensingModel

    p.add_argument("--missed-placements", type=rate_below_one, default=0.0, metavar="P",
                   help="error correction (section 3.5): each placement leaves no tile with probability P; the "
                        "scanning robot finds it and auctions it")
    p.add_argument("--remove", default="", metavar="IDS",
                   help="error correction: the first placements of these tiles leave nothing, like 7,4,5")
    p.add_argument("--take-away", default="", metavar="ID@T,...|random:N",
                   help="error correction: the world takes tile ID away at the first moment from time T (s) on at "
                        "which it stands with nothing on it; random:N takes N such tiles at random times (from the "
                        "seed). The scanning robot patrols and finds them; robots look before every placement")
    p.add_argument("--sensing-undetermined", type=rate_below_one, default=SensingModel.undetermined, metavar="P",
                   help="error correction: the simulated inspection leaves a tile undetermined with probability P "
                        f"(default {SensingModel.undetermined:g}, the 95 %% bound of bench_inspect's 0 of 203)")
    p.add_argument("--sensing-false-missing", type=rate_below_one, default=SensingModel.false_missing, metavar="P",
                   help="error correction: ... calls a standing tile missing with probability P "
                        f"(default {SensingModel.false_missing:g}, the 95 %% bound of bench_inspect's 0 of 188); "
                        "a false 'present' is held at 0")
    p.add_argument("--perception", choices=("model", "render"), default="model",
                   help="error correction: the scanning robot answers from the sensing model (default), or "
                        "render: the real inspection on rendered views (not available in the simulator; says why)")
    p.add_argument("--scan-s", type=positive_float, default=PlacementFaults.scan_s, metavar="S",
                   help=f"the scanning robot's time to inspect reported tiles, s (default {PlacementFaults.scan_s:g})")


def faults_from(args: argparse.Namespace, structure) -> PlacementFaults:
    """The missed placements that --missed-placements, --remove and --scan-s ask for, checked."""
    from m3lab.sim.engine import PlacementFaults
    from m3lab.sim.sensing import SensingModel
    from m3lab.sim.takeaway import TakeAwaySpec

    probability_ = getattr(args, "missed_placements", 0.0) or 0.0
    remove = parse_id_ranges(getattr(args, "remove", "") or "", "--remove")
    unknown = sorted(set(remove) - set(structure.tiles))
    if unknown:
        raise ConfigError(f"--remove {unknown}: not tiles of {structure.name!r}")
    prebuilt = sorted(set(remove) & set(structure.prebuilt))
    if prebuilt:
        raise ConfigError(f"--remove {prebuilt}: placed beforehand, never by a robot")
    scan_s = getattr(args, "scan_s", PlacementFaults.scan_s)
    if not scan_s > 0:
        raise ConfigError(f"--scan-s {scan_s}: must be a positive number of seconds")
    take_away = TakeAwaySpec.parse(getattr(args, "take_away", "") or "", structure)
    if getattr(args, "perception", "model") == "render":
        raise ConfigError(RENDER_REFUSED)
    sensing = SensingModel(getattr(args, "sensing_undetermined", SensingModel.undetermined),
                           getattr(args, "sensing_false_missing", SensingModel.false_missing))
    return PlacementFaults(probability_, frozenset(remove), scan_s, take_away, sensing=sensing)


#: why --perception render is refused in the simulator (measured, README "Inspection and error correction")
RENDER_REFUSED = (
    "--perception render: the real inspection on rendered views is not run inside the simulator: it takes "
    "0.64 s of wall time per view (median, bench_inspect), six views a scan, and a 125-tile run makes 100-200 "
    "scans, so one run would take 6-13 minutes against the simulator's 2000x-real-time bar; run it on saved "
    "views with `m3lab inspect simulate` and `m3lab inspect views` instead")


def simulate_from(args: argparse.Namespace, record_log: bool = False, sink=None) -> tuple[SimConfig, dict, RunTrace]:
    """One run from `m3lab sim`'s options (also what `m3lab replay` runs again); `sink` (a
    RunLogWriter) gets the run's lines as they happen."""
    from m3lab.ids import RobotIds
    from m3lab.sim.buildtimes import BuildTimeDistribution
    from m3lab.sim.network import NetworkSettings, parse_partitions
    from m3lab.sim.run import SimConfig, no_trading, run
    from m3lab.structure.loader import load_structure

    structure = load_structure(args.structure)
    cfg = SimConfig(robots=args.robots, seed=args.seed, distribution=BuildTimeDistribution.parse(args.build_time),
                    network=NetworkSettings(args.latency, args.jitter, args.loss, args.duplication,
                                            parse_partitions(getattr(args, "partition", ""), RobotIds.default(args.robots))))
    if args.rto <= 0 or args.rto_max < args.rto:
        raise ConfigError(f"--rto {args.rto} / --rto-max {args.rto_max}: need 0 < rto <= rto-max")
    cfg.agent = replace(agent_settings(args), compare_with=args.trigger, below_average_factor=args.trigger_factor,
                        retry=replace(cfg.agent.retry, timeout_s=args.rto, max_timeout_s=args.rto_max))
    if args.no_trading:
        cfg = no_trading(cfg)
    cfg = with_faults(cfg, structure, args)
    cfg = with_failures(cfg, args)
    result, trace = run(structure, cfg, record_log=record_log, sink=sink)
    return cfg, result, trace
