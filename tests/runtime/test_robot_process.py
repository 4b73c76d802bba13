"""`m3lab robot` as its own OS process on the simulated robot (`FakeRobot`, served by a child process
on ptys), driven by sealed control records from this test as the operator: estop, SIGTERM,
forged records, Stop, a lost pose, zones that a killed peer frees, and (slow) a whole build."""

from __future__ import annotations

import math
import os
import secrets
import signal
import subprocess
import sys
import textwrap
import threading
import time
from pathlib import Path

import numpy as np
import pytest

from m3lab.mocks.robot_bench import MOTION, PASSIVE, STOP, RobotBench, first_stop_after, publish_poses
from m3lab.runtime.control import ESTOP_SENDER, OPERATOR_SENDER, ControlSealer, Estop, Start, Stop
from m3lab.runtime.events import robot_stats

TWO_BLOCKS = Path(__file__).parents[1] / "behaviours" / "data" / "two_blocks.yaml"
Bench = RobotBench


@pytest.fixture
def bench(tmp_path: Path):  # type: ignore[no-untyped-def]
    b = RobotBench.make(tmp_path, TWO_BLOCKS)
    try:
        yield b
    finally:
        b.close()


def test_estop_stops_the_wheels_now_and_motion_stays_refused_until_a_resume(bench: Bench) -> None:
    bench.start_robot()
    bench.assign_and_start()
    bench.wait(bench.driving, 60, "the wheels to turn")
    t0 = bench.estop()
    bench.wait(lambda: bench.state() == "estopped", 10, "estopped")
    stopped = first_stop_after(bench.commands, t0)
    latency = stopped - t0
    assert latency < 0.5, f"estop to the Create's stop: {latency * 1e3:.1f} ms"
    time.sleep(1.0)
    motions = [c for t, c in bench.commands if t >= stopped and c[0] in MOTION]
    assert all(c == STOP for c in motions), f"motion after the estop's stop: {motions}"
    assert PASSIVE in [c for t, c in bench.commands if t >= t0] and not bench.driving()
    hook = next(e.record for e in bench.events if e.record.get("kind") == "estop")
    assert hook["received_monotonic_s"] >= t0 - 1e-3 and hook["create_safe_monotonic_s"] >= hook["received_monotonic_s"]
    print(f"estop -> stop bytes at the Create: {latency * 1e3:.1f} ms "
          f"(robot: {1e3 * (hook['create_safe_monotonic_s'] - hook['received_monotonic_s']):.2f} ms after receipt)")
    # a Start or a plain Assign does not move it again; an Assign with resume does
    bench.send(Start(run_id="run1"))
    bench.send(bench.assignment("run2"))
    bench.wait(lambda: "refused" in bench.statuses[-1].error, 10, "the refusal")
    assert bench.state() == "estopped"
    bench.send(bench.assignment("run3", resume=True))
    bench.wait(lambda: bench.state() == "assigned", 20, "assigned again")


def test_sigterm_leaves_it_safe_and_gone(bench: Bench) -> None:
    proc = bench.start_robot()
    bench.assign_and_start()
    bench.wait(bench.driving, 60, "the wheels to turn")
    t0 = time.monotonic()
    proc.send_signal(signal.SIGTERM)
    assert proc.wait(30) == 128 + signal.SIGTERM
    stop_s = first_stop_after(bench.commands, t0) - t0
    commands = [c for _, c in bench.commands]
    motions = [i for i, c in enumerate(commands) if c[0] in MOTION]
    assert commands[motions[-1]] == STOP and PASSIVE in commands[motions[-1]:]
    assert not bench.driving() and bench.fake.create.mode == 1
    print(f"SIGTERM -> stop bytes at the Create: {stop_s * 1e3:.1f} ms")


def test_forged_records_are_rejected_counted_and_never_acted_on(bench: Bench) -> None:
    bench.start_robot()
    stranger = ControlSealer(secrets.token_bytes(32), OPERATOR_SENDER)
    bench.session.put(bench.keys.cmd("r1"), stranger.seal(bench.assignment()))         # another key
    bench.estop(sender=ControlSealer(secrets.token_bytes(32), ESTOP_SENDER))     # another key
    bench.session.put(bench.keys.cmd("r1"), ControlSealer(bench.key, ESTOP_SENDER).seal(Start(run_id="run1")))  # wrong sender
    bench.session.put(bench.keys.cmd("r1"), b'{"kind": "assign"}')               # unsigned
    genuine = bench.sealer.seal(Stop(run_id="x"))
    bench.session.put(bench.keys.cmd("r1"), genuine)
    bench.session.put(bench.keys.cmd("r1"), genuine)                               # replayed
    bench.session.put(bench.keys.estop(), bench.sealer.seal(Estop())[:-5])         # truncated
    bench.session.put(bench.keys.cmd("r1"), bench.sealer.seal(Estop()))            # an estop on cmd: not allowed

    def counted() -> bool:
        r = bench.statuses[-1].rejected
        return (r.get("forged", 0) >= 3 and r.get("unsigned", 0) >= 1 and r.get("replayed", 0) >= 1
                and r.get("truncated", 0) >= 1 and r.get("not_allowed", 0) >= 1)

    bench.wait(counted, 15, "every bad record counted")
    assert bench.state() == "idle"
    assert not [c for _, c in bench.commands if c[0] in MOTION and c != STOP], "no motion"
    bench.estop()   # and the genuine estop still works
    bench.wait(lambda: bench.state() == "estopped", 10, "estopped")


