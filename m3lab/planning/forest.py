"""A set of task trees with build state: the planner's whole plan, or an agent's belief of it.

Phase II works on the true forest; each online agent keeps its own Forest, exact for itself and
its N1 neighbours and possibly stale elsewhere. Trades are scored and checked on a Forest, so
the planner and the agents share one implementation.
"""

from __future__ import annotations

from collections.abc import Iterable

from m3lab.planning.context import PlanningContext
from m3lab.planning.plan import Plan


class Forest:
    def __init__(self, ctx: PlanningContext, plan: Plan) -> None:
        self.ctx = ctx
        self.roots = list(plan.roots)
        self.owner: dict[int, int | None] = dict(plan.owner)
        self.parent = dict(plan.parent)
        self.children: dict[int, set[int]] = {t: set() for t in self.owner}
        for t, p in self.parent.items():
            if p is not None:
                self.children[p].add(t)
        self.built: set[int] = set(ctx.structure.prebuilt)
        self.remaining = [0.0] * len(self.roots)
        self.members: list[set[int]] = [set() for _ in self.roots]
        for t, r in self.owner.items():
            self.remaining[r] += ctx.expected[t]
            self.members[r].add(t)
        self.work = self._all_subtree_work()  # unbuilt work of each tile's unbuilt subtree, kept up to date

    def to_plan(self) -> Plan:
        return Plan(list(self.roots), dict(self.owner), dict(self.parent))

    def is_built(self, tile: int) -> bool:
        return tile in self.built

    def _all_subtree_work(self) -> dict[int, float]:
        work: dict[int, float] = {}
        for r in range(len(self.roots)):
            work.update(self.subtree_work(r))
        for t in self.owner:
            work.setdefault(t, 0.0)
        return work

    def _add_up(self, tile: int | None, delta: float) -> None:
        """Add `delta` to the subtree work of `tile` and of every tile above it."""
        steps = 0
        while tile is not None and steps <= len(self.owner):
            self.work[tile] = self.work.get(tile, 0.0) + delta
            tile = self.parent.get(tile)
            steps += 1

    def mark_built(self, tile: int) -> None:
        if tile in self.built:
            return
        if tile in self.ctx.expected:  # a built tile's descendants are built: only it leaves the sums
            self._add_up(tile, -self.work.get(tile, 0.0))
        self.built.add(tile)
        owner = self.owner.get(tile)
        if owner is not None and tile in self.ctx.expected:
            self.remaining[owner] -= self.ctx.expected[tile]

    def mark_unbuilt(self, tile: int) -> None:
        """A tile believed built turns out missing (section 3.5): it is work again."""
        if tile not in self.built or tile not in self.ctx.expected:
            return
        self.built.discard(tile)
        self._add_up(tile, self.ctx.expected[tile])  # its descendants are built: only it comes back
        owner = self.owner.get(tile)
        if owner is not None:
            self.remaining[owner] += self.ctx.expected[tile]

    def subtree_work(self, robot: int) -> dict[int, float]:
        """Expected work of every unbuilt tile's unbuilt subtree in `robot`'s tree, in one pass."""
        expected, built, children = self.ctx.expected, self.built, self.children
        work: dict[int, float] = {}
        for top in self.members[robot]:
            if top in work or top in built:
                continue
            stack = [(top, False)]
            while stack:
                t, expanded = stack.pop()
                if expanded:
                    work[t] = expected[t] + sum(work[c] for c in children[t] if c not in built)
                    continue
                stack.append((t, True))
                stack.extend((c, False) for c in children[t] if c not in built and c not in work)
        return work

    def unbuilt_subtree(self, tile: int) -> list[int]:
        """`tile` and its unbuilt descendants in its owner's tree (the list of a type 2 request)."""
        out: list[int] = []
        stack = [tile]
        while stack:
            t = stack.pop()
            if t in self.built:
                continue
            out.append(t)
            stack.extend(self.children[t])
        return out

    def move(self, tiles: Iterable[int], head: int, new_parent: int | None, receiver: int, as_root: bool = False) -> None:
        """Give `tiles` (head and its subtree) to `receiver`, hanging `head` under `new_parent`.

        `new_parent` None with `as_root` makes `head` the receiver's new root (a split); without
        it, the head's place in the receiver's tree is not known yet.
        """
        tiles = list(tiles)
        old_parent = self.parent.get(head)
        moved_work = self.work.get(head, 0.0)
        self._add_up(old_parent, -moved_work)
        self._add_up(new_parent, moved_work)
        if old_parent is not None:
            self.children[old_parent].discard(head)
        self.parent[head] = new_parent
        if new_parent is not None:
            self.children[new_parent].add(head)
        for t in tiles:
            giver = self.owner.get(t)  # None: an agent's model did not know the owner
            if giver is not None:
                if t not in self.built:
                    self.remaining[giver] -= self.ctx.expected[t]
                self.members[giver].discard(t)
            if t not in self.built:
                self.remaining[receiver] += self.ctx.expected[t]
            self.members[receiver].add(t)
            self.owner[t] = receiver
        if as_root:
            self.roots[receiver] = head

    def assign(self, tile: int, owner: int | None, parent: int | None) -> None:
        """Record one tile's new owner (None: unknown) and tree parent, as a message reports it."""
        old_owner, old_parent = self.owner.get(tile), self.parent.get(tile)
        if old_parent != parent:
            moved_work = self.work.get(tile, 0.0)
            self._add_up(old_parent, -moved_work)
            self._add_up(parent, moved_work)
        if old_parent is not None and old_parent != parent:
            self.children[old_parent].discard(tile)
        self.parent[tile] = parent
        if parent is not None:
            self.children.setdefault(parent, set()).add(tile)
        if old_owner == owner:
            return
        unbuilt = tile not in self.built
        if old_owner is not None:
            self.members[old_owner].discard(tile)
            if unbuilt:
                self.remaining[old_owner] -= self.ctx.expected[tile]
        if owner is not None:
            self.members[owner].add(tile)
            if unbuilt:
                self.remaining[owner] += self.ctx.expected[tile]
        self.owner[tile] = owner

    def prune_children(self, tile: int, keep: set[int]) -> None:
        """Drop children of `tile` outside `keep`: when a giver hands over a tile and its unbuilt
        subtree, every other child in an older model was built or has moved elsewhere."""
        for c in list(self.children[tile]):
            if c not in keep:
                self.children[tile].discard(c)
                if self.parent.get(c) == tile:
                    self.parent[c] = None
                self._add_up(tile, -self.work.get(c, 0.0))

    def creates_cycle(self, head: int, new_parent: int) -> bool:
        """Would the edge head -> new_parent close a cycle in G_C + child->parent edges?

        This is the project's reading of the paper's rule that "a support is never claimed as
        the child of a node it supports": no robot may ever wait on a robot that waits on it.
        Only unbuilt tiles can wait, so the search runs over unbuilt tiles. When every G_C and
        G_R edge goes level or up, a path cannot come down, which prunes the search to tiles no
        higher than `head`.
        """
        ctx = self.ctx
        ceiling = ctx.height[head] + 1e-9 if ctx.z_monotone else float("inf")
        if ctx.height[new_parent] > ceiling:
            return False
        cons_succ, height, built = ctx.cons_succ, ctx.height, self.built
        seen = {new_parent}
        stack = [new_parent]
        while stack:
            t = stack.pop()
            if t == head:
                return True
            p = self.parent.get(t)
            for n in (*cons_succ[t], p) if p is not None else cons_succ[t]:
                if n not in seen and n not in built and height[n] <= ceiling:
                    seen.add(n)
                    stack.append(n)
        return False
