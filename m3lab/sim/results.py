"""A run's result as users see it (JSON, tables): robots by id, a count never named like a list.

The simulator's result dict keeps indices and positional lists, which its callers compute with;
at the edge (`m3lab sim --json`, the runs in `m3lab experiments --json`) it becomes this.
"""

from __future__ import annotations

from m3lab.ids import RobotIds

#: the simulator's keys that are renamed at the edge (docs/conventions.md: counts vs lists)
RENAMED = {"robots": "robot_count"}


def public_result(result: dict, robot_ids: RobotIds | None = None) -> dict:
    """`result` with `robot_count` for the number of robots and `nodes_built` keyed by robot id."""
    ids = robot_ids or RobotIds.default(int(result["robots"]))
    out = {RENAMED.get(key, key): value for key, value in result.items()}
    if isinstance(out.get("nodes_built"), list):
        out["nodes_built"] = {ids.name(r): n for r, n in enumerate(out["nodes_built"])}
    if isinstance(out.get("robots_failed"), list):
        out["robots_failed"] = [ids.name(r) for r in out["robots_failed"]]
    return out
