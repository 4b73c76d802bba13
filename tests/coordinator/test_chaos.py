"""A sample of the chaos suite (m3lab.sim.chaos): hostile networks and missed placements, every
agent's invariants checked after every event; the whole suite is bench/bench_chaos.py."""

from __future__ import annotations

import pytest

from m3lab.sim.chaos import SMALL, ChaosSpec, chaos_specs, check_run, passed, run_suite, tally


def test_fifty_seeded_runs_on_small_structures_all_end_with_every_tile_once_and_no_violation():
    specs = chaos_specs(50, seed=12, structures=SMALL)
    assert {s.structure for s in specs} == set(SMALL)
    assert any(s.missed for s in specs) and any(s.trading for s in specs) and any(s.jitter_s > 1 for s in specs)
    assert any(s.missed and s.trading for s in specs) and any(s.take_away for s in specs)
    assert any(s.false_missing for s in specs) and any(s.partition for s in specs)
    counts = tally(run_suite(specs, workers=1))
    assert passed(counts), counts["failed_runs"]
    assert counts["hangs"] == counts["invariant_breaks"] == counts["violations"] == counts["order_violations"] == 0


def test_the_suite_is_the_same_for_the_same_seed():
    assert chaos_specs(20, seed=3) == chaos_specs(20, seed=3)
    assert chaos_specs(20, seed=3) != chaos_specs(20, seed=4)


@pytest.mark.parametrize("spec", [
    # the issue's three hangs
    ChaosSpec(0, "cube:6", 7, 0, "m3lab", True, 0.3, 0.3, 3.0),
    ChaosSpec(1, "cube:5", 7, 7, "m3lab", False, 0.0, 0.0, 0.005, 0.1),
    ChaosSpec(2, "testbed", 2, 50, "paper", False, 0.3, 0.3, 0.5, 0.3),
], ids=["cube6-loss-dup-jitter", "cube5-misses-seed7", "testbed-inspector-ends"])
def test_the_issues_hangs_end(spec):
    out = check_run(spec)
    assert out["outcome"] == "ok", out.get("error")
    assert out["violations"] == out["order_violations"] == 0 and out["built_once"]
    assert out["robots_gave_up_ending"] == 0


@pytest.mark.slow
def test_the_whole_chaos_suite():
    counts = tally(run_suite(chaos_specs(1000, seed=0)))
    assert passed(counts), counts["failed_runs"]
