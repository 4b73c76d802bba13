"""Tile classification (section 3.4.3): physical support p_i against virtual support v_i.

The paper's rules, with its thresholds (t_r = 0.7, support under 100 points counts as 0):
- v_i = 0: occluded (the virtual Kinect would not see the tile from here);
- v_i > 0 and p_i = 0: missing;
- v_i > 0, p_i > 0 and r = min(v_i / p_i, p_i / v_i) <= t_r: missing;
- otherwise present.
"""

from __future__ import annotations

import enum
from collections.abc import Iterable, Mapping
from dataclasses import dataclass


class TileState(str, enum.Enum):
    PRESENT = "present"
    MISSING = "missing"
    OCCLUDED = "occluded"


@dataclass(frozen=True)
class ClassifySettings:
    ratio_threshold: float = 0.7   # t_r
    min_support: int = 100         # support below this many points is set to 0


def classify(physical: int, virtual: int, settings: ClassifySettings = ClassifySettings()) -> TileState:
    """One tile's state from its physical (p_i) and virtual (v_i) support counts."""
    p = physical if physical >= settings.min_support else 0
    v = virtual if virtual >= settings.min_support else 0
    if v == 0:
        return TileState.OCCLUDED
    if p == 0:
        return TileState.MISSING
    r = min(v / p, p / v)
    return TileState.PRESENT if r > settings.ratio_threshold else TileState.MISSING


def merge_states(views: Iterable[Mapping[int, tuple[TileState, int]]]) -> dict[int, TileState]:
    """One state per tile from several views, each giving (state, v_i) per tile.

    A tile occluded in every view stays occluded. Otherwise the views that see it vote, each
    with its virtual support v_i, so a view that sees the tile well outweighs one that barely
    does; a tie goes to missing, the state that makes a robot look again rather than build on it.
    """
    votes: dict[int, dict[TileState, int]] = {}
    for view in views:
        for tile, (state, v) in view.items():
            tally = votes.setdefault(tile, {})
            if state is not TileState.OCCLUDED:
                tally[state] = tally.get(state, 0) + v
    out = {}
    for tile, tally in votes.items():
        if not tally:
            out[tile] = TileState.OCCLUDED
        else:
            present, missing = tally.get(TileState.PRESENT, 0), tally.get(TileState.MISSING, 0)
            out[tile] = TileState.PRESENT if present > missing else TileState.MISSING
    return out


def sensing_vector(states: Mapping[int, TileState]) -> dict[int, int]:
    """Section 3.5's q^s: 1 definitely present, -1 missing, 0 undetermined (occluded)."""
    value = {TileState.PRESENT: 1, TileState.MISSING: -1, TileState.OCCLUDED: 0}
    return {tile: value[state] for tile, state in sorted(states.items())}
