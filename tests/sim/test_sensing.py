"""The simulated inspection is not the truth: undetermined and false "missing" answers, and the
look before a rebuild that keeps a second tile off a standing one."""

from __future__ import annotations

import json
from dataclasses import replace

import pytest

from m3lab.cli.main import main
from m3lab.coordinator.methods import method_settings
from m3lab.errors import ConfigError
from m3lab.sim.engine import PlacementFaults
from m3lab.sim.run import SimConfig, run
from m3lab.sim.sensing import SensingModel
from m3lab.structure.loader import load_structure


def test_the_model_answers_at_its_rates_and_never_calls_a_missing_tile_present() -> None:
    model = SensingModel(undetermined=0.1, false_missing=0.2)
    standing = [model.answer(0, scan, 1, True) for scan in range(4000)]
    missing = [model.answer(0, scan, 1, False) for scan in range(4000)]
    assert abs(standing.count(0) / 4000 - 0.1) < 0.02 and abs(standing.count(-1) / 4000 - 0.2) < 0.02
    assert 1 not in missing and abs(missing.count(0) / 4000 - 0.1) < 0.02
    with pytest.raises(ConfigError, match="held at 0"):
        SensingModel(false_present=0.01)
    assert 0 < SensingModel().false_missing < 0.02 and 0 < SensingModel().undetermined < 0.02


@pytest.mark.parametrize("method,seed", [("m3lab", 0), ("paper", 1)])
def test_a_false_missing_never_puts_a_second_tile_onto_a_standing_one(method: str, seed: int) -> None:
    agent = replace(method_settings(method), error_correction=True)
    cfg = SimConfig(robots=7, seed=seed, agent=agent, check_invariants=True,
                    faults=PlacementFaults(probability=0.05, sensing=SensingModel(undetermined=0.1, false_missing=0.1)))
    result, trace = run(load_structure("cube:4"), cfg)
    assert result["checks_found_standing"] > 0  # false alarms happened, and the rebuilder's look caught each
    assert result["placed_on_standing"] == 0
    assert result["missing_detected"] == result["placements_failed"] + result["checks_found_standing"]
    assert result["violations"] == 0 and result["order_violations"] == 0 and result["built_once"]


def test_sensing_flags(capsys) -> None:
    assert main(["sim", "--structure", "testbed", "--robots", "2", "--remove", "7", "--sensing-false-missing", "0.2",
                 "--sensing-undetermined", "0.2", "--json"]) == 0
    out = json.loads(capsys.readouterr().out)
    assert out["built_once"] and out["placed_on_standing"] == 0
    assert main(["sim", "--structure", "testbed", "--robots", "2", "--remove", "7", "--perception", "render"]) == 2
    err = capsys.readouterr().err
    assert "--perception render" in err and "0.64 s" in err and len(err.strip().splitlines()) == 1
    assert main(["sim", "--structure", "testbed", "--robots", "2", "--remove", "7", "--sensing-undetermined",
                 "0.6", "--sensing-false-missing", "0.5"]) == 2
    assert "below 1" in capsys.readouterr().err
