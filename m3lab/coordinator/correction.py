"""Error correction beside node trading: how a tile found missing leaves the trees.

The rule that lets section 3.5's auction and section 3.2's trading run together: **a tile
that has been found missing stands alone.** When the scanning robot's type 13 arrives, every
robot cuts the tile out of its model's trees: it gets no owner (it is up for auction), no
parent, and the tiles that hung under it hang under nothing (they are placed whenever their
supports stand; a tree edge orders placements, it is not a support). The award (type 15)
gives it to the winner as a tree of its own, and from then on it is *correction work*:

- it is never traded, split off or handed over by a kind 3 ask (a trade or split names
  subtrees by their tiles; a tile whose ownership an auction decides would otherwise be moved
  by two protocols at once, which is how a split once carried another robot's tile and it was
  built twice);
- nothing is hung under it (it is no trade's attach point), so it never waits on anyone;
- news from before the miss about where it hangs (a late type 4 or 5 naming it) is stale.

Every robot hears types 13 and 15 from the scanning robot, in its order (per-sender FIFO),
so every model agrees on this without one more message.
"""

from __future__ import annotations

from dataclasses import dataclass

from m3lab.planning.forest import Forest


def detach(forest: Forest, tile: int) -> int | None:
    """Cut `tile` out of every tree in `forest`: no owner, no parent, no children.
    Returns its old parent, whose count of waiting children changes."""
    parent = forest.parent.get(tile)
    forest.prune_children(tile, set())
    forest.assign(tile, None, None)
    return parent


# ---- the check before placing ---------------------------------------------------------------

@dataclass(frozen=True, slots=True)
class Check:
    """Action: look at the spot of `tile` before placing it (the robot's own short look, not
    the scanning robot's patrol), and answer with Checked.

    A robot makes it before every rebuild (a false "missing" must never put a second tile onto
    a standing one) and, with `AgentSettings.check_before_placing`, before every placement (a
    support taken away since the scanning robot last saw it)."""

    tile: int


@dataclass(frozen=True, slots=True)
class Checked:
    """The check's answer: whether `tile` already stands, and which of its supports do not."""

    tile: int
    standing: bool
    missing_supports: tuple[int, ...] = ()


@dataclass
class CheckStats:
    """How often the checks before placing fired: what they cost and what they caught."""

    made: int = 0
    found_standing: int = 0          # a rebuild found its tile standing (a false "missing")
    found_support_missing: int = 0   # a placement found a support gone

