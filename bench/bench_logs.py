"""Logs that survive a kill: SIGKILL a `sim` and a `team` run with --log at a random moment and
count the lines recovered and the fraction of them that are valid JSON lines of a run log.

    PYTHONPATH=. python bench/bench_logs.py [--trials N]

A line is valid when it parses and passes its declaration (m3lab/schema/runlog.py); a last line
cut in the middle of writing is counted apart (torn), as `m3lab replay` leaves it out.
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

RUNS = {
    "sim": ["sim", "--structure", "cube:12", "--robots", "7", "--loss", "0.2"],
    "team": ["team", "--structure", "cube:4", "--robots", "4", "--speedup", "20"],
}


def kill_one(name: str, argv: list[str], rng: random.Random, tmp: Path) -> tuple[int, int, int, int]:
    """(lines, valid, torn, replay exit code) after a SIGKILL at a random moment."""
    from m3lab.config import validate
    from m3lab.schema.runlog import BodyLine, HeadLine

    log = tmp / f"{name}-{rng.random():.9f}.jsonl"
    proc = subprocess.Popen([sys.executable, "-m", "m3lab.cli.main", *argv, "--log", str(log)],
                            stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
    deadline = time.monotonic() + 60
    while not (log.exists() and log.stat().st_size > 0) and time.monotonic() < deadline and proc.poll() is None:
        time.sleep(0.01)  # the log is opened before the run starts
    time.sleep(rng.uniform(0.0, 1.5))
    proc.send_signal(signal.SIGKILL)
    proc.wait()
    text = log.read_text() if log.exists() else ""
    parts = text.split("\n")
    complete, torn = parts[:-1], 1 if parts[-1] else 0
    valid = 0
    for raw in complete:
        try:
            line = json.loads(raw, parse_constant=lambda c: (_ for _ in ()).throw(ValueError(c)))
            if line["kind"] == "run":
                validate(line, HeadLine, "")
            elif line["kind"] != "summary":
                validate(line, BodyLine, "")
            valid += 1
        except Exception:  # noqa: BLE001 - counted as invalid
            pass
    code = subprocess.run([sys.executable, "-m", "m3lab.cli.main", "replay", str(log)],
                          stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL).returncode
    return len(complete), valid, torn, code


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--trials", type=int, default=5)
    parser.add_argument("--seed", type=int, default=0)
    args = parser.parse_args()
    rng = random.Random(args.seed)
    print(f"load: {os.getloadavg()[0]:.2f} (1 min)")
    with tempfile.TemporaryDirectory() as tmp:
        for name, argv in RUNS.items():
            results = [kill_one(name, argv, rng, Path(tmp)) for _ in range(args.trials)]
            lines = [r[0] for r in results]
            valid = sum(r[1] for r in results) / max(sum(lines), 1)
            codes = sorted({r[3] for r in results})
            print(f"{name:5s} SIGKILL x{args.trials}: lines recovered mean {statistics.mean(lines):.0f} "
                  f"(min {min(lines)}, max {max(lines)}), fraction valid {valid:.3f}, torn last lines "
                  f"{sum(r[2] for r in results)}, replay exit codes {codes}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
