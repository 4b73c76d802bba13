"""The demo's own parts that need no simulated lab: the truth read from a World log, fewer robots."""

from __future__ import annotations

import json
from pathlib import Path

import pytest
import yaml

from m3lab.errors import ConfigError
from m3lab.runtime.demo import EXAMPLE_LAB, lab_with_robots, truth


def test_the_truth_counts_what_stands_at_the_end(tmp_path: Path) -> None:
    events = [{"event": "Release", "time_s": 10, "robot_id": "m3-1", "tile_id": 3, "state": "standing",
               "error_xy_m": 0.004, "error_yaw_rad": 0.01, "reason": ""},
              {"event": "Release", "time_s": 12, "robot_id": "m3-2", "tile_id": 7, "state": "standing",
               "error_xy_m": 0.010, "error_yaw_rad": 0.0, "reason": ""},
              {"event": "TakenAway", "time_s": 20, "tile_id": 7},
              {"event": "Release", "time_s": 25, "robot_id": "m3-2", "tile_id": None, "state": "floor",
               "error_xy_m": None, "error_yaw_rad": None, "reason": "fell"},
              {"event": "NearMiss", "time_s": 26, "robot_ids": ["m3-1", "m3-2"], "gap_m": 0.03},
              {"event": "Collision", "time_s": 27, "robot_ids": ["m3-1", "m3-2"]}]
    log = tmp_path / "world.jsonl"
    log.write_text("".join(json.dumps(e) + "\n" for e in events))
    t = truth(log)
    assert t["standing_ids"] == [3] and t["near_misses"] == 1 and t["collisions"] == 1
    assert t["placement_error_max_m"] == 0.010


def test_fewer_robots_keep_the_scanning_robot_and_their_park_poses(tmp_path: Path) -> None:
    doc = yaml.safe_load(lab_with_robots(EXAMPLE_LAB, 1, tmp_path).read_text())
    assert [r["id"] for r in doc["robots"]] == ["m3-1", "scanner"] and set(doc["park_poses"]) == {"m3-1", "scanner"}
    with pytest.raises(ConfigError, match="--robots 3"):
        lab_with_robots(EXAMPLE_LAB, 3, tmp_path)
