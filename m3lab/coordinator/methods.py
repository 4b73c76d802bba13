"""The named trading methods: the paper's, and m3lab's own, as presets of the agent's settings.

The agent's defaults are the paper's method, so that the paper is what a bare `AgentSettings()`
reproduces. m3lab's method adds the paper's future work and a cheaper way of telling
neighbours about placements; the command line runs it unless `--method paper` is given.
"""

from __future__ import annotations

from dataclasses import replace

from m3lab.coordinator.agent import AgentSettings
from m3lab.errors import ConfigError

#: setting overrides per method, on top of the agent's (the paper's) defaults
METHODS: dict[str, dict[str, object]] = {
    "paper": {},
    # splits (type 9): an idle robot takes a subtree with its own root from a busy one;
    # placements are told to N1 two at a time, and at once when they support a neighbour's tile;
    # when no other subtree fits, a split may cut off the column the giver is placing in;
    # a robot about to place a tile that (almost) nothing waits on first asks a neighbour with a
    # backlog of ready tiles that others wait on for one of them (type 9, kind 3)
    "m3lab": {"split": True, "built_batch": 2, "cut_columns": True, "steal_urgent": True},
}
DEFAULT_METHOD = "m3lab"


def method_settings(method: str, base: AgentSettings | None = None) -> AgentSettings:
    """`base` (default: the paper's settings) with the named method's overrides."""
    try:
        overrides = METHODS[method]
    except KeyError:
        raise ConfigError(f"unknown trading method {method!r} (known: {', '.join(METHODS)})") from None
    return replace(base or AgentSettings(), **overrides)
