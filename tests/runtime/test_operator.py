"""`m3lab run`, `stop` and `estop` against robot processes' stand-ins on a real Zenoh router on loopback.

The stand-ins (robot_double) speak the control channel exactly; their placements are timed. What
is checked is the operator: presence, the handshakes, the log it writes as it goes (which
`m3lab replay --verify` must pass), the summary's keys, stop, estop and resume, and that records
signed by the wrong robot change nothing.
"""

from __future__ import annotations

import json
import threading
import time
from pathlib import Path

import pytest
import yaml

from m3lab.cli.main import main
from m3lab.coordinator.team import free_tcp_ports
from m3lab.labconfig import load_lab_config
from m3lab.planning.context import PlanningContext
from m3lab.runtime.control import ControlKeys, ControlSealer, Status
from m3lab.runtime.network import open_lab_session, open_router
from m3lab.runtime.operator import estop_robots, stop_robots
from m3lab.sim.buildtimes import PAPER_DISTRIBUTION, expected_times
from m3lab.structure.loader import load_structure
from tests.runtime.robot_double import RobotDouble, SharedFloor

KEY_HEX = "6b" * 32
IDENTITY = [[1, 0, 0, 0], [0, 1, 0, 0], [0, 0, 1, 0.4], [0, 0, 0, 1]]


@pytest.fixture
def lab(tmp_path: Path):  # type: ignore[no-untyped-def]
    """A two-robot lab file on a Zenoh router of its own, its key in a file only its owner reads."""
    port = free_tcp_ports(1)[0]
    endpoint = f"tcp/127.0.0.1:{port}"
    router = open_router([endpoint])
    key_file = tmp_path / "lab.key"
    key_file.write_text(KEY_HEX)
    key_file.chmod(0o600)
    data = {"cameras": [{"name": "north", "device": 0, "calibration": "north.yaml"}],
            "robots": [{"id": name, "tag_id": i, "tag_size": 0.1, "tag_height": 0.4, "T_base_tag": IDENTITY}
                       for i, name in enumerate(("m3-a", "m3-b"))],
            "network": {"endpoints": [endpoint], "prefix": f"t{port}", "key_file": str(key_file)}}
    path = tmp_path / "lab.yaml"
    path.write_text(yaml.safe_dump(data))
    yield load_lab_config(path)
    router.close()


def doubles(lab, structure: str = "cube:2", place_s: float = 0.05):  # type: ignore[no-untyped-def]
    s = load_structure(structure)
    ctx = PlanningContext.of(s, expected_times(s, PAPER_DISTRIBUTION))
    floor = SharedFloor(s.prebuilt)
    return [RobotDouble(r.id, lab.robot_ids(), bytes.fromhex(KEY_HEX), lab.network, floor, place_s, ctx.cons_pred)
            for r in lab.robots]


def run_cli(*args: str) -> int:
    return main(list(args))


def test_a_run_completes_logs_as_it_goes_and_the_log_verifies(lab, tmp_path, capsys) -> None:  # type: ignore[no-untyped-def]
    robots = doubles(lab)
    log = tmp_path / "run.jsonl"
    try:
        code = run_cli("run", "--lab", str(lab.path), "--structure", "cube:2", "--log", str(log), "--json")
    finally:
        for r in robots:
            r.close()
    out, err = capsys.readouterr()
    assert code == 0, err
    result = json.loads(out)
    assert result["completed"] and result["built_once"] and result["placed"] == result["structure_size"] == 8
    assert result["violations"] == 0
    for key in ("structure_size", "robot_count", "nodes_per_robot_mean", "nodes_traded", "wait_during_mean",
                "wait_after_mean", "completion_mean", "makespan", "lower_bound", "messages_sent",
                "missing_detected", "tiles_reawarded", "nodes_built"):
        assert key in result
    assert set(result["nodes_built"]) == {"m3-a", "m3-b"} and sum(result["nodes_built"].values()) == 8
    assert "8/8 tiles" in err  # the live progress
    lines = [json.loads(x) for x in log.read_text().splitlines()]
    assert lines[0]["settings"]["runner"] == "lab" and lines[-1]["kind"] == "summary"
    assert sum(1 for x in lines if x["kind"] == "placement") == 8
    assert run_cli("replay", "--verify", str(log)) == 0
    assert "every tile once" in capsys.readouterr().out


def test_missing_robots_are_named_and_the_run_gives_up_after_the_timeout(lab, tmp_path, capsys) -> None:  # type: ignore[no-untyped-def]
    *only, gone = doubles(lab)
    gone.close()
    log = tmp_path / "run.jsonl"
    try:
        t0 = time.monotonic()
        code = run_cli("run", "--lab", str(lab.path), "--structure", "cube:2", "--timeout-s", "1.5", "--log", str(log))
        took = time.monotonic() - t0
    finally:
        for r in only:
            r.close()
    err = capsys.readouterr().err
    assert code == 1 and took < 10
    assert "waiting for 1 of 2 robots: m3-b" in err and "not present after 1.5 s: m3-b" in err
    assert not log.exists()  # nothing happened: the log is not left in the way


def _run_in_thread(lab, log: Path, *extra: str):  # type: ignore[no-untyped-def]
    box: dict = {}

    def go() -> None:
        box["code"] = run_cli("run", "--lab", str(lab.path), "--structure", "testbed", "--log", str(log), *extra)
    thread = threading.Thread(target=go)
    thread.start()
    return thread, box


