"""`m3lab team --fail` and `--take-away` over Zenoh: a robot's session closes mid-run, the others see
its liveliness token go, its tiles go to the survivors, and the structure is complete."""

from __future__ import annotations

import json

import pytest

from m3lab.cli.main import main

TEAM = ["team", "--structure", "cube:4", "--robots", "4", "--speedup", "20", "--timeout-s", "240", "--json"]


def team(capsys, *extra: str) -> dict:
    assert main([*TEAM, *extra]) == 0
    return json.loads(capsys.readouterr().out)


@pytest.mark.parametrize("extra", [(), pytest.param(("--no-trading",), marks=pytest.mark.slow)])
def test_a_robot_whose_session_closes_mid_run_leaves_a_complete_structure(capsys, extra) -> None:
    out = team(capsys, "--fail", "2@60", *extra)
    assert out["built_once"] and out["violations"] == 0 and out["order_violations"] == 0
    assert out["placed_on_standing"] == 0 and out["placed"] >= out["tiles"]
    assert out["robots_failed"] == ["2"]
    [detected] = out["failure_detected_s"]
    assert detected is not None and 0 <= detected < 5.0     # the token goes with the session, not after a silence
    assert out["heartbeats"] == 0                           # liveliness, not heartbeats, over Zenoh
    assert out["tiles_reawarded"] > 0
    assert out["messages_rejected"] == {}


def test_tiles_taken_away_over_zenoh_are_found_and_placed_again(capsys) -> None:
    out = team(capsys, "--take-away", "random:2")
    assert out["taken_away"] == 2 and len(out["taken_away_ids"]) == 2 and out["not_taken_ids"] == []
    assert out["built_once"] and out["violations"] == 0 and out["order_violations"] == 0
    assert out["placed_on_standing"] == 0
    assert out["missing_detected"] >= 2 and len(out["taken_away_found_after_s"]) == 2


def test_team_json_has_the_sim_keys_that_mean_the_same(capsys) -> None:
    out = team(capsys, "--missed-placements", "0.05")
    assert main(["sim", "--structure", "cube:4", "--robots", "4", "--missed-placements", "0.05", "--json"]) == 0
    sim = json.loads(capsys.readouterr().out)
    shared = {"tiles_reawarded", "taken_away", "taken_away_ids", "not_taken_ids", "taken_away_found_after_s",
              "robots_failed", "failure_detected_s", "heartbeats", "order_violations", "violations", "built_once",
              "placements_failed", "missing_detected", "checks_before_placing", "checks_found_standing",
              "checks_found_support_missing", "placed_on_standing", "patrols", "robot_count"}
    assert shared <= set(out) and shared <= set(sim)


@pytest.mark.parametrize("bad", ["9@10", "scanner@10", "2@-1", "2@x", "1@5,2@5,3@5,4@5"])
def test_bad_team_fail_values_are_one_line_exit_2(capsys, bad: str) -> None:
    assert main(["team", "--structure", "cube:4", "--robots", "4", "--fail", bad]) == 2
    err = capsys.readouterr().err
    assert "--fail" in err and "Traceback" not in err and len(err.strip().splitlines()) == 1
