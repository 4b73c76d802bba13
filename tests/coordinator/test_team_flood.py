"""A running `m3lab team` (cube:3, real Zenoh on loopback, its own OS process) flooded while it
builds by a peer without the key: forged, unsigned, replayed, truncated, oversized and garbage
messages. None is acted on, each is counted as what it is, and the run builds every tile once."""

from __future__ import annotations

import json
import subprocess
import sys

from m3lab.coordinator.team import free_tcp_ports
from m3lab.mocks.adversary import KINDS, Adversary

ROBOTS = 3


def test_a_flooded_team_accepts_nothing_of_the_flood_and_builds_every_tile_once() -> None:
    base = free_tcp_ports(1)[0]
    team = subprocess.Popen([sys.executable, "-m", "m3lab.cli.main", "team", "--structure", "cube:3", "--robots",
                             str(ROBOTS), "--speedup", "5", "--port", str(base), "--json"],
                            stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
    adversary = None
    try:
        adversary = Adversary([f"tcp/127.0.0.1:{base + r}" for r in range(ROBOTS)], seed=1)
        assert adversary.wait_for_traffic(30), "no traffic sniffed from the team"
        adversary.flood(3.0)
        out, err = team.communicate(timeout=120)
    finally:
        if adversary is not None:
            adversary.close()
        if team.poll() is None:
            team.kill()
    assert team.returncode == 0, err
    result = json.loads(out)
    assert result["placed"] == result["tiles"] == 27 and result["built_once"] and result["violations"] == 0
    rejected = result["messages_rejected"]
    sent = adversary.sent
    assert all(sent[k] > 50 for k in KINDS), sent
    # every bad message reached a robot and was rejected as what it is (random bytes are no
    # envelope: unsigned); none was accepted
    expected = {**{k: sent[k] for k in ("forged", "replayed", "truncated", "oversized")},
                "unsigned": sent["unsigned"] + sent["garbage"]}
    assert set(rejected) == set(expected), (rejected, sent)
    # Zenoh may drop a put when a peer's queue is full (its congestion control for puts), so a few
    # may never arrive on a loaded host; those that arrive are each rejected as what they are
    for kind, n in expected.items():
        assert 0.8 * n <= rejected[kind] <= n, (kind, rejected, sent)
    lines = err.strip().splitlines()
    assert "Traceback" not in err and len(lines) <= 12, err[-3000:]
