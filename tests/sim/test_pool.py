"""map_runs: results in input order whatever the engine, failures kept in place and counted."""

from __future__ import annotations

import os
import signal
import subprocess
import sys
import time
from pathlib import Path

import pytest

from m3lab.errors import ConfigError
from m3lab.extras import MissingExtra
from m3lab.progress import Progress
from m3lab.sim.pool import RunFailure, WorkerDied, failures, map_runs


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


def die_on_two(value: int) -> int:
    if value == 2:
        os.kill(os.getpid(), signal.SIGKILL)
    time.sleep(0.2)
    return value


def test_a_worker_that_dies_ends_the_sweep_with_one_error():
    t0 = time.monotonic()
    with pytest.raises(WorkerDied, match="a worker process died"):
        map_runs(die_on_two, [1, 2, 3, 4, 5, 6], workers=2)
    assert time.monotonic() - t0 < 60


SWEEP_THEN_CTRL_C = """
import signal, sys, time
# Ctrl-C as a terminal gives it: a test run started in the background by a shell (`make test &`)
# hands its children SIGINT ignored, and Python then never raises KeyboardInterrupt
signal.signal(signal.SIGINT, signal.default_int_handler)
sys.path.insert(0, {tests!r})
from test_pool import square_after
from m3lab.sim.pool import map_runs
print("started", flush=True)
map_runs(square_after, [(i, 60.0) for i in range(4)], workers=2)
"""


def test_ctrl_c_stops_the_workers_at_once(tmp_path):
    tests = str(Path(__file__).parent)
    proc = subprocess.Popen([sys.executable, "-c", SWEEP_THEN_CTRL_C.format(tests=tests)], stdout=subprocess.PIPE,
                            stderr=subprocess.PIPE, text=True, start_new_session=True)
    assert proc.stdout.readline().strip() == "started"
    time.sleep(8)  # the fork server and both workers are up, each run sleeping its 60 s
    children = _group(proc.pid)
    assert len(children) >= 3  # at least the fork server and the two workers
    os.killpg(proc.pid, signal.SIGINT)  # as Ctrl-C does: the whole process group
    _, err = proc.communicate(timeout=30)
    assert proc.returncode != 0
    assert err.count("Traceback") == 1 and err.rstrip().endswith("KeyboardInterrupt"), err
    time.sleep(1)
    assert not [c for c in children if _alive(c)]


def _group(pgid: int) -> list[int]:
    """Every process of the sweep's process group but its leader."""
    out = subprocess.run(["ps", "-eo", "pid=,pgid="], capture_output=True, text=True).stdout
    pairs = [line.split() for line in out.splitlines()]
    return [int(pid) for pid, group in pairs if int(group) == pgid and int(pid) != pgid]


def _alive(pid: int) -> bool:
    try:
        state = Path(f"/proc/{pid}/stat").read_text().split(")")[-1].split()[0]
    except FileNotFoundError:
        return False
    return state != "Z"
