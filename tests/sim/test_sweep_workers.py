"""`m3lab experiments` gives the same numbers on one worker, on two, and on Ray."""

from __future__ import annotations

import json
import sys

import pytest

from m3lab.cli.main import main

SMALL = ["experiments", "--table", "5", "--case", "Ex. 1", "--case", "Ex. 2", "--seeds", "3", "--json"]
TIMINGS = {"sim_wall_s"}  # the only figures that measure this machine rather than the run


def without_timings(value):
    if isinstance(value, dict):
        return {k: without_timings(v) for k, v in value.items() if k not in TIMINGS}
    if isinstance(value, list):
        return [without_timings(v) for v in value]
    return value


def experiments_json(capsys, *flags: str) -> dict:
    assert main([*SMALL, *flags]) == 0
    return json.loads(capsys.readouterr().out)


def test_one_and_two_workers_give_identical_results(capsys):
    one = experiments_json(capsys, "--workers", "1")
    two = experiments_json(capsys, "--workers", "2")
    assert [c["example"] for c in one["cases"]] == ["Ex. 1", "Ex. 2"]
    assert all(not c["error"] and c["methods"]["trading"]["makespan"]["mean"] > 0 for c in one["cases"])
    assert without_timings(one) == without_timings(two)


def test_ray_without_ray_names_the_extra(capsys, monkeypatch):
    monkeypatch.setitem(sys.modules, "ray", None)
    assert main([*SMALL, "--ray", "local"]) == 2
    err = capsys.readouterr().err.strip()
    assert err == "m3lab experiments: error: ray is not installed: pip install 'm3lab[ray]'"


@pytest.mark.parametrize("flag", ["0", "-1", "two"])
def test_bad_worker_counts_are_refused(capsys, flag):
    assert main([*SMALL, "--workers", flag]) == 2
    assert "--workers" in capsys.readouterr().err


@pytest.mark.slow
def test_local_ray_gives_identical_results(capsys):
    pytest.importorskip("ray")
    one = experiments_json(capsys, "--workers", "1")
    on_ray = experiments_json(capsys, "--ray", "local", "--workers", "2")
    assert without_timings(one) == without_timings(on_ray)
