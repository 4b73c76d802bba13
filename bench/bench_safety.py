"""Benchmark of the fail-safe exits: time from a signal to the wheels' stop command, at the Create.

Run: .venv/bin/python bench/bench_safety.py [--runs N] [--signal TERM|INT|HUP] [--json]

Each run serves a simulated robot (`m3lab.mocks.fake_robot`) in this process, starts a real
`m3lab behave cycle` process on its ports, waits until the Create's wheels turn and another
0.3 s, sends the signal, and takes from the simulator's side when Drive Direct (0, 0) and then
Start (passive) arrived. Times are from just before `kill()` to the command's last byte being
parsed by the simulator; the figure is the median over the runs, with min and max.
"""

from __future__ import annotations

import argparse
import json
import os
import signal
import statistics
import subprocess
import sys
import time

from m3lab.drivers.create_oi import codec
from m3lab.mocks.fake_robot import FakeRobot

CLI = [sys.executable, "-m", "m3lab.cli.main"]
START = (0.3, 0.75, 0.15)
STOP = codec.drive_direct(0, 0)
PASSIVE = codec.start()


def one_run(sig: signal.Signals) -> dict:
    robot = FakeRobot.build(start=START)
    stamped: list[tuple[float, bytes]] = []
    execute = robot.create._execute

    def timed(command: bytes, now: float) -> bytes:
        stamped.append((time.monotonic(), command))
        return execute(command, now)

    robot.create._execute = timed  # type: ignore[method-assign]
    with robot:
        paths = robot.paths
        proc = subprocess.Popen([*CLI, "behave", "cycle", "--create", paths["create"], "--urg", paths["urg"],
                                 "--arm", paths["arm"], "--start", ",".join(map(str, START))],
                                stdout=subprocess.DEVNULL, stderr=subprocess.PIPE, text=True,
                                env={**os.environ, "M3LAB_ALLOW_MOTION": "1"})
        try:
            deadline = time.monotonic() + 60
            while not any(abs(w) > 1.0 for w in robot.create.wheel_mm_s):
                if proc.poll() is not None or time.monotonic() > deadline:
                    raise RuntimeError(f"the cycle never drove: {proc.stderr.read() if proc.stderr else ''}")
                time.sleep(0.01)
            time.sleep(0.3)
            t_kill = time.monotonic()
            proc.send_signal(sig)
            proc.communicate(timeout=20)
            t_exit = time.monotonic()
        finally:
            if proc.poll() is None:
                proc.kill()
        time.sleep(0.1)
    after = [(t, c) for t, c in stamped if t >= t_kill]
    stop_t = next(t for t, c in after if c == STOP)
    passive_t = next(t for t, c in after if c == PASSIVE and t >= stop_t)
    moved_after = [c for t, c in after if c[0] in (codec.Opcode.DRIVE, codec.Opcode.DRIVE_DIRECT) and c != STOP]
    return {"stop_s": stop_t - t_kill, "passive_s": passive_t - t_kill, "exit_s": t_exit - t_kill,
            "motion_commands_after_stop": len(moved_after), "exit_code": proc.returncode}


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--runs", type=int, default=10)
    parser.add_argument("--signal", choices=("TERM", "INT", "HUP"), default="TERM")
    parser.add_argument("--json", action="store_true")
    args = parser.parse_args()
    sig = signal.Signals[f"SIG{args.signal}"]
    runs = [one_run(sig) for _ in range(args.runs)]

    def summary(key: str) -> dict:
        values = [r[key] for r in runs]
        return {"median_ms": 1e3 * statistics.median(values), "min_ms": 1e3 * min(values),
                "max_ms": 1e3 * max(values)}

    result = {"signal": sig.name, "runs": args.runs, "load": os.getloadavg(),
              "signal_to_stop": summary("stop_s"), "signal_to_passive": summary("passive_s"),
              "signal_to_exit": summary("exit_s"),
              "motion_commands_after_stop": sum(r["motion_commands_after_stop"] for r in runs),
              "exit_codes": sorted({r["exit_code"] for r in runs})}
    if args.json:
        print(json.dumps(result, indent=2))
        return
    print(f"{sig.name} mid-drive on `m3lab behave cycle`, {args.runs} runs (load {result['load'][0]:.2f}):")
    for key, what in (("signal_to_stop", "Drive Direct (0, 0) at the Create"),
                      ("signal_to_passive", "Start (passive) at the Create"), ("signal_to_exit", "process exit")):
        s = result[key]
        print(f"  signal -> {what}: median {s['median_ms']:.1f} ms (min {s['min_ms']:.1f}, max {s['max_ms']:.1f})")
    print(f"  motion commands after the stop: {result['motion_commands_after_stop']}; exit codes {result['exit_codes']}")


if __name__ == "__main__":
    main()
