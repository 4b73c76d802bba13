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
    paragraph = " ".join(__doc__.strip().split("\n\n", 1)[1].split())
    p = sub.add_parser("demo", help="run the main demo: the paper's Table 5, its printed figures beside m3lab's runs",
                       description=paragraph)
    p.add_argument("--seeds", type=positive_int, default=5, metavar="K", help="seeds per case (default 5)")
    p.add_argument("--plot", metavar="DIR", help="also draw Fig. 5 and the Gantt charts into DIR")
    p.add_argument("--overwrite", action="store_true", help="replace the pictures already in DIR")
    p.set_defaults(func=run)


def run(args: argparse.Namespace) -> int:
    from m3lab.cli.main import main

    argv = ["experiments", "--table", "5", "--seeds", str(args.seeds)]
    if args.plot:
        argv += ["--plot", args.plot] + (["--overwrite"] if args.overwrite else [])
    print("m3lab demo: the paper's Table 5 (section 4, Appendix A): its printed figures beside m3lab's runs.\n")
    return main(argv)
