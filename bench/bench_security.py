"""Benchmark of the authenticated network: forgeries tried and accepted, and message latency.

Run: .venv/bin/python bench/bench_security.py [--messages N] [--rate HZ] [--flood-s S] [--json]

1. Flood: a `m3lab team` run (cube:3, three robots, its own OS process, Zenoh on loopback) is
   flooded while it builds by a peer without the key (`m3lab.mocks.adversary`): forged,
   unsigned, replayed, truncated, oversized and random messages. Printed: what was tried, by
   kind, what the team rejected, by kind, how many were accepted (sent - rejected, must be 0),
   and whether every tile was built once.
2. Latency: two OS processes, each with its own Zenoh session and ZenohTransport (signing on
   the way out, envelope + replay window + message checks on the way in). The sender stamps
   time.monotonic_ns() (system-wide on Linux) just before each send; the receiver stamps each
   message as the intake hands it over. Median and p99 over N messages sent at a steady rate.
3. The cost of sealing and opening one message, in this process (median of repeats).
"""

from __future__ import annotations

import argparse
import json
import os
import statistics
import subprocess
import sys
import threading
import time

import numpy as np

from m3lab.coordinator.auth import Signer, Verifier
from m3lab.coordinator.intake import ASSEMBLY_ACCEPTS, Intake, IntakeStats, KeySpace, MessageCheck
from m3lab.coordinator.messages import Message, MsgType
from m3lab.coordinator.runtime import ZenohTransport, encode, zenoh_config
from m3lab.coordinator.team import free_tcp_ports
from m3lab.mocks.adversary import KINDS, Adversary

KEY = bytes.fromhex(os.environ.get("M3LAB_LAB_KEY", "") or "5a" * 32)
RUN = "bench"
TILES = frozenset(range(64))


