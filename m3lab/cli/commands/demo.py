"""`m3lab demo`: the main demo on the built-in simulated testbed.

Until the full testbed demo (simulated devices under the behaviours) exists, the demo is the
paper's Table 5 experiment: cubes of 27 to 512 tiles built by seven simulated robots with the
online node trading: the paper's method and m3lab's (splits, placements told two at a time),
printed beside the paper's own figures.
"""

from __future__ import annotations

import argparse

from m3lab.cli.argtypes import positive_int


def register(sub: argparse._SubParsersAction) -> None:
    p = sub.add_parser("demo", help="run the main demo: the paper's Table 5 beside ours",
                       description=__doc__.strip().splitlines()[2])
    p.add_argument("--seeds", type=positive_int, default=5, metavar="K", help="seeds per case (default 5)")
    p.add_argument("--plot", metavar="DIR", help="also write Fig. 5 and a Gantt chart into DIR")
    p.set_defaults(func=run)


def run(args: argparse.Namespace) -> int:
    from m3lab.cli.main import main

    argv = ["experiments", "--table", "5", "--seeds", str(args.seeds)]
    if args.plot:
        argv += ["--plot", args.plot, "--overwrite"]
    print("m3lab demo: the paper's Table 5 (section 4, Appendix A), ours beside the paper's.\n")
    return main(argv)
