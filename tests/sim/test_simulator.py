"""The discrete-event simulator: correctness under loss, determinism, the counts it reports."""

from __future__ import annotations

import statistics
from dataclasses import replace

import numpy as np
import pytest

from m3lab.errors import ConfigError
from m3lab.sim.buildtimes import PAPER_DISTRIBUTION, BuildTimeDistribution, actual_times
from m3lab.sim.network import NetworkSettings
from m3lab.sim.run import SimConfig, no_trading, prepare, run
from m3lab.structure.cube import cube


def test_paper_distribution_mean_is_about_8_07():
    assert PAPER_DISTRIBUTION.mean == pytest.approx(8.07, abs=0.01)
    draws = PAPER_DISTRIBUTION.sample(np.random.default_rng(1), 200_000)
    assert draws.min() >= 0
    assert draws.mean() == pytest.approx(PAPER_DISTRIBUTION.mean, rel=0.01)


@pytest.mark.parametrize("spec", ["tnormal:4", "tnormal:4,-1", "gauss:1,2", "fixed:x", "fixed:0"])
def test_bad_build_time_specs_are_refused(spec):
    with pytest.raises(ConfigError, match="build-time"):
        BuildTimeDistribution.parse(spec)


def test_draws_depend_only_on_seed_and_tile():
    s = cube(4)
    a, b = actual_times(s, PAPER_DISTRIBUTION, 3), actual_times(s, PAPER_DISTRIBUTION, 3)
    c = actual_times(s, PAPER_DISTRIBUTION, 4)
    assert a == b and a != c
    fixed = actual_times(s, BuildTimeDistribution.parse("fixed:2.5"), 3)
    assert set(fixed.values()) == {2.5}


@pytest.mark.parametrize("seed", [0, 1, 2])
@pytest.mark.parametrize("trading", [True, False])
def test_every_tile_is_built_once_with_no_violation(seed, trading):
    s = cube(5)
    cfg = SimConfig(robots=7, seed=seed)
    if not trading:
        cfg = no_trading(cfg)
    result, trace = run(s, cfg)
    assert result["built_once"] and result["violations"] == 0
    assert result["messages_unacked"] == 0
    assert sum(result["nodes_built"]) == 125
    assert result["makespan"] >= result["lower_bound"] - 1e-9
    for robot in range(7):  # no robot places two tiles at once
        mine = sorted((p.start, p.end) for p in trace.placements if p.robot == robot)
        assert all(a[1] <= b[0] + 1e-9 for a, b in zip(mine, mine[1:]))


def test_heavy_loss_still_completes_correctly():
    s = cube(5)
    cfg = SimConfig(robots=7, seed=5, network=NetworkSettings(loss=0.3))
    result, _ = run(s, cfg)
    assert result["built_once"] and result["violations"] == 0
    assert result["retransmissions"] > 0


def test_duplication_is_harmless():
    s = cube(4)
    cfg = SimConfig(robots=4, seed=2, network=NetworkSettings(duplication=0.5))
    result, trace = run(s, cfg)
    assert result["built_once"] and result["violations"] == 0
    assert sum(a.link.stats.duplicates_dropped for a in trace.agents) > 0


def test_a_run_is_deterministic_for_its_seed():
    s = cube(5)
    cfg = SimConfig(robots=7, seed=11, network=NetworkSettings(loss=0.1))
    a, _ = run(s, cfg)
    b, _ = run(s, cfg)
    for key in ("makespan", "messages_sent", "retransmissions", "nodes_traded", "nodes_built"):
        assert a[key] == b[key]


def test_no_trading_follows_the_planned_order():
    s = cube(4)
    cfg = no_trading(SimConfig(robots=4, seed=1))
    ctx, plan = prepare(s, cfg)
    result, trace = run(s, cfg, (ctx, plan))
    for robot in range(4):
        placed = [p.tile for p in sorted(trace.placements, key=lambda p: p.start) if p.robot == robot]
        assert placed == plan.order[robot]
    assert result["nodes_traded"] == 0


def test_message_counts_add_up():
    s = cube(5)
    result, _ = run(s, SimConfig(robots=7, seed=0))
    assert result["messages_sent"] == sum(result["messages_by_type"].values())
    assert result["acks_sent"] >= result["messages_sent"]  # every first copy is acknowledged
    # every placement is told to both N1 neighbours
    assert result["messages_by_type"]["1"] == 2 * 125


def test_trading_balances_a_slow_robot():
    """One robot at a fifth of the speed (as in Table 4's second set): trading moves work off it."""
    s = cube(5)
    base = SimConfig(robots=3, seed=4, distribution=BuildTimeDistribution.parse("fixed:8"), slowdown={0: 5.0})
    traded, _ = run(s, base)
    fixed, _ = run(s, no_trading(base))
    assert traded["nodes_traded"] > 0
    assert traded["nodes_built"][0] < fixed["nodes_built"][0]
    assert traded["makespan"] < 0.8 * fixed["makespan"]