def flood(flood_s: float) -> dict:
    base = free_tcp_ports(1)[0]
    team = subprocess.Popen([sys.executable, "-m", "m3lab.cli.main", "team", "--structure", "cube:3", "--robots", "3",
                             "--speedup", "10", "--port", str(base), "--json"],
                            stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
    adversary = Adversary([f"tcp/127.0.0.1:{base + r}" for r in range(3)], seed=2)
    try:
        if not adversary.wait_for_traffic(30):
            raise RuntimeError("no traffic from the team")
        adversary.flood(flood_s)
        out, err = team.communicate(timeout=300)
    finally:
        adversary.close()
        if team.poll() is None:
            team.kill()
    if team.returncode != 0:
        raise RuntimeError(f"the team failed: {err}")
    result = json.loads(out)
    rejected = result["messages_rejected"]
    tried = sum(adversary.sent.values())
    return {"tried": adversary.sent, "tried_total": tried, "rejected": rejected,
            "accepted_of_flood": tried - sum(rejected.values()), "placed": result["placed"], "tiles": result["tiles"],
            "built_once": result["built_once"], "stderr_lines": len(err.strip().splitlines())}


def _transport(me: int, session, deliver) -> ZenohTransport:  # type: ignore[no-untyped-def]
    keys = KeySpace(RUN)
    intake = Intake(me, keys, Verifier(KEY, RUN), MessageCheck(TILES, 2, ASSEMBLY_ACCEPTS), IntakeStats())
    return ZenohTransport(me, session, deliver, keys, Signer(KEY, RUN, me), intake)


def sender(port: int, count: int, rate: float) -> None:
    """The other OS process: connect, send `count` messages, print their send stamps as JSON."""
    import zenoh

    session = zenoh.open(zenoh_config([], [f"tcp/127.0.0.1:{port}"]))
    transport = _transport(0, session, lambda m: None)
    time.sleep(1.0)  # the link up before the first message
    stamps = []
    for i in range(1, count + 1):
        msg = Message(0, 1, MsgType.BUILT, i, (i % len(TILES),))
        stamps.append(time.monotonic_ns())
        transport.send(msg)
        time.sleep(1.0 / rate)
    time.sleep(0.5)
    transport.close()
    session.close()
    print(json.dumps(stamps))


def latency(count: int, rate: float) -> dict:
    import zenoh

    port = free_tcp_ports(1)[0]
    session = zenoh.open(zenoh_config([f"tcp/127.0.0.1:{port}"], []))
    got: dict[int, int] = {}
    lock = threading.Lock()

    def deliver(msg: Message) -> None:
        t = time.monotonic_ns()
        with lock:
            got[msg.seq] = t

    transport = _transport(1, session, deliver)
    try:
        proc = subprocess.run([sys.executable, __file__, "--role", "sender", "--port", str(port), "--messages",
                               str(count), "--rate", str(rate)], capture_output=True, text=True, timeout=600)
        if proc.returncode != 0:
            raise RuntimeError(proc.stderr)
        sent = json.loads(proc.stdout)
    finally:
        transport.close()
        session.close()
    lat = np.array([got[i + 1] - t for i, t in enumerate(sent) if i + 1 in got]) / 1e6
    return {"messages": count, "received": int(lat.size), "rate_hz": rate, "median_ms": float(np.median(lat)),
            "p99_ms": float(np.percentile(lat, 99)), "max_ms": float(lat.max()),
            "accepted": transport.intake.stats.accepted, "rejected": transport.intake.stats.rejected_total}


def seal_and_open_us(repeats: int = 20000) -> dict:
    signer, keys = Signer(KEY, RUN, 0), KeySpace(RUN)
    intake = Intake(1, keys, Verifier(KEY, RUN), MessageCheck(TILES, 2, ASSEMBLY_ACCEPTS), IntakeStats())
    body = encode(Message(0, 1, MsgType.NODES_RECEIVED, 1, tuple(x for t in range(20) for x in (t, t - 1))))
    key = keys.outbox(1, 0)
    seal, accept = [], []
    for _ in range(repeats):
        t0 = time.perf_counter_ns()
        payload = signer.seal(body)
        t1 = time.perf_counter_ns()
        assert intake.accept(key, payload) is not None
        t2 = time.perf_counter_ns()
        seal.append(t1 - t0)
        accept.append(t2 - t1)
    return {"bytes": len(payload), "seal_us": statistics.median(seal) / 1e3,
            "open_and_check_us": statistics.median(accept) / 1e3}


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--messages", type=int, default=2000)
    parser.add_argument("--rate", type=float, default=200.0, help="messages a second in the latency run")
    parser.add_argument("--flood-s", type=float, default=5.0)
    parser.add_argument("--role", choices=("bench", "sender"), default="bench", help=argparse.SUPPRESS)
    parser.add_argument("--port", type=int, help=argparse.SUPPRESS)
    parser.add_argument("--json", action="store_true")
    args = parser.parse_args()
    if args.role == "sender":
        sender(args.port, args.messages, args.rate)
        return
    load = os.getloadavg()
    result = {"load": load, "flood": flood(args.flood_s), "latency": latency(args.messages, args.rate),
              "cost": seal_and_open_us()}
    if args.json:
        print(json.dumps(result, indent=2))
        return
    f, lat, cost = result["flood"], result["latency"], result["cost"]
    print(f"load average at the start: {load[0]:.2f} (2 cores)")
    tried = ", ".join(f"{f['tried'][k]} {k}" for k in KINDS)
    rejected = ", ".join(f"{n} {k}" for k, n in f["rejected"].items())
    print(f"flood of a cube:3 team over {args.flood_s:g} s: {f['tried_total']} bad messages tried "
          f"({tried}); rejected {rejected}; accepted {f['accepted_of_flood']}; "
          f"{f['placed']}/{f['tiles']} placed, built once: {'yes' if f['built_once'] else 'NO'}; "
          f"{f['stderr_lines']} lines of stderr")
    print(f"latency, send to receipt between two OS processes over Zenoh on loopback, signed and checked: "
          f"median {lat['median_ms']:.3f} ms, p99 {lat['p99_ms']:.3f} ms, max {lat['max_ms']:.3f} ms "
          f"({lat['received']}/{lat['messages']} received at {lat['rate_hz']:g} Hz)")
    print(f"sealing a {cost['bytes']}-byte envelope: {cost['seal_us']:.1f} us; opening and checking it: "
          f"{cost['open_and_check_us']:.1f} us (medians)")


if __name__ == "__main__":
    main()
