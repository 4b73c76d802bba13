"""Partitions: the team cut into groups for a while, then healed."""

from __future__ import annotations

import json

import pytest

from m3lab.cli.main import main
from m3lab.errors import ConfigError
from m3lab.ids import RobotIds
from m3lab.sim.network import Network, NetworkSettings, parse_partitions


def test_a_partition_cuts_only_between_groups_and_only_in_its_time() -> None:
    parts = parse_partitions("1,2,3|4,5,6,7@100-160", RobotIds.default(7))
    net = Network(NetworkSettings(partitions=parts), seed=0)
    assert net.delays(0, 1, 120.0) and net.delays(3, 6, 120.0)    # inside a group
    assert net.delays(0, 4, 120.0) == [] and net.delays(6, 2, 100.0) == []   # across: lost
    assert net.delays(0, 4, 99.9) and net.delays(0, 4, 160.0)      # before and after: delivered
    assert net.delays(7, 0, 120.0) and net.delays(4, 7, 120.0)     # the scanning robot, in no group
    assert net.cut == 2


@pytest.mark.parametrize("bad", ["1,2|3@5", "1,2|3@9-5", "1,2@1-5", "1,2|2,3@1-5", "1,9|3@1-5", "1,|,@1-2"])
def test_bad_partitions_are_refused(bad: str) -> None:
    with pytest.raises(ConfigError, match="--partition"):
        parse_partitions(bad, RobotIds.default(3))


@pytest.mark.parametrize("method", ["m3lab", "paper"])
def test_the_team_completes_across_a_long_partition(method: str, capsys) -> None:
    assert main(["sim", "--structure", "cube:4", "--robots", "7", "--method", method, "--loss", "0.1",
                 "--partition", "1,2,3|4,5,6,7@10-130", "--json"]) == 0
    out = json.loads(capsys.readouterr().out)
    assert out["built_once"] and out["violations"] == 0 and out["order_violations"] == 0


def test_partition_with_error_correction(capsys) -> None:
    assert main(["sim", "--structure", "cube:4", "--robots", "7", "--missed-placements", "0.1",
                 "--partition", "1,2|3,4,5,6,7,scanner@20-120", "--json"]) == 0
    out = json.loads(capsys.readouterr().out)
    assert out["built_once"] and out["violations"] == 0 and out["missing_detected"] >= out["placements_failed"]