def test_estop_mid_run_then_resume_builds_every_tile_once(lab, tmp_path, capsys) -> None:  # type: ignore[no-untyped-def]
    robots = doubles(lab, "testbed", place_s=0.3)
    log = tmp_path / "run.jsonl"
    try:
        thread, box = _run_in_thread(lab, log)
        deadline = time.monotonic() + 30
        while sum(r.placed for r in robots) < 3 and time.monotonic() < deadline:
            time.sleep(0.02)
        states = estop_robots(lab, timeout_s=5)
        assert states == {"m3-a": "estopped", "m3-b": "estopped"}
        thread.join(30)
        assert box["code"] == 1
        err = capsys.readouterr().err
        assert "did not complete" in err and "--resume" in err
        before = sum(1 for x in log.read_text().splitlines() if '"placement"' in x)
        assert 3 <= before < 12
        assert run_cli("replay", str(log)) == 1  # cut short: no summary line yet
        capsys.readouterr()
        assert run_cli("run", "--lab", str(lab.path), "--resume", "--log", str(log), "--json") == 0
    finally:
        for r in robots:
            r.close()
    result = json.loads(capsys.readouterr().out)
    assert result["built_once"] and result["placed"] == 12
    assert run_cli("replay", "--verify", str(log)) == 0


def test_stop_parks_every_robot_after_the_placement_in_hand(lab, tmp_path, capsys) -> None:  # type: ignore[no-untyped-def]
    robots = doubles(lab, "testbed", place_s=0.3)
    log = tmp_path / "run.jsonl"
    try:
        thread, box = _run_in_thread(lab, log)
        deadline = time.monotonic() + 30
        while sum(r.placed for r in robots) < 2 and time.monotonic() < deadline:
            time.sleep(0.02)
        states = stop_robots(lab, timeout_s=10)
        # a robot may have finished its share already: done is at rest too
        assert set(states.values()) <= {"parked", "done"} and "parked" in states.values()
        thread.join(30)
    finally:
        for r in robots:
            r.close()
    assert box["code"] == 1
    # every placement begun was finished and logged: the robots' counts match the log's
    logged = sum(1 for x in log.read_text().splitlines() if '"placement"' in x)
    assert logged == sum(r.placed for r in robots)


def test_estop_with_no_robot_present_is_exit_1(lab, capsys) -> None:  # type: ignore[no-untyped-def]
    assert run_cli("estop", "--lab", str(lab.path), "--timeout-s", "0.5") == 1
    assert "not present" in capsys.readouterr().err


def test_a_status_signed_by_another_robot_is_not_taken(lab) -> None:  # type: ignore[no-untyped-def]
    """Nobody but m3-a can say m3-a is parked: not a record under another key, nor one signed as a
    sender that is not m3-a: `stop` keeps waiting for m3-a's own word."""
    robots = doubles(lab)
    robots[0].state = "running"  # m3-a is busy and would never park on its own in this test
    robots[0]._command = lambda *a: None  # type: ignore[method-assign]  # and deaf
    session = open_lab_session(lab.network)
    forgers = [ControlSealer(b"x" * 32, lab.robot_ids().index("m3-a")), ControlSealer(bytes.fromhex(KEY_HEX), 7)]
    stop = threading.Event()

    def forge() -> None:
        while not stop.is_set():
            for forger in forgers:
                session.put(ControlKeys(lab.network.prefix).status("m3-a"),
                            forger.seal(Status(robot="m3-a", state="parked")))
            time.sleep(0.05)
    threading.Thread(target=forge, daemon=True).start()
    try:
        states = stop_robots(lab, timeout_s=1.5)
    finally:
        stop.set()
        time.sleep(0.1)
        session.close()
        for r in robots:
            r.close()
    assert states["m3-a"] == "running" and states["m3-b"] == "idle"   # at rest: nothing to stop


@pytest.mark.parametrize("state, error, said", [
    ("failed", "", "robot m3-a failed"),
    # its pose deadman stopped it: it waits for a person, and the others' agents waited with it for
    # ever (a demo ran on for half an hour); the run now ends as for a failed robot
    ("estopped", "deadman: no pose from the overhead cameras for 10.0 s: devices made safe",
     "robot m3-a was estopped: deadman: no pose"),
])
def test_a_robot_lost_to_the_run_stops_the_others_and_the_run_ends(lab, tmp_path, capsys, state, error, said) -> None:  # type: ignore[no-untyped-def]
    robots = doubles(lab, "testbed", place_s=0.3)
    log = tmp_path / "run.jsonl"
    try:
        thread, box = _run_in_thread(lab, log)
        deadline = time.monotonic() + 30
        while sum(r.placed for r in robots) < 1 and time.monotonic() < deadline:
            time.sleep(0.02)
        robots[0].estopped = True        # its work loop ends without a word
        robots[0]._set(state, error)
        thread.join(30)
        assert not thread.is_alive()
    finally:
        for r in robots:
            r.close()
    assert box["code"] == 1
    err = capsys.readouterr().err
    assert said in err and "stopping the others" in err
    assert robots[1].state in ("parked", "done")


def test_resume_needs_the_log_of_a_run_of_this_lab_that_was_cut_short(lab, tmp_path, capsys) -> None:  # type: ignore[no-untyped-def]
    assert run_cli("run", "--lab", str(lab.path), "--resume") == 2
    assert "--resume: give the --log" in capsys.readouterr().err
    ended = tmp_path / "ended.jsonl"
    assert main(["sim", "--structure", "cube:2", "--robots", "2", "--log", str(ended)]) == 0
    capsys.readouterr()
    assert run_cli("run", "--lab", str(lab.path), "--resume", "--log", str(ended)) == 2
    assert "that run ended" in capsys.readouterr().err
    lines = ended.read_text().splitlines()
    cut = tmp_path / "cut.jsonl"
    cut.write_text("\n".join(lines[:-1]) + "\n")   # a sim log cut short: not a run of this lab
    assert run_cli("run", "--lab", str(lab.path), "--resume", "--log", str(cut)) == 2
    assert "not a run of this lab" in capsys.readouterr().err
