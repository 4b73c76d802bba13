"""Logs that survive a kill: SIGKILL a `sim`, a `team` and a `behave` run with --log at a random
moment of the run and count the lines recovered and the fraction of them that are valid JSON lines.

    PYTHONPATH=. python bench/bench_logs.py [--trials N]

A run log's line is valid when it parses and passes its declaration (m3lab/schema/runlog.py); a
behaviour log's when it parses and has its keys. A last line cut in the middle of writing is counted
apart (torn), as `m3lab replay` leaves it out. The moment of the kill is uniform over the run's own
duration, measured first by running it to the end. `behave patrol` runs on `m3lab fake robot`.
"""

from __future__ import annotations

import argparse
import json
import os
import random
import signal
import statistics
import subprocess
import sys
import tempfile
import time
from pathlib import Path

CLI = [sys.executable, "-m", "m3lab.cli.main"]
RUNS = {
    "sim": ["sim", "--structure", "cube:12", "--robots", "7", "--loss", "0.2"],
    "team": ["team", "--structure", "cube:4", "--robots", "4", "--speedup", "20"],
    "behave": ["behave", "patrol", "--create", "{create}", "--start", "1.2,0,0", "--centre", "2.2,0", "--views", "3",
               "--radius-m", "1.0"],
}
BEHAVIOUR_KEYS = {"t", "machine", "event"}


def run_once(argv: list[str], log: Path, kill_after_s: float | None) -> float:
    """Run `argv --log log`; SIGKILL it `kill_after_s` after the log appears. Returns the seconds
    from the log's appearance to the end (or the kill)."""
    fake = None
    if "{create}" in argv:
        fake = subprocess.Popen([*CLI, "fake", "robot", "--start=1.2,0,0"], stdout=subprocess.PIPE,
                                stderr=subprocess.DEVNULL, text=True)
        create = json.loads(fake.stdout.readline())["create"]
        argv = [a.replace("{create}", create) for a in argv]
    try:
        env = {**os.environ, "M3LAB_ALLOW_MOTION": "1"}  # the behaviour drives the fake robot's Create
        proc = subprocess.Popen([*CLI, *argv, "--log", str(log)], stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL,
                                env=env)
        deadline = time.monotonic() + 120
        while not log.exists() and time.monotonic() < deadline and proc.poll() is None:
            time.sleep(0.005)  # the log is opened before the run starts
        t0 = time.monotonic()
        if kill_after_s is None:
            proc.wait()
        else:
            try:
                proc.wait(kill_after_s)
            except subprocess.TimeoutExpired:
                proc.send_signal(signal.SIGKILL)
                proc.wait()
        return time.monotonic() - t0
    finally:
        if fake is not None:
            fake.terminate()
            try:
                fake.wait(10)
            except subprocess.TimeoutExpired:
                fake.kill()
                fake.wait()


def kill_one(name: str, argv: list[str], duration_s: float, rng: random.Random, tmp: Path) -> tuple[int, int, int, int]:
    """(lines, valid, torn, replay exit code or -1) after a SIGKILL at a random moment of the run."""
    log = tmp / f"{name}-{rng.random():.9f}.jsonl"
    run_once(argv, log, rng.uniform(0.0, duration_s))
    text = log.read_text() if log.exists() else ""
    parts = text.split("\n")
    complete, torn = parts[:-1], 1 if parts[-1] else 0
    valid = sum(1 for raw in complete if _valid(name, raw))
    code = -1
    if name != "behave":
        code = subprocess.run([*CLI, "replay", str(log)], stdout=subprocess.DEVNULL,
                              stderr=subprocess.DEVNULL).returncode
    return len(complete), valid, torn, code


def _valid(name: str, raw: str) -> bool:
    from m3lab.config import validate
    from m3lab.errors import ConfigError
    from m3lab.schema.runlog import BodyLine, HeadLine

    try:
        line = json.loads(raw)  # NaN parses here, and fails the allow_nan=False check below
        if name == "behave":
            return isinstance(line, dict) and BEHAVIOUR_KEYS <= set(line)
        if line["kind"] == "run":
            validate(line, HeadLine, "")
        elif line["kind"] != "summary":
            validate(line, BodyLine, "")
        return json.dumps(line, allow_nan=False) is not None
    except (ValueError, KeyError, TypeError, ConfigError):
        return False


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--trials", type=int, default=5)
    parser.add_argument("--seed", type=int, default=0)
    parser.add_argument("--only", choices=tuple(RUNS), action="append", help="run only these (repeatable)")
    args = parser.parse_args()
    rng = random.Random(args.seed)
    print(f"load: {os.getloadavg()[0]:.2f} (1 min)")
    with tempfile.TemporaryDirectory() as tmp:
        for name, argv in RUNS.items():
            if args.only and name not in args.only:
                continue
            duration = run_once(argv, Path(tmp) / f"{name}-full.jsonl", None)
            results = [kill_one(name, argv, duration, rng, Path(tmp)) for _ in range(args.trials)]
            lines = [r[0] for r in results]
            valid = sum(r[1] for r in results) / max(sum(lines), 1)
            codes = sorted({r[3] for r in results})
            print(f"{name:6s} ({duration:.1f} s run) SIGKILL x{args.trials}: lines recovered mean {statistics.mean(lines):.0f} "
                  f"(min {min(lines)}, max {max(lines)}), fraction valid {valid:.3f}, torn last lines "
                  f"{sum(r[2] for r in results)}, replay exit codes {codes if name != 'behave' else '-'}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
