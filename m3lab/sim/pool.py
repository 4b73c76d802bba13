"""Independent runs (seeds, settings, chaos cases) on worker processes or a Ray cluster.

One entry point, `map_runs`, serves `m3lab experiments`, the benches and the chaos suite. The
engines do the scheduling: a `concurrent.futures` process pool on this machine, Ray tasks on a
cluster; this module only hands them the runs, keeps the results in input order and counts
what finished and what failed.

Each run must be independent and deterministic in its item (its seed is in the item), so the
results do not depend on how many workers there are or in which order they finish.

A run that raises is not dropped: its place in the returned list holds a `RunFailure` saying
what raised, it is counted as a failure in the progress line, and it is logged (one line).
"""

from __future__ import annotations

import concurrent.futures as cf
import logging
import multiprocessing
import os
import signal
import sys
import traceback
from collections.abc import Callable, Iterable, Sequence
from dataclasses import dataclass
from typing import Any, TypeVar

from m3lab.errors import ConfigError, M3labError
from m3lab.extras import require
from m3lab.progress import Progress

log = logging.getLogger(__name__)

T = TypeVar("T")
R = TypeVar("R")

LOCAL_RAY = "local"  # `ray_address` for a Ray instance started here, with `workers` CPUs


class WorkerDied(M3labError):
    """A worker process ended without returning (killed, out of memory): the pool is broken."""


@dataclass(frozen=True)
class RunFailure:
    """A run that raised: where it was in the input, the item, and what it raised."""

    index: int
    item: Any
    error: str       # "ExceptionType: message", one line
    details: str     # the worker's traceback

    def __bool__(self) -> bool:  # a failure is never mistaken for a result that is truthy
        return False


def is_failure(result: object) -> bool:
    return isinstance(result, RunFailure)


def failures(results: Iterable[object]) -> list[RunFailure]:
    """The failed runs among `map_runs`'s results, in input order."""
    return [r for r in results if isinstance(r, RunFailure)]


@dataclass(frozen=True)
class _Outcome:
    """What a worker sends back: the result, or the exception as text (it may not pickle)."""

    ok: bool
    value: Any = None
    error: str = ""
    details: str = ""


def _call(func: Callable[[Any], Any], item: Any) -> _Outcome:
    try:
        return _Outcome(True, func(item))
    except Exception as exc:  # a run's failure is data for the caller, not the end of the sweep
        first = str(exc).splitlines()[0] if str(exc) else ""
        return _Outcome(False, error=f"{type(exc).__name__}: {first}".rstrip(": "),
                        details=traceback.format_exc())


def _describe(item: Any, width: int = 80) -> str:
    """An item as the log line names it: its str (give an item class a short __str__), cut to width."""
    text = str(item)
    return text if len(text) <= width else text[:width - 3] + "..."


def default_workers() -> int:
    return os.cpu_count() or 1


def map_runs(func: Callable[[T], R], items: Iterable[T], *, workers: int | None = None,
             ray_address: str | None = None, label: str = "runs", progress: bool | None = None) -> list:
    """`[func(item) for item in items]`, run in parallel; a run that raised gives a RunFailure.

    `func` must be a picklable top-level function and `item` picklable. `workers=None` uses
    os.cpu_count() processes; `workers=1` runs in this process, with no pool. `ray_address`
    runs each item as a Ray task instead: "local" starts a Ray instance here with `workers`
    CPUs, any other value is passed to `ray.init(address=...)` (e.g. "auto" or
    "ray://head:10001"), and the cluster's CPUs decide the parallelism. `progress` draws runs
    done, failures and time left on stderr (None: only when stderr is a terminal).
    """
    items = list(items)
    if workers is not None and workers < 1:
        raise ConfigError(f"--workers {workers}: need at least one worker")
    bar = Progress(len(items), label, progress)
    results: list[Any] = [None] * len(items)

    def settle(index: int, outcome: _Outcome) -> None:
        if outcome.ok:
            results[index] = outcome.value
            bar.step()
        else:
            results[index] = RunFailure(index, items[index], outcome.error, outcome.details)
            bar.step(failed=1)
            log.warning("%s: run %d of %d (%s) failed: %s", label, index + 1, len(items),
                        _describe(items[index]), outcome.error)

    try:
        if ray_address is not None:
            _run_on_ray(func, items, workers, ray_address, settle)
        elif (workers or default_workers()) == 1 or len(items) <= 1:
            for i, item in enumerate(items):
                settle(i, _call(func, item))
        else:
            _run_on_processes(func, items, workers or default_workers(), settle)
    finally:
        bar.close()
    return results


