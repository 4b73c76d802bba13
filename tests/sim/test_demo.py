"""`m3lab demo` is section 6's experiment on the simulated lab; the Table 5 experiment it printed
before is `m3lab experiments --table 5`."""

from __future__ import annotations

import json
import subprocess
import sys

import pytest

from m3lab.cli.main import main


def test_table_5_beside_the_paper_stays_reachable(capsys):
    assert main(["experiments", "--table", "5", "--seeds", "1"]) == 0
    out = capsys.readouterr().out
    for case, size, paper_messages in [("Ex. 1", "27", "76"), ("Ex. 6", "512", "1454")]:
        row = next(line for line in out.splitlines() if line.startswith(case) and f" {size} " in line)
        assert paper_messages in row


def test_demo_refuses_more_robots_than_the_lab_has_and_a_full_out(tmp_path, capsys):
    assert main(["demo", "--robots", "5", "--out", str(tmp_path / "d")]) == 2
    assert "--robots 5" in capsys.readouterr().err
    (tmp_path / "full").mkdir()
    (tmp_path / "full" / "x").write_text("")
    assert main(["demo", "--out", str(tmp_path / "full")]) == 2
    assert "not empty" in capsys.readouterr().err


@pytest.mark.slow
def test_the_demo_builds_the_testbed_and_rebuilds_what_was_taken(tmp_path):
    done = subprocess.run([sys.executable, "-m", "m3lab.cli.main", "demo", "--out", str(tmp_path / "demo"), "--json"],
                          capture_output=True, text=True, timeout=3600)
    assert done.returncode == 0, done.stderr[-3000:]
    result = json.loads(done.stdout.splitlines()[-1])
    assert result["placed"] == result["structure_size"] == 12 and result["violations"] == 0
    assert result["missing_detected"] >= result["taken_away"] >= 1 and result["robot_processes"] == 3
