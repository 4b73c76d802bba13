"""Robot failure (`m3lab sim --fail R@T`): a robot goes silent, its neighbours detect it by
heartbeat, the scanning robot auctions its unbuilt tiles, and the run completes."""

from __future__ import annotations

import json

import pytest

from m3lab.cli.main import main
from m3lab.coordinator.failure import FailureSettings, relinked_ring

HEARTBEAT, AFTER = FailureSettings.heartbeat_s, FailureSettings.failure_after_s


def run(capsys, *extra: str) -> dict:
    assert main(["sim", "--structure", "cube:4", "--robots", "4", "--no-trading", *extra, "--json"]) == 0
    return json.loads(capsys.readouterr().out)


@pytest.mark.parametrize("extra", [(), ("--loss", "0.2", "--duplication", "0.2", "--jitter", "1")])
def test_a_robot_failing_mid_run_leaves_a_complete_structure(capsys, extra: tuple[str, ...]) -> None:
    out = run(capsys, "--fail", "2@60", *extra)
    assert out["built_once"] and out["violations"] == 0 and out["order_violations"] == 0
    assert out["placed_on_standing"] == 0
    assert out["robots_failed"] == ["2"]
    assert out["nodes_built"]["2"] < out["structure_size"] / 4   # it stopped early
    assert out["tiles_reawarded"] > 0                            # its tiles went to the others
    [detected] = out["failure_detected_s"]
    assert AFTER <= detected <= AFTER + HEARTBEAT + 2.0           # a heartbeat, and the network's delay
    assert out["heartbeats"] > 0


def test_heartbeats_are_counted_apart_from_messages(capsys) -> None:
    late = run(capsys, "--fail", "2@100000")   # never happens within the run
    assert late["heartbeats"] > 0 and late["robots_failed"] == ["2"] and late["failure_detected_s"] == [None]
    plain = run(capsys, "--missed-placements", "0.000001")  # error correction on, no heartbeats
    assert plain["heartbeats"] == 0
    # with failure detection the scanning robot also watches from t = 0, so its scans fall at other
    # moments and a few messages differ; the heartbeats (hundreds) are not among them
    assert abs(late["messages_sent"] - plain["messages_sent"]) <= 4 < late["heartbeats"]


def test_two_failures_and_the_ring_relinked(capsys) -> None:
    out = run(capsys, "--fail", "2@30,3@90", "--loss", "0.1")
    assert out["built_once"] and out["violations"] == 0 and out["robots_failed"] == ["2", "3"]
    assert all(d is not None and d <= AFTER + HEARTBEAT + 2.0 for d in out["failure_detected_s"])
    # 1 - 2 - 3 - 4 - 1 without 2 and 3: 1 and 4 are each other's neighbours
    ring = {0: (3, 1), 1: (0, 2), 2: (1, 3), 3: (2, 0)}
    assert relinked_ring(ring[0], 1, 0, ring, {1}) == (3, 2)
    assert relinked_ring((3, 2), 2, 0, ring, {1, 2}) == (3,)


@pytest.mark.parametrize("bad", ["9@10", "scanner@10", "2@-1", "2@nan", "2@inf", "garbage", "2@", "@5", "2@x",
                                 "2@5,2@9", "1@5,2@5,3@5,4@5"])
def test_bad_fail_values_are_one_line_exit_2(capsys, bad: str) -> None:
    assert main(["sim", "--structure", "cube:4", "--robots", "4", "--no-trading", "--fail", bad]) == 2
    err = capsys.readouterr().err
    assert "--fail" in err and "Traceback" not in err and len(err.strip().splitlines()) == 1


@pytest.mark.parametrize("extra", [("--fail", "2@60"), ("--fail", "2@60", "--method", "paper"),
                                   ("--fail", "3@40,1@120", "--loss", "0.2", "--duplication", "0.2", "--jitter", "2"),
                                   ("--fail", "4@80", "--missed-placements", "0.1", "--take-away", "random:2")])
def test_a_robot_failing_with_trading_leaves_a_complete_structure(capsys, extra: tuple[str, ...]) -> None:
    assert main(["sim", "--structure", "cube:4", "--robots", "4", *extra, "--json"]) == 0
    out = json.loads(capsys.readouterr().out)
    assert out["built_once"] and out["violations"] == 0 and out["order_violations"] == 0
    assert out["placed_on_standing"] == 0
    failed = [r.split("@")[0] for r in extra[1].split(",")]
    assert out["robots_failed"] == sorted(failed)
    # from T: its last heartbeat went out up to one period before it fell silent
    assert all(d is not None and AFTER - HEARTBEAT <= d <= AFTER + HEARTBEAT + 4.0 for d in out["failure_detected_s"])
    assert out["tiles_reawarded"] > 0


@pytest.mark.parametrize("trading", [False, True])
def test_chaos_specs_with_a_failure_pass(trading: bool) -> None:
    """Invariants after every event (check_run), loss, duplication, jitter, misses, take-aways."""
    from m3lab.sim.chaos import SMALL, chaos_specs, check_run, passed, tally

    specs = [s for s in chaos_specs(400, seed=21, structures=SMALL) if s.fail and s.trading == trading][:6]
    assert len(specs) == 6
    counts = tally([check_run(s) for s in specs])
    assert passed(counts), counts["failed_runs"]


@pytest.mark.parametrize("trading", [False, True])
def test_a_robot_failing_before_anyone_hears_the_start_still_leaves_a_complete_structure(trading: bool) -> None:
    """Chaos spec 552: robot 1 gets the go and fails at 0.9 s, its start broadcast lost; the
    scanning robot, watching from the start, tells robot 2 to start and declares robot 1 failed."""
    from m3lab.sim.chaos import ChaosSpec, check_run

    spec = ChaosSpec(index=552, structure="testbed", robots=2, seed=161195, method="m3lab", trading=trading,
                     loss=0.298, duplication=0.278, jitter_s=2.356, missed=0.0, fail="1@0.9")
    out = check_run(spec)
    assert out["outcome"] == "ok", out.get("error")
    assert out["built_once"] and out["violations"] == 0 and out["order_violations"] == 0
