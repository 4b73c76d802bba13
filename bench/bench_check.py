"""Benchmark of `m3lab check`: wall time for a whole simulated lab (2 assembly robots + the scanner).

Run: .venv/bin/python bench/bench_check.py [--runs N] [--json]

The lab's devices (m3lab.mocks.lab_devices.SimulatedLab: 7 serial pty simulators, a fakenect
recording, one overhead camera's image of the robots' tags) are served by this process; each
run starts `m3lab check --lab LAB` as its own process, as an operator would, and times it from
start to exit (start-up and imports included); `m3lab --version` is timed as the start-up every command
pays. The probes alone (`check_lab` in this process,
devices opened, read and closed) are timed too. Figures: median, min and max over the runs,
with the load before and after (the machine is shared).
"""

from __future__ import annotations

import argparse
import json
import os
import statistics
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import cv2

from m3lab.labconfig import load_lab_config
from m3lab.mocks.lab_devices import SimulatedLab
from m3lab.runtime.check import check_lab, not_answering

CLI = [sys.executable, "-m", "m3lab.cli.main"]
TAGS = Path(__file__).resolve().parents[2] / "shared" / "tags"


def tag_images() -> dict:
    folder = TAGS if TAGS.is_dir() else Path("/work/shared/tags")
    return {int(p.stem.split("_")[-1]): cv2.imread(str(p), cv2.IMREAD_GRAYSCALE) for p in folder.glob("tag36_11_*.png")}


def summary(values: list[float]) -> dict[str, float]:
    return {"median_s": statistics.median(values), "min_s": min(values), "max_s": max(values)}


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--runs", type=int, default=5)
    parser.add_argument("--json", action="store_true")
    args = parser.parse_args()
    load_before = os.getloadavg()[0]
    with tempfile.TemporaryDirectory() as folder, SimulatedLab(Path(folder), tag_images()) as lab:
        path = lab.write()
        config = load_lab_config(path)
        command, probes, startup = [], [], []
        devices = 0
        for _ in range(args.runs):
            t0 = time.perf_counter()
            done = subprocess.run([*CLI, "check", "--lab", str(path), "--json"], capture_output=True, text=True)
            command.append(time.perf_counter() - t0)
            if done.returncode != 0:
                print(done.stderr, file=sys.stderr)
                return 1
            devices = len(json.loads(done.stdout)["devices"])
        for _ in range(args.runs):  # what every m3lab command pays before it starts: the baseline
            t0 = time.perf_counter()
            subprocess.run([*CLI, "--version"], capture_output=True, check=True)
            startup.append(time.perf_counter() - t0)
        check_lab(config)  # imports done once, as in the command
        for _ in range(args.runs):
            t0 = time.perf_counter()
            reports = check_lab(config)
            probes.append(time.perf_counter() - t0)
            assert not not_answering(reports)
    result = {"devices": devices, "runs": args.runs, "command": summary(command), "probes": summary(probes),
              "startup": summary(startup),
              "load_before": load_before, "load_after": os.getloadavg()[0], "cores": os.cpu_count()}
    if args.json:
        print(json.dumps(result, indent=2))
    else:
        c, p, b = result["command"], result["probes"], result["startup"]
        print(f"m3lab check, whole simulated lab ({devices} devices: 2 assembly robots + scanner + 1 camera), "
              f"{args.runs} runs, load {load_before:.1f} -> {result['load_after']:.1f} on {os.cpu_count()} cores")
        print(f"  the command (process start to exit): median {c['median_s']:.2f} s (min {c['min_s']:.2f}, max {c['max_s']:.2f})")
        print(f"  m3lab --version (start-up alone):     median {b['median_s']:.2f} s (min {b['min_s']:.2f}, max {b['max_s']:.2f})")
        print(f"  the probes alone (open, read, close):  median {p['median_s']:.3f} s (min {p['min_s']:.3f}, max {p['max_s']:.3f})")
    return 0


if __name__ == "__main__":
    sys.exit(main())
