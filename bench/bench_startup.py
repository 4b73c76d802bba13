"""`m3lab --help` start-up time: wall and CPU time of a fresh interpreter, median of N runs, with
the machine's load (CPU time is what a busy shared machine distorts least). Also which heavy
libraries building the parser imports (none is the aim: docs/conventions.md, fast startup).

    .venv/bin/python bench/bench_startup.py [--runs 10] [--tree DIR]

`--tree DIR` times another checkout (e.g. an older commit exported with `git archive`).
"""

from __future__ import annotations

import argparse
import os
import resource
import statistics
import subprocess
import sys
import time
from pathlib import Path

REPO = Path(__file__).resolve().parents[1]
HEAVY = ("numpy", "matplotlib", "cv2", "open3d", "zenoh", "networkx", "statemachine", "scipy", "freenect", "ray")


def run_once(argv: list[str], tree: Path) -> tuple[float, float]:
    """Wall and CPU (user + sys) seconds of one child process."""
    env = {**os.environ, "PYTHONPATH": str(tree)}
    before = resource.getrusage(resource.RUSAGE_CHILDREN)
    t0 = time.perf_counter()
    subprocess.run(argv, cwd="/", env=env, stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL, check=True)
    wall = time.perf_counter() - t0
    after = resource.getrusage(resource.RUSAGE_CHILDREN)
    return wall, (after.ru_utime - before.ru_utime) + (after.ru_stime - before.ru_stime)


def heavy_imported(tree: Path) -> list[str]:
    code = ("import sys\nfrom m3lab.cli.main import build_parser\nbuild_parser()\n"
            f"print(' '.join(h for h in {HEAVY!r} if h in sys.modules))")
    out = subprocess.run([sys.executable, "-c", code], cwd="/", env={**os.environ, "PYTHONPATH": str(tree)},
                         capture_output=True, text=True, check=True)
    return out.stdout.split()


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--runs", type=int, default=10, help="runs per figure (default 10)")
    parser.add_argument("--tree", type=Path, default=REPO, help="the checkout to time (default: this one)")
    args = parser.parse_args()
    cases = {"python -c pass": [sys.executable, "-c", "pass"],
             "m3lab --help": [sys.executable, "-m", "m3lab.cli.main", "--help"]}
    print(f"load average {os.getloadavg()[0]:.1f} on {os.cpu_count()} cores; tree {args.tree}; {args.runs} runs")
    for label, argv in cases.items():
        runs = [run_once(argv, args.tree) for _ in range(args.runs)]
        wall, cpu = statistics.median(r[0] for r in runs), statistics.median(r[1] for r in runs)
        print(f"  {label:15s} wall median {wall:.3f} s (min {min(r[0] for r in runs):.3f}), "
              f"CPU median {cpu:.3f} s")
    print(f"  heavy libraries imported by build_parser: {', '.join(heavy_imported(args.tree)) or 'none'}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
