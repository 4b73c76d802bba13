"""`m3lab stop --lab LAB` and `m3lab estop --lab LAB`: end a run on the lab (m3lab.runtime.operator).

stop: each robot finishes the placement in hand and drives to its park pose. estop: each robot
stops its wheels now and its arm holds with the gripper closed; from any machine on the lab's
network that holds the lab key. Both wait for every present robot's Status to confirm.
"""

from __future__ import annotations

import argparse
import sys

from m3lab.cli.argtypes import positive_float
from m3lab.cli.output import print_json, print_table


def register(sub: argparse._SubParsersAction) -> None:
    p = sub.add_parser("stop", help="every robot finishes its placement and parks (waits for each to say so)",
                       description="Sends Stop to every present robot of the lab: it finishes the placement in "
                                   "hand and drives to its park pose. Exit 0 when every robot is at rest (parked, or "
                                   "idle, done, failed or estopped already), 1 naming those that are not within "
                                   "--timeout-s. `m3lab run --resume` goes on.")
    _common(p, 180.0)
    p.set_defaults(func=cmd_stop)
    p = sub.add_parser("estop", help="every robot stops its wheels now, its arm holding (from any machine with the lab key)",
                       description="Publishes Estop on the lab's estop key every 0.1 s until every present robot "
                                   "says estopped: wheels stopped, arm holding with the gripper closed. Exit 0 when "
                                   "all confirm, 1 naming those that did not within --timeout-s.")
    _common(p, 5.0)
    p.set_defaults(func=cmd_estop)


def _common(p: argparse.ArgumentParser, timeout_s: float) -> None:
    p.add_argument("--lab", metavar="FILE", required=True, help="the lab file")
    p.add_argument("--timeout-s", type=positive_float, default=timeout_s, metavar="S",
                   help=f"wait this long for every robot to confirm (default {timeout_s:g})")
    p.add_argument("--json", action="store_true", help="each robot's last state as JSON")


def cmd_stop(args: argparse.Namespace) -> int:
    from m3lab.labconfig import load_lab_config
    from m3lab.runtime.operator import stop_robots

    from m3lab.runtime.operator import AT_REST

    return _report("stop", stop_robots(load_lab_config(args.lab), args.timeout_s), AT_REST, args.json)


def cmd_estop(args: argparse.Namespace) -> int:
    from m3lab.labconfig import load_lab_config
    from m3lab.runtime.operator import estop_robots

    return _report("estop", estop_robots(load_lab_config(args.lab), args.timeout_s), {"estopped"}, args.json)


def _report(command: str, states: dict[str, str], want: set[str] | frozenset[str], as_json: bool) -> int:
    late = [r for r, s in states.items() if s not in want and s != "not present"]
    absent = [r for r, s in states.items() if s == "not present"]
    if as_json:
        print_json({"robots": [{"robot": r, "state": s} for r, s in states.items()],
                    "not_confirmed_ids": late, "not_present_ids": absent})
    else:
        print_table(["robot", "state"], list(states.items()))
    if late:
        print(f"m3lab {command}: not {' or '.join(sorted(want))}: " + ", ".join(f"{r} ({states[r]})" for r in late), file=sys.stderr)
    if absent:
        print(f"m3lab {command}: not present (no `m3lab robot` process): {', '.join(absent)}", file=sys.stderr)
    return 1 if late or not [s for s in states.values() if s in want] else 0
