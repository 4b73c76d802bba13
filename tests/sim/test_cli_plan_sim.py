"""`m3lab plan` and `m3lab sim` from the command line: JSON output and one-line errors."""

from __future__ import annotations

import json
import subprocess
import sys

import pytest

from m3lab.cli.main import main

SIM_KEYS = {"structure_size", "robot_count", "nodes_per_robot_mean", "nodes_per_robot_std", "nodes_traded",
            "wait_during_mean", "wait_after_mean", "completion_mean", "makespan", "lower_bound",
            "messages_sent", "acks_sent", "retransmissions", "broadcasts", "messages_unacked",
            "violations", "built_once", "sim_wall_s", "seed", "version"}


def test_plan_json_has_each_robots_root_and_order(capsys):
    assert main(["plan", "--structure", "testbed", "--robots", "2", "--json"]) == 0
    out = json.loads(capsys.readouterr().out)
    assert [r["build_order"][-1] for r in out["robots"]] == [r["root"] for r in out["robots"]]
    assert sorted(t for r in out["robots"] for t in r["build_order"]) == list(range(3, 15))


def test_plan_plot_writes_a_png(tmp_path, capsys):
    png = tmp_path / "plan.png"
    assert main(["plan", "--structure", "cube:4", "--robots", "4", "--plot", str(png)]) == 0
    assert png.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"


def test_sim_json_has_the_issue_keys(capsys):
    assert main(["sim", "--structure", "cube:4", "--robots", "4", "--seed", "2", "--json"]) == 0
    out = json.loads(capsys.readouterr().out)
    assert SIM_KEYS <= set(out)
    assert out["structure_size"] == 64 and out["built_once"] and out["violations"] == 0


def test_sim_log_is_written_and_never_overwritten(tmp_path, capsys):
    log = tmp_path / "run.jsonl"
    assert main(["sim", "--structure", "cube:3", "--robots", "3", "--log", str(log), "--json"]) == 0
    lines = [json.loads(line) for line in log.read_text().splitlines()]
    assert lines[0]["kind"] == "run" and lines[0]["settings"]["robots"] == 3
    assert {"t", "src", "dst", "type", "seq", "data"} <= set(lines[1]) and lines[1]["kind"] == "message"
    assert sum(1 for line in lines if line["kind"] == "placement") == 27
    assert lines[-1]["kind"] == "summary" and lines[-1]["built_once"]
    assert main(["sim", "--structure", "cube:3", "--robots", "3", "--log", str(log)]) == 2
    assert "exists" in capsys.readouterr().err


@pytest.mark.parametrize("argv, needle", [
    (["plan", "--structure", "cube:x", "--robots", "2"], "cube"),
    (["plan", "--structure", "nosuch.yaml", "--robots", "2"], "unknown structure"),
    (["sim", "--structure", "cube:3", "--robots", "3", "--build-time", "gauss:1"], "build-time"),
    (["plan", "--structure", "cube:2", "--robots", "9"], "root candidates"),
    (["sim", "--structure", "cube:3", "--robots", "3", "--built-batch", "0"], "--built-batch"),
    # argparse's own errors: one line too, not the usage block before it
    (["sim", "--structure", "cube:3", "--robots", "3", "--method", "bogus"], "invalid choice: 'bogus'"),
    (["sim", "--structure", "cube:3"], "--robots"),
    (["urg", "scan", "--port", "loop://", "--no-such-flag"], "unrecognized arguments: --no-such-flag"),
    (["no-such-command"], "invalid choice"),
])
def test_bad_input_is_one_line_and_exit_2(argv, needle):
    proc = subprocess.run([sys.executable, "-m", "m3lab.cli.main", *argv], capture_output=True, text=True)
    assert proc.returncode == 2
    assert "Traceback" not in proc.stderr
    assert needle in proc.stderr
    assert len(proc.stderr.strip().splitlines()) == 1


@pytest.mark.parametrize("argv, split, batch", [
    ([], True, 2),                                   # m3lab's method is the default
    (["--method", "paper"], False, 1),
    (["--method", "paper", "--split"], True, 1),
    (["--no-split", "--built-batch", "3"], False, 3),
])
def test_sim_method_presets_and_overrides(argv, split, batch, capsys):
    assert main(["sim", "--structure", "cube:4", "--robots", "4", "--json", *argv]) == 0
    data = json.loads(capsys.readouterr().out)
    assert (data["split"], data["built_batch"]) == (split, batch)
    assert data["built_once"] and data["violations"] == 0
    notices = data["messages_by_type"].get("1", 0) + data["messages_by_type"].get("10", 0)
    if batch > 1:  # fewer notices than one per placement per N1 neighbour, several in a type 10
        assert notices < 2 * data["structure_size"] and data["messages_by_type"].get("10", 0) > 0
    else:
        assert notices == 2 * data["structure_size"] and "10" not in data["messages_by_type"]