def test_stop_before_the_first_placement_drives_to_the_park_pose(bench: Bench) -> None:
    bench.start_robot()
    bench.send(bench.assignment())
    bench.wait(lambda: bench.state() == "assigned", 30, "assigned")
    bench.send(Stop(run_id="run1"))
    bench.wait(lambda: bench.state() == "parked", 90, "parked")
    x, y, _ = bench.fake.pose
    assert math.hypot(x - 0.5, y - 0.3) < 0.05, (x, y)
    assert not bench.driving()


def test_a_lost_pose_trips_the_deadman_and_the_status_says_so(bench: Bench) -> None:
    bench.start_robot("--deadman-s", "1.5")
    stop = threading.Event()
    threading.Thread(target=publish_poses, args=(bench, stop), daemon=True).start()
    try:
        bench.wait(lambda: bench.statuses[-1].pose is not None, 20, "a pose in the status")
        bench.assign_and_start()
        bench.wait(bench.driving, 60, "the wheels to turn")
    finally:
        stop.set()
    lost = time.monotonic()
    bench.wait(lambda: bench.state() == "estopped", 20, "the deadman")
    assert "deadman: no pose" in bench.statuses[-1].error
    assert first_stop_after(bench.commands, lost) - lost < 3.0
    time.sleep(0.5)
    assert not bench.driving()


PEER = textwrap.dedent("""
    import sys, time, zenoh
    from m3lab.coordinator.runtime import zenoh_config
    from m3lab.ids import RobotIds
    from m3lab.runtime.control import ControlKeys, ControlOpener, ControlSealer
    from m3lab.runtime.zone_service import ZoneService
    key, prefix, endpoint = bytes.fromhex(sys.argv[1]), sys.argv[2], sys.argv[3]
    keys, ids = ControlKeys(prefix), RobotIds.from_names(["r1", "r2"])
    session = zenoh.open(zenoh_config([], [endpoint]))
    zones = ZoneService(session, keys, ids, 1, ControlSealer(key, 1), ControlOpener(key))
    token = session.liveliness().declare_token(keys.alive("r2"))
    zones.acquire("cache-a")
    print("held", flush=True)
    time.sleep(600)
""")


def test_a_robot_waits_for_a_zone_that_a_peer_holds_and_gets_it_when_the_peer_is_killed(bench: Bench) -> None:
    env = {**os.environ, "PYTHONPATH": os.environ.get("PYTHONPATH", str(Path(__file__).parents[2]))}
    peer = subprocess.Popen([sys.executable, "-c", PEER, bench.key.hex(), bench.keys.prefix, bench.endpoint],
                            stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True, env=env)
    try:
        assert peer.stdout.readline().strip() == "held", peer.stderr.read()
        bench.start_robot()
        bench.assign_and_start()
        bench.wait(lambda: bench.statuses[-1].waiting_for == "cache-a", 60, "the robot to wait for cache-a")
        time.sleep(1.5)
        assert not bench.driving() and bench.statuses[-1].waiting_for == "cache-a"
        killed = time.monotonic()
        peer.kill()   # SIGKILL: only its liveliness token's end tells the robot
        bench.wait(bench.driving, 30, "the wheels to turn once the zone is free")
        print(f"zone freed by the peer's death: wheels turn {time.monotonic() - killed:.2f} s after the kill")
        assert any(e.record.get("kind") == "zone" and e.record["zone"] == "cache-a" for e in bench.events)
    finally:
        peer.kill()
        peer.wait(10)


@pytest.mark.slow
def test_assign_and_start_build_the_two_block_structure_with_poses_from_the_cameras(bench: Bench) -> None:
    bench.start_robot()
    stop = threading.Event()
    threading.Thread(target=publish_poses, args=(bench, stop, 0.01), daemon=True).start()
    try:
        bench.assign_and_start()
        bench.wait(lambda: bench.state() == "done", 400, "the build to end")
    finally:
        stop.set()
    placements = [e.record for e in bench.events if e.record.get("kind") == "placement"]
    assert sorted(p["tile"] for p in placements) == [1, 2] and bench.statuses[-1].tiles_placed == 2
    assert any(e.record.get("kind") == "transition" for e in bench.events)
    (stats,) = [e.record for e in bench.events if e.record.get("kind") == "stats"]  # its counters, once, at its end
    assert robot_stats(stats).order_violations == 0 and stats["unacked"] == 0   # alone: nothing sent, nothing owed
    tiles = [t for t in bench.fake.arm.tiles if not t.held]
    for ty in (-0.02, 0.02):
        want = np.array([1.9 + 0.04, ty, 0.05])
        assert min(np.linalg.norm(t.position - want) for t in tiles) <= 0.015, \
            (want, [t.position.round(3).tolist() for t in tiles], bench.stderr.read_text()[-1500:])
    assert not math.isnan(bench.statuses[-1].battery_v or math.nan)