def _run_on_processes(func: Callable, items: Sequence, workers: int,
                      settle: Callable[[int, _Outcome], None]) -> None:
    """A process pool whose workers are forked from a fork server, not from this process, so that
    no lock or thread of this process is copied into them; the server imports `func`'s module
    once, so a worker starts without importing it again (spawn where there is no fork server)."""
    context = _context(func)
    pool = cf.ProcessPoolExecutor(max_workers=min(workers, len(items)), mp_context=context,
                                  initializer=_ignore_interrupts)
    try:
        # submitting starts the workers (through the fork server): a Ctrl-C then stops them too
        futures = {pool.submit(_call, func, item): i for i, item in enumerate(items)}
        for future in cf.as_completed(futures):
            settle(futures[future], future.result())
    except cf.process.BrokenProcessPool as exc:
        _stop(pool)
        raise WorkerDied(f"a worker process died ({exc}); its runs and those queued are lost") from None
    except BaseException:  # Ctrl-C, or the caller's error: stop the runs now, not after them
        _stop(pool)
        raise
    pool.shutdown()


def _ignore_interrupts() -> None:
    """In a worker: Ctrl-C is the caller's to handle (it stops the pool), not one traceback per worker."""
    signal.signal(signal.SIGINT, signal.SIG_IGN)


def _stop(pool: cf.ProcessPoolExecutor) -> None:
    """Cancel the queued runs and end the running ones."""
    processes = list(getattr(pool, "_processes", {}).values())  # no public way before Python 3.14
    pool.shutdown(wait=False, cancel_futures=True)
    for process in processes:
        process.terminate()
    for process in processes:
        process.join(timeout=5)


def _context(func: Callable) -> multiprocessing.context.BaseContext:
    if "forkserver" not in multiprocessing.get_all_start_methods():
        return multiprocessing.get_context("spawn")
    context = multiprocessing.get_context("forkserver")
    module = getattr(func, "__module__", None)
    if module and module != "__main__":
        context.set_forkserver_preload([module])  # only the first pool's module: the server starts once
    return context


def _run_on_ray(func: Callable, items: Sequence, workers: int | None, address: str,
                settle: Callable[[int, _Outcome], None]) -> None:
    """One Ray task per item; Ray schedules them on the cluster's CPUs.

    The Ray connection is made once per process and kept for later sweeps (a local instance
    takes seconds to start); Ray closes it when the process exits.
    """
    ray = require("ray", "ray")
    if not ray.is_initialized():
        try:
            if address == LOCAL_RAY:
                # its workers import what this process imports, as a process pool's do
                ray.init(num_cpus=workers or default_workers(), include_dashboard=False, log_to_driver=False,
                         runtime_env={"env_vars": {"PYTHONPATH": os.pathsep.join(p for p in sys.path if p)}})
            else:
                ray.init(address=address, log_to_driver=False)
        except (ConnectionError, RuntimeError, ValueError) as exc:
            reason = str(exc).splitlines()[0] if str(exc) else type(exc).__name__
            raise ConfigError(f"--ray {address}: cannot start or reach a Ray cluster: {reason}") from None
    remote_call = ray.remote(num_cpus=1)(_call)
    func_ref = ray.put(func)
    pending = {remote_call.remote(func_ref, item): i for i, item in enumerate(items)}
    try:
        while pending:
            done, _ = ray.wait(list(pending), num_returns=1)
            for ref in done:
                settle(pending.pop(ref), ray.get(ref))
    except BaseException:
        for ref in pending:
            ray.cancel(ref)
        raise
