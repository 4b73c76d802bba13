"""Benchmark of the robot runtime (issue 14's figures), printed in one table.

Run: .venv/bin/python bench/bench_runtime.py [--robots N] [--runs K] [--skip flood,check,...] [--json]

1. latency: send to receipt between two OS processes over Zenoh on loopback, signed and
   intake-checked (bench_security.latency: median, p99).
2. estop: N `m3lab robot` processes (default 3), each on its own simulated robot
   (m3lab.mocks.fake_robot, served on ptys by this process), idle on a Zenoh router on loopback.
   Each run estops them and takes, at each simulated Create, when the bytes of Drive Direct (0, 0)
   arrived; the figure is the time to the LAST robot's stop command. Timed two ways: from the call
   of m3lab.runtime.operator.estop_robots (what `m3lab estop` does after its start-up: opens a
   Zenoh session, publishes, waits for the confirmations), and from launching `m3lab estop --lab`
   as its own process (Python start-up and imports included). Median and max over K runs.
3. SIGTERM to the wheels' stop command: on each `m3lab robot` process above (its Safeguard), and
   on `m3lab behave cycle` while it drives (bench_safety.one_run).
4. forged messages tried and accepted: a `m3lab team` run flooded while it builds (bench_security.flood).
5. `m3lab check` wall time for a whole simulated lab (bench_check.py, its own process).

The machine is shared: the load average is printed with the figures.
"""

from __future__ import annotations

import argparse
import json
import os
import secrets
import signal
import statistics
import subprocess
import sys
import tempfile
import time
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parent))

from m3lab.coordinator.team import free_tcp_ports  # noqa: E402
from m3lab.drivers.create_oi import codec  # noqa: E402
from m3lab.labconfig import load_lab_config  # noqa: E402
from m3lab.mocks.fake_robot import FakeRobot  # noqa: E402
from m3lab.runtime.network import open_router  # noqa: E402
from m3lab.runtime.operator import _open, estop_robots, lab_key  # noqa: E402
from m3lab.runtime.control import OPERATOR_SENDER, Status  # noqa: E402

CLI = [sys.executable, "-m", "m3lab.cli.main"]
STOP = codec.drive_direct(0, 0)
IDENTITY = "[[1, 0, 0, 0], [0, 1, 0, 0], [0, 0, 1, 0.42], [0, 0, 0, 1]]"


def lab_file(folder: Path, fakes: list[FakeRobot], endpoint: str) -> Path:
    key = folder / "lab.key"
    key.write_text(secrets.token_hex(32))
    key.chmod(0o600)
    robots = "\n".join(
        f"  - {{id: r{i + 1}, role: assembly, tag_id: {i}, tag_size: 0.1, tag_height: 0.42, T_base_tag: {IDENTITY},\n"
        f"     start_pose: [0.3, {0.3 + 0.4 * i}, 0.0],\n"
        f"     devices: {{create: {{url: \"{f.paths['create']}\"}}, urg: {{url: \"{f.paths['urg']}\"}}, "
        f"arm: {{url: \"{f.paths['arm']}\"}}}}}}" for i, f in enumerate(fakes))
    path = folder / "lab.yaml"
    path.write_text(f"cameras:\n  - {{name: overhead, device: 0, calibration: overhead.yaml}}\nrobots:\n{robots}\n"
                    f"network: {{endpoints: [\"{endpoint}\"], prefix: b{secrets.token_hex(3)}, key_file: \"{key}\"}}\n"
                    "allow_motion: true\n")
    return path


def stamp_stops(fake: FakeRobot) -> list[float]:
    """The monotonic times at which this simulated Create parsed a Drive Direct (0, 0)."""
    stops: list[float] = []
    execute = fake.create._execute

    def timed(command: bytes, now: float) -> bytes:
        if command == STOP:
            stops.append(time.monotonic())
        return execute(command, now)

    fake.create._execute = timed  # type: ignore[method-assign]
    return stops


def wait_idle(lab, robots: list[str], timeout_s: float = 120.0) -> None:  # type: ignore[no-untyped-def]
    session, link = _open(lab, lab_key(lab), lab.robot_ids(), OPERATOR_SENDER, events=False)
    seen: set[str] = set()
    deadline = time.monotonic() + timeout_s
    try:
        while seen != set(robots):
            if time.monotonic() > deadline:
                raise RuntimeError(f"robots never said idle: {sorted(set(robots) - seen)}")
            try:
                record = link.inbox.get(timeout=0.5)
            except Exception:  # noqa: BLE001  (queue.Empty)
                continue
            if isinstance(record, Status) and record.state in ("idle", "estopped"):
                seen.add(record.robot)
    finally:
        link.close()
        session.close()


def last_stop_after(stops: list[list[float]], t0: float, timeout_s: float = 10.0) -> float:
    deadline = time.monotonic() + timeout_s
    while time.monotonic() < deadline:
        firsts = [next((t for t in s if t >= t0), None) for s in stops]
        if all(f is not None for f in firsts):
            return max(firsts) - t0  # type: ignore[type-var]
        time.sleep(0.005)
    raise RuntimeError("a robot never sent its stop command")


