"""`m3lab robot --lab LAB --robot ID`: run one robot of the lab on its own machine (m3lab.runtime.robot).

It runs until a signal ends it (SIGINT, SIGTERM, SIGHUP: the devices are made safe first, exit
130 or 128 + N); bad input (the lab file, the robot id, no motion allowed, no lab key) is one
line and exit 2 before any device opens.
"""

from __future__ import annotations

import argparse

from m3lab.cli.argtypes import finite_float, positive_float


def register(sub: argparse._SubParsersAction) -> None:
    text = ("run one robot of the lab: open its devices, join the lab's Zenoh network (liveliness, status, the "
            "operator's Assign/Start/Stop and every estop), and build its part of each run with the coordinator's "
            "agent (an assembly robot) or inspector (the scanning robot) on the real behaviours; poses from the "
            "overhead cameras; approach zones reserved over the network; devices made safe on every exit it can catch")
    p = sub.add_parser("robot", help="run one robot of the lab (its devices, agent and behaviours) until stopped",
                       description=text)
    p.add_argument("--lab", metavar="FILE", required=True, help="the lab file (robots, caches, park poses, structure "
                                                                 "pose, network, allow_motion)")
    p.add_argument("--robot", metavar="ID", required=True, help="this robot's id in the lab file")
    p.add_argument("--deadman-s", type=positive_float, default=10.0, metavar="S",
                   help="make the devices safe when no peer, or no pose once the cameras gave one, has been heard "
                        "for this long in a run (default 10)")
    p.add_argument("--base-top-z-m", type=finite_float, default=0.05, metavar="M",
                   help="height of the structure base's top in base_link, m (default 0.05)")
    p.add_argument("--listen", action="append", default=[], metavar="ENDPOINT",
                   help="a Zenoh endpoint to listen on, e.g. tcp/0.0.0.0:7448 (repeatable; default: Zenoh's own)")
    p.set_defaults(func=cmd_robot)


def cmd_robot(args: argparse.Namespace) -> int:
    from m3lab.runtime.robot import RobotSettings, run_robot

    run_robot(args.lab, args.robot, RobotSettings(deadman_s=args.deadman_s, base_top_z_m=args.base_top_z_m,
                                                  listen=tuple(args.listen)))
    return 0
