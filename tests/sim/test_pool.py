"""map_runs: results in input order whatever the engine, failures kept in place and counted."""

from __future__ import annotations

import os

import pytest

from m3lab.errors import ConfigError
from m3lab.extras import MissingExtra
from m3lab.progress import Progress
from m3lab.sim.pool import RunFailure, failures, map_runs


def square_after(item: tuple[int, float]) -> int:
    """Sleeps first, so that later items can finish before earlier ones."""
    import time

    value, delay = item
    time.sleep(delay)
    return value * value


def fail_on_three(value: int) -> tuple[int, int]:
    if value == 3:
        raise ValueError(f"run {value} refused\nsecond line")
    return value, os.getpid()


ITEMS = [(i, 0.05 * (5 - i)) for i in range(6)]  # the first items are the slowest


def test_in_process_and_pool_give_the_same_results_in_input_order():
    expected = [i * i for i, _ in ITEMS]
    assert map_runs(square_after, ITEMS, workers=1) == expected
    assert map_runs(square_after, ITEMS, workers=2) == expected


def test_one_worker_runs_in_this_process():
    results = map_runs(fail_on_three, [1, 2], workers=1)
    assert {pid for _, pid in results} == {os.getpid()}


def test_a_pool_runs_in_other_processes():
    results = map_runs(fail_on_three, [1, 2, 4, 5], workers=2)
    assert os.getpid() not in {pid for _, pid in results}


@pytest.mark.parametrize("workers", [1, 2])
def test_a_run_that_raises_is_kept_in_place_and_reported(workers, caplog):
    results = map_runs(fail_on_three, [1, 2, 3, 4], workers=workers, label="chaos")
    assert [r[0] for r in results if not isinstance(r, RunFailure)] == [1, 2, 4]
    [failure] = failures(results)
    assert results[2] is failure
    assert (failure.index, failure.item) == (2, 3)
    assert failure.error == "ValueError: run 3 refused"
    assert "Traceback" in failure.details and "fail_on_three" in failure.details
    assert "chaos: run 3 of 4 (3) failed: ValueError: run 3 refused" in caplog.text


def test_progress_counts_failures_and_time_left(capsys):
    map_runs(fail_on_three, [1, 3, 3, 4], workers=1, label="sweep", progress=True)
    err = capsys.readouterr().err
    assert "sweep: 4/4, 2 failed" in err and "s left" in err


def test_progress_line():
    bar = Progress(10, "seeds", enabled=False)
    bar.step()
    bar.step(failed=1)
    assert bar.line().startswith("seeds: 2/10, 1 failed (")


def test_zero_workers_is_refused():
    with pytest.raises(ConfigError, match="--workers 0"):
        map_runs(square_after, ITEMS, workers=0)


def test_no_items():
    assert map_runs(square_after, [], workers=2) == []


def test_ray_missing_names_the_extra(monkeypatch):
    import sys

    monkeypatch.setitem(sys.modules, "ray", None)
    with pytest.raises(MissingExtra, match=r"ray is not installed: pip install 'm3lab\[ray\]'"):
        map_runs(square_after, ITEMS, ray_address="local", workers=2)


@pytest.mark.slow
def test_local_ray_gives_the_same_results_and_failures():
    pytest.importorskip("ray")
    results = map_runs(fail_on_three, [1, 2, 3, 4], ray_address="local", workers=2)
    assert [r[0] for r in results if not isinstance(r, RunFailure)] == [1, 2, 4]
    assert failures(results)[0].error == "ValueError: run 3 refused"
    assert map_runs(square_after, ITEMS, ray_address="local", workers=2) == [i * i for i, _ in ITEMS]