def estop_figures(robots: int, runs: int) -> dict:
    endpoint = f"tcp/127.0.0.1:{free_tcp_ports(1)[0]}"
    router = open_router([endpoint])
    fakes = [FakeRobot.build(start=(0.3, 0.3 + 0.4 * i, 0.0)).start() for i in range(robots)]
    stops = [stamp_stops(f) for f in fakes]
    procs: list[subprocess.Popen] = []
    with tempfile.TemporaryDirectory() as folder:
        path = lab_file(Path(folder), fakes, endpoint)
        lab = load_lab_config(path)
        ids = [r.id for r in lab.robots]
        try:
            procs = [subprocess.Popen([*CLI, "robot", "--lab", str(path), "--robot", r], stdout=subprocess.DEVNULL,
                                      stderr=subprocess.DEVNULL) for r in ids]
            wait_idle(lab, ids)
            in_process, command = [], []
            for _ in range(runs):
                t0 = time.monotonic()
                states = estop_robots(lab, 10.0)
                in_process.append(last_stop_after(stops, t0))
                assert set(states.values()) == {"estopped"}, states
                time.sleep(0.3)
                t0 = time.monotonic()
                done = subprocess.run([*CLI, "estop", "--lab", str(path)], capture_output=True, text=True)
                command.append(last_stop_after(stops, t0))
                assert done.returncode == 0, done.stderr
                time.sleep(0.3)
            sigterm = []
            for proc, s in zip(procs, stops):
                t0 = time.monotonic()
                proc.send_signal(signal.SIGTERM)
                sigterm.append(last_stop_after([s], t0))
                proc.wait(30)
        finally:
            for p in procs:
                if p.poll() is None:
                    p.kill()
                    p.wait(10)
            for f in fakes:
                f.stop()
            router.close()
    return {"robots": robots, "runs": runs, "estop_call_s": in_process, "estop_command_s": command,
            "sigterm_robot_s": sigterm}


def check_figures(runs: int) -> dict:
    done = subprocess.run([sys.executable, str(Path(__file__).with_name("bench_check.py")), "--runs", str(runs), "--json"],
                          capture_output=True, text=True)
    if done.returncode != 0:  # a device that missed its timeout on a loaded machine: say so, keep the rest
        return {"error": done.stderr.strip().splitlines()[-1][:300] if done.stderr.strip() else f"exit {done.returncode}",
                "load": os.getloadavg()[0]}
    return json.loads(done.stdout)


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--robots", type=int, default=3, help="robot processes in the estop runs (default 3)")
    parser.add_argument("--runs", type=int, default=5, help="runs of each timing (default 5)")
    parser.add_argument("--messages", type=int, default=2000, help="messages in the latency run (default 2000)")
    parser.add_argument("--flood-s", type=float, default=5.0)
    parser.add_argument("--skip", default="", help="comma-separated: latency, estop, sigterm, flood, check")
    parser.add_argument("--json", action="store_true")
    args = parser.parse_args()
    skip = set(filter(None, args.skip.split(",")))
    load_before = os.getloadavg()
    out: dict = {"load_before": load_before, "cores": os.cpu_count()}
    if "latency" not in skip:
        from bench_security import latency
        out["latency"] = latency(args.messages, 200.0)
    if "estop" not in skip:
        out["estop"] = estop_figures(args.robots, args.runs)
    if "sigterm" not in skip:
        from bench_safety import one_run
        out["sigterm_cycle_s"] = [one_run(signal.SIGTERM)["stop_s"] for _ in range(args.runs)]
    if "flood" not in skip:
        from bench_security import flood
        out["flood"] = flood(args.flood_s)
    if "check" not in skip:
        out["check"] = check_figures(max(3, args.runs // 2))
    out["load_after"] = os.getloadavg()
    if args.json:
        print(json.dumps(out, indent=2))
    else:
        print_table(out)
    return 0


def _ms(values: list[float]) -> str:
    return f"median {1e3 * statistics.median(values):.1f} ms, max {1e3 * max(values):.1f} ms (n={len(values)})"


def print_table(out: dict) -> None:
    rows = []
    if "latency" in out:
        lat = out["latency"]
        rows.append(("message latency, robot process to robot process (Zenoh, loopback, signed)",
                     f"median {lat['median_ms']:.2f} ms, p99 {lat['p99_ms']:.2f} ms ({lat['received']}/{lat['messages']})"))
    if "estop" in out:
        e = out["estop"]
        rows.append((f"estop to the last of {e['robots']} robots' stop command, from estop_robots()", _ms(e["estop_call_s"])))
        rows.append((f"estop to the last of {e['robots']} robots' stop command, from launching `m3lab estop`",
                     _ms(e["estop_command_s"])))
        rows.append(("SIGTERM to the wheels' stop command, `m3lab robot`", _ms(e["sigterm_robot_s"])))
    if "sigterm_cycle_s" in out:
        rows.append(("SIGTERM to the wheels' stop command, `m3lab behave cycle` driving", _ms(out["sigterm_cycle_s"])))
    if "flood" in out:
        f = out["flood"]
        rows.append(("forged/unsigned/replayed/truncated/oversized messages tried, accepted",
                     f"{f['tried_total']} tried, {f['accepted_of_flood']} accepted; built once: "
                     f"{'yes' if f['built_once'] else 'NO'}"))
    if "check" in out and "error" in out["check"]:
        rows.append(("`m3lab check`, whole simulated lab", f"FAILED at load {out['check']['load']:.1f}: {out['check']['error']}"))
    elif "check" in out:
        c = out["check"]["command"]
        rows.append((f"`m3lab check`, whole simulated lab ({out['check']['devices']} devices)",
                     f"median {c['median_s']:.2f} s, max {c['max_s']:.2f} s"))
    width = max(len(r[0]) for r in rows)
    print(f"load {out['load_before'][0]:.1f} -> {out['load_after'][0]:.1f} on {out['cores']} cores")
    for name, value in rows:
        print(f"  {name.ljust(width)}  {value}")


if __name__ == "__main__":
    sys.exit(main())
