"""The flags of every command that runs a sweep of independent runs: --workers N and --ray ADDRESS.

They are handed to `m3lab.sim.pool.map_runs`; the results do not depend on them.
"""

from __future__ import annotations

import argparse

from m3lab.cli.argtypes import positive_int


def add_sweep_flags(parser: argparse.ArgumentParser) -> None:
    parser.add_argument("--workers", type=positive_int, metavar="N",
                        help="worker processes for the runs (default: one per CPU; 1 runs them in this process); "
                        "with --ray 'local', the CPUs of the local Ray instance")
    parser.add_argument("--ray", metavar="ADDRESS",
                        help="run on a Ray cluster instead: 'local' starts one here, 'auto' or ray://HOST:PORT joins "
                        "one (needs pip install 'm3lab[ray]')")


def sweep_options(args: argparse.Namespace) -> dict:
    """The keyword arguments of map_runs (and of the sweeps built on it) that the flags set."""
    return {"workers": args.workers, "ray_address": args.ray}
