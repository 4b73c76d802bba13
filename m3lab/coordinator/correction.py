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

from m3lab.planning.forest import Forest


def detach(forest: Forest, tile: int) -> int | None:
    """Cut `tile` out of every tree in `forest`: no owner, no parent, no children.
    Returns its old parent, whose count of waiting children changes."""
    parent = forest.parent.get(tile)
    forest.prune_children(tile, set())
    forest.assign(tile, None, None)
    return parent