@pytest.mark.slow
def test_trading_beats_no_trading_on_cube_8_over_seeds():
    s = cube(8)
    ratios = {"trade": [], "none": []}
    for seed in range(5):
        cfg = SimConfig(robots=7, seed=seed)
        prep = prepare(s, cfg)
        ratios["trade"].append(run(s, cfg, prep)[0]["makespan_over_lb"])
        ratios["none"].append(run(s, no_trading(cfg), prep)[0]["makespan_over_lb"])
    assert statistics.fmean(ratios["trade"]) < statistics.fmean(ratios["none"])
    assert statistics.fmean(ratios["trade"]) <= 1.10


def test_split_hands_over_work_at_the_end_and_stays_correct():
    s = cube(6)
    waits = {False: [], True: []}
    for seed in range(4):
        for split in (False, True):
            cfg = SimConfig(robots=7, seed=seed)
            cfg.agent = replace(cfg.agent, split=split)
            result, trace = run(s, cfg)
            assert result["built_once"] and result["violations"] == 0
            waits[split].append(result["wait_after_mean"])
            if split:
                assert result["messages_by_type"].get("9", 0) > 0
                new_roots = [a.forest.roots[a.me] for a in trace.agents]
                assert all(r in s.root_candidates for r in new_roots)
    assert statistics.fmean(waits[True]) < statistics.fmean(waits[False])


def test_split_survives_loss():
    s = cube(5)
    cfg = SimConfig(robots=7, seed=8, network=NetworkSettings(loss=0.3))
    cfg.agent = replace(cfg.agent, split=True)
    result, _ = run(s, cfg)
    assert result["built_once"] and result["violations"] == 0


@pytest.mark.parametrize("seed", range(4))
@pytest.mark.parametrize("split,built_batch", [(False, 1), (True, 1), (True, 2)])
def test_loss_and_duplication_together_always_end(seed, split, built_batch):
    s = cube(5)
    cfg = SimConfig(robots=7, seed=seed, network=NetworkSettings(loss=0.3, duplication=0.1))
    cfg.agent = replace(cfg.agent, split=split, built_batch=built_batch)
    result, trace = run(s, cfg)
    assert result["built_once"] and result["violations"] == 0
    assert all(a.stopped for a in trace.agents)


def test_batched_placement_notices_halve_type_1_and_keep_every_run_safe():
    """m3lab's method tells N1 of placements two at a time (type 10): about half the notices."""
    s = cube(6)
    for seed in range(3):
        counts = {}
        for batch in (1, 2):
            cfg = SimConfig(robots=7, seed=seed)
            cfg.agent = replace(cfg.agent, split=True, built_batch=batch)
            result, trace = run(s, cfg)
            assert result["built_once"] and result["violations"] == 0
            assert all(a.stopped for a in trace.agents)
            by_type = result["messages_by_type"]
            counts[batch] = by_type.get("1", 0) + by_type.get("10", 0)  # placement notices
        assert counts[1] == 2 * 216  # every placement to both N1 neighbours, one type 1 each
        assert counts[2] < 0.65 * counts[1]


@pytest.mark.parametrize("method", ["paper", "m3lab"])
def test_example11_completes_for_every_seed(method):
    """Regression: a split from an N2 robot once left the receiver with the preplan's parents.

    On example11 with 4 robots, seed 4, robot 1 took a subtree from robot 3 and hung a tile
    under robot 0's tile 37 (its old model of the tree), so robot 0 waited on 37's children for
    ever. The offer now carries the subtree's parents.
    """
    from m3lab.coordinator.methods import method_settings
    from m3lab.structure.loader import load_structure

    s = load_structure("example11")
    for seed in range(10):
        cfg = SimConfig(robots=4, seed=seed)
        cfg.agent = method_settings(method)
        result, trace = run(s, cfg)  # raises SimulationError on a deadlock
        assert result["built_once"] and result["violations"] == 0, seed
        assert all(a.stopped for a in trace.agents)


def test_the_stranded_part_of_the_wait_after_is_idle_time_while_others_still_start_tiles():
    s = cube(5)
    cfg = SimConfig(robots=7, seed=3)
    result, trace = run(s, cfg)
    done = {r: max(p.end for p in trace.placements if p.robot == r) for r in range(7)}
    starts = [(p.start, p.robot) for p in trace.placements]
    by_robot = []
    for r, end in done.items():
        later = [t for t, q in starts if q != r and t > end]
        by_robot.append(max(later) - end if later else 0.0)
        assert (max(later) if later else end) <= max(done.values())
    assert result["wait_after_stranded_mean"] == pytest.approx(statistics.fmean(by_robot))
    assert 0.0 <= result["wait_after_stranded_mean"] <= result["wait_after_mean"]
    alone, _ = run(s, SimConfig(robots=1, seed=3))
    assert alone["wait_after_stranded_mean"] == 0.0 == alone["wait_after_mean"]
