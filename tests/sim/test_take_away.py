"""Tiles taken away during the run: the scanning robot's patrol finds them, robots rebuild them,
and a robot's look before placing keeps a tile off a support that has gone."""

from __future__ import annotations

import json
from dataclasses import replace

import pytest

from m3lab.cli.main import main
from m3lab.coordinator.methods import method_settings
from m3lab.errors import ConfigError
from m3lab.sim.engine import PlacementFaults
from m3lab.sim.network import NetworkSettings
from m3lab.sim.run import SimConfig, run
from m3lab.sim.takeaway import TakeAways, TakeAwaySpec
from m3lab.structure.loader import load_structure


def taking(structure: str, robots: int, spec: TakeAwaySpec, seed: int = 0, method: str = "m3lab",
           loss: float = 0.0, probability: float = 0.0) -> tuple[dict, object]:
    agent = replace(method_settings(method), error_correction=True, check_before_placing=True)
    cfg = SimConfig(robots=robots, seed=seed, agent=agent, check_invariants=True,
                    network=NetworkSettings(loss=loss, duplication=loss, jitter_s=0.5 if loss else 0.005),
                    faults=PlacementFaults(probability=probability, take_away=spec))
    return run(load_structure(structure), cfg)


@pytest.mark.parametrize("method,seed,loss,probability", [("m3lab", 0, 0.0, 0.0), ("m3lab", 2, 0.3, 0.1),
                                                          ("paper", 1, 0.0, 0.1)])
def test_random_take_aways_are_found_and_rebuilt(method: str, seed: int, loss: float, probability: float) -> None:
    result, trace = taking("cube:4", 7, TakeAwaySpec(random_count=4), seed, method, loss, probability)
    assert result["taken_away"] == 4 and len(result["taken_away_ids"]) == 4
    assert result["violations"] == 0 and result["order_violations"] == 0 and result["built_once"]
    found = {tile for _, tile in trace.inspector.missing_found}
    assert set(result["taken_away_ids"]) <= found
    assert result["missing_detected"] == result["placements_failed"] + result["taken_away"]
    # found by a patrol within the schedule's bound: one patrol period plus a scan, and the scan in progress
    assert max(result["taken_away_found_after_s"]) <= 30.0 + 2 * 10.0 + 1e-6
    for at, tile in trace.taken:  # taken only when nothing stood on it, and placed again after
        assert any(p.tile == tile and p.start > at for p in trace.placements)


def test_a_named_tile_is_taken_when_nothing_stands_on_it_or_listed_not_taken() -> None:
    structure = load_structure("cube:3")
    bottom = min(structure.to_build(), key=lambda t: structure.tiles[t].position[2])
    top = max(structure.to_build(), key=lambda t: structure.tiles[t].position[2])
    result, trace = taking("cube:3", 3, TakeAwaySpec(named=((bottom, 0.0), (top, 1e6))))
    # the bottom tile: taken right after its placement, before anything stands on it; the top tile's
    # time comes after the structure is complete: never taken
    assert result["taken_away_ids"] == [bottom] and result["not_taken_ids"] == [top]
    assert result["built_once"] and result["violations"] == 0


def test_take_away_rule_never_takes_a_tile_with_something_on_it() -> None:
    structure = load_structure("cube:2")
    lower = [t for t in structure.to_build() if structure.tiles[t].position[2] < 0.5 * max(
        structure.tiles[x].position[2] for x in structure.to_build())]
    tile = lower[0]
    above = next(iter(structure.supports.successors(tile)))
    ways = TakeAways(TakeAwaySpec(named=((tile, 5.0),)), structure, 100.0, 0)
    assert ways.due(6.0, {tile, above}, set()) == []       # something stands on it
    assert ways.due(7.0, {tile}, {above}) == []            # something is being placed on it
    assert ways.due(8.0, {tile}, set()) == [tile] and ways.taken == [(8.0, tile)]


def test_take_away_flag_is_checked_and_reported(capsys) -> None:
    assert main(["sim", "--structure", "testbed", "--robots", "2", "--take-away", "7@20", "--json"]) == 0
    out = json.loads(capsys.readouterr().out)
    assert out["taken_away"] + len(out["not_taken_ids"]) == 1 and out["built_once"] and out["violations"] == 0
    for bad in ("7", "7@x", "99@3", "random:x", "7@-1"):
        assert main(["sim", "--structure", "testbed", "--robots", "2", "--take-away", bad]) == 2
        err = capsys.readouterr().err
        assert "--take-away" in err and len(err.strip().splitlines()) == 1
    with pytest.raises(ConfigError):
        TakeAwaySpec.parse("random:1000", load_structure("testbed"))
