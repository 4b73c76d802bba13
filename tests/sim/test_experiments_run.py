"""Small experiment runs through the library and the CLI: every method, from the same draws."""

from __future__ import annotations

import json
import subprocess
import sys

import pytest

from m3lab.cli.main import main
from m3lab.sim.experiments import run_table, summarize_case

M3LAB = [sys.executable, "-m", "m3lab.cli.main"]


@pytest.fixture(scope="module")
def small_table5():
    return run_table(5, [0, 1], m3lab=True, progress_enabled=False, only=["Ex. 1", "Ex. 2"])


def test_small_run_has_every_method_safe_and_complete(small_table5):
    assert [r.case.example for r in small_table5] == ["Ex. 1", "Ex. 2"]
    for result in small_table5:
        assert result.error is None
        assert set(result.runs) == {"trading", "no_trading", "m3lab"}
        for method, runs in result.runs.items():
            assert [r["seed"] for r in runs] == [0, 1]
            for r in runs:
                assert r["violations"] == 0 and r["built_once"], (result.case.example, method)
                assert r["makespan"] >= r["lower_bound"] - 1e-9
                assert r["central_list_makespan"] >= r["lower_bound"] - 1e-9
                assert sum(r["nodes_built"]) == r["structure_size"] == result.case.build().size
        assert all(r["nodes_traded"] == 0 for r in result.runs["no_trading"])


def test_methods_face_the_same_draws(small_table5):
    for result in small_table5:
        for k in range(2):
            bounds = {m: runs[k]["lower_bound"] for m, runs in result.runs.items()}
            central = {m: runs[k]["central_list_makespan"] for m, runs in result.runs.items()}
            assert len(set(bounds.values())) == 1 and len(set(central.values())) == 1
        assert result.runs["trading"][0]["lower_bound"] != result.runs["trading"][1]["lower_bound"]


def test_summary_means_and_ranges_match_the_runs(small_table5):
    result = small_table5[1]
    summary = summarize_case(result)
    runs = result.runs["trading"]
    wait = summary["methods"]["trading"]["wait_after_mean"]
    values = [r["wait_after_mean"] for r in runs]
    assert wait["mean"] == pytest.approx(sum(values) / 2)
    assert (wait["min"], wait["max"]) == (min(values), max(values))
    ratio = summary["makespan_over_lb"]
    assert set(ratio) == {"central", "trading", "no_trading", "m3lab"}
    assert ratio["central"]["min"] >= 1.0 - 1e-9
    assert summary["paper"]["messages_sent"] == 193
    # a Gantt bar for every placement of the first trading run
    assert len(result.gantt) == result.case.build().size
    assert {traded for *_, traded in result.gantt} <= {True, False}


def test_cli_json_parses_and_holds_paper_and_ours(tmp_path, capsys):
    code = main(["experiments", "--table", "5", "--seeds", "2", "--case", "Ex. 1", "--json",
                 "--plot", str(tmp_path)])
    assert code == 0
    data = json.loads(capsys.readouterr().out)
    assert data["table"] == 5 and data["seeds"] == [0, 1]
    (case,) = data["cases"]
    assert case["example"] == "Ex. 1" and case["structure_size"] == 27 and case["robot_count"] == 7
    assert case["paper"]["completion_mean"] == 44.0
    assert set(case["methods"]) == {"trading", "no_trading", "m3lab"}
    assert len(case["runs"]["trading"]) == 2
    assert sorted(p.name for p in tmp_path.iterdir()) == ["fig5.png", "gantt_ex1.png"]
    assert all(p.read_bytes().startswith(b"\x89PNG") for p in tmp_path.iterdir())


def test_cli_refuses_to_overwrite_plots(tmp_path, capsys):
    (tmp_path / "fig5.png").write_bytes(b"mine")
    code = main(["experiments", "--table", "5", "--seeds", "1", "--case", "Ex. 1", "--plot", str(tmp_path)])
    assert code == 2
    assert "already exist" in capsys.readouterr().err
    assert (tmp_path / "fig5.png").read_bytes() == b"mine"


@pytest.mark.parametrize("args, message", [
    (["--table", "4"], "tables are 5, 6 and 1"),
    (["--table", "5", "--seeds", "0"], "--seeds: 0 must be >= 1"),
    (["--table", "5", "--first-seed", "-1"], "--first-seed: -1 must be >= 0"),
    (["--table", "6", "--case", "Ex. 99"], "Ex. 99"),
    (["--table", "5", "--loss", "1.5"], "--loss: 1.5 must be <= 1"),
    (["--table", "5", "--build-time", "normal:4"], "--build-time"),
])
def test_bad_arguments_exit_2_with_one_line(args, message, capsys):
    assert main(["experiments", *args]) == 2
    captured = capsys.readouterr()
    assert captured.out == ""
    assert captured.err.count("\n") == 1 and message in captured.err


def test_bad_argument_in_a_real_process_exits_2_without_traceback():
    proc = subprocess.run(M3LAB + ["experiments", "--table", "five"], capture_output=True, text=True, timeout=300)
    assert proc.returncode == 2
    assert "is not a whole number" in proc.stderr and "Traceback" not in proc.stderr
    assert proc.stdout == ""


def test_a_failed_run_is_reported_and_left_out_of_the_means(monkeypatch):
    import m3lab.sim.experiments as experiments
    from m3lab.sim.engine import SimulationError

    real_run = experiments.run

    def run_failing_seed_1(structure, cfg, prepared):
        if cfg.seed == 1 and cfg.agent.trading:
            raise SimulationError("deadlock for the test")
        return real_run(structure, cfg, prepared)

    monkeypatch.setattr(experiments, "run", run_failing_seed_1)
    (result,) = run_table(5, [0, 1], progress_enabled=False, only=["Ex. 1"])
    assert result.failures == [{"seed": 1, "method": "trading", "error": "deadlock for the test"}]
    assert [r["seed"] for r in result.runs["trading"]] == [0]
    assert [r["seed"] for r in result.runs["no_trading"]] == [0, 1]
    summary = summarize_case(result)
    assert summary["error"] is None and summary["failures"] == result.failures
    assert summary["methods"]["trading"]["makespan"]["mean"] == result.runs["trading"][0]["makespan"]


def test_cli_loss_and_fixed_build_time_reach_the_runs(capsys):
    code = main(["experiments", "--table", "5", "--seeds", "1", "--case", "Ex. 1", "--json",
                 "--loss", "0.3", "--build-time", "fixed:5"])
    assert code == 0
    (case,) = json.loads(capsys.readouterr().out)["cases"]
    for method in ("trading", "no_trading"):
        (run,) = case["runs"][method]
        assert run["loss"] == 0.3 and run["build_time"] == "fixed:5"
        assert run["retransmissions"] > 0 and run["violations"] == 0 and run["built_once"]
        assert case["methods"][method]["completion_over_work"]["mean"] >= 1.0 - 1e-9
    # every tile takes 5 s: the work per robot is 27 * 5 / 7 whatever the seed
    assert case["runs"]["trading"][0]["work_per_robot"] == pytest.approx(27 * 5 / 7)
