"""Every case of the paper's three tables, a few seeds each: all runs complete and are safe."""

from __future__ import annotations

import pytest

from m3lab.sim.experiments import run_table, summarize_case


@pytest.mark.slow
@pytest.mark.parametrize("table", [5, 6, 1])
def test_every_case_completes_safely(table):
    for result in run_table(table, [0, 1, 2], m3lab=True, progress_enabled=False):
        summary = summarize_case(result)
        assert summary["error"] is None and not summary["failures"], result.case.example
        for method, stats in summary["methods"].items():
            assert stats["violations_total"] == 0 and stats["built_once_all"], (result.case.example, method)
            assert stats["makespan_over_lb"]["min"] >= 1.0 - 1e-9
        # Ex. 12's lopsided robot really starts with one tile: without trading it builds only that
        if result.case.lopsided_robot is not None:
            assert summary["lopsided_robot_built"]["no_trading"] == {"mean": 1.0, "min": 1.0, "max": 1.0}
