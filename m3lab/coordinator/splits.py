"""Splits (type 9, the paper's future work): an idle robot takes a subtree with a root of its own.

The giver chooses the subtree (only it knows its tree exactly and which tile it is placing);
kind 3 asks hand over one ready tile that many others wait on ("longest chain first" spread
over neighbours). The hand-over itself is the trade's (`Trading._give`, `Trading._receive`).
"""

from __future__ import annotations

from m3lab.coordinator.events import Output
from m3lab.coordinator.messages import NO_PARENT, Message, MsgType


class Splits:
    """Mixin of AssemblyAgent: asking for, choosing and taking splits (type 9)."""

    def _ask_for_split(self, out: Output, wait: bool = True) -> bool:
        """Ask the busiest robot I talk to for a subtree (type 9): my tree is done, or I am idle.

        True while a request is out, or (with `wait`) while a busy robot that declined may be
        asked again after its cooldown. A robot with nothing left is never asked again. N1
        neighbours come first, busiest first, skipping those known to have under two tiles
        left; N2 robots after them.
        """
        if self.pending_split is not None:
            return True
        rem = self.forest.remaining
        now = self.now
        pool = self.n1 if self.settings.split_ask == "n1" else self.neighbours()
        candidates = [r for r in pool if r not in self.split_declined and r not in self.known_finished
                      and not (r in self.n1 and rem[r] < 2 * self.ctx.mean_build_time - 1e-6)]
        ask = [r for r in candidates if self.split_retry_at.get(r, 0.0) <= now]
        if not ask:
            if not candidates or not wait:
                return False
            # busy robots that could not split just now: ask again once their cooldown ends
            if not self.split_timer_set:
                self.split_timer_set = True
                wake = min(self.split_retry_at[r] for r in candidates)
                out.timers.append((max(wake - now, 1e-3), ("split",)))
            return True
        peer = min(ask, key=lambda r: (r not in self.n1, -rem[r], r))
        msg = self._send(peer, MsgType.SPLIT_REQUEST, (0,), out)
        self.pending_split = (msg.seq, peer)
        return True

    def _on_split_message(self, msg: Message, now: float, out: Output) -> None:
        """Type 9, the split of the paper's future work, chosen by the robot that gives.

        (0,) asks for a subtree with its own valid root; (3, c) asks for a ready tile with more
        than c tiles on the chain above it (`_choose_urgent`); (1, request seq, k, head, then the
        k - 1 other tiles each with its parent, m, built supports...) offers one; (2, request
        seq, busy) declines, busy 0 meaning that the giver has too little left ever to split
        (under two mean build times; asking it again would only cost messages). The giver chooses
        because only it knows its tree exactly and which tile it is placing, and it sends the
        subtree's parents because the asker may be an N2 robot with an old model of its tree.
        """
        kind = msg.data[0]
        if kind in (0, 3):
            tiles = None if self.trades_held else self._choose_split() if kind == 0 else self._choose_urgent(msg.data[1])
            if tiles is None:
                busy = 1 if self.trades_held or self._may_split_later() else 0  # 0: never ask me again
                self._send(msg.src, MsgType.SPLIT_REQUEST, (2, msg.seq, busy), out)
                return
            f = self.forest
            built = sorted({s for t in tiles for s in self.ctx.cons_pred[t] if s in f.built and s not in tiles})
            parents = [f.parent.get(t) for t in tiles[1:]]
            pairs = [x for t, p in zip(tiles[1:], parents) for x in (t, NO_PARENT if p is None else p)]
            self._send(msg.src, MsgType.SPLIT_REQUEST,
                       (1, msg.seq, len(tiles), tiles[0], *pairs, len(built), *built), out)
            self._give(tiles, msg.src, out, as_root=True)
            return
        pending = self.pending_split
        if pending is None or pending != (msg.data[1], msg.src):  # seqs number each channel: match the peer too
            return
        self.pending_split = None
        self.urgent_ask = None
        self.version += 1
        if kind == 2:
            if msg.data[2]:
                self.split_retry_at[msg.src] = now + self.settings.refused_cooldown_s
            else:
                self.split_declined.add(msg.src)
            return
        k = msg.data[2]
        body = msg.data[4:2 + 2 * k]  # (tile, parent) pairs after the head
        tiles = [msg.data[3], *body[0::2]]
        parents = {t: (None if p == NO_PARENT else p) for t, p in zip(body[0::2], body[1::2])}
        m = msg.data[2 + 2 * k]
        for s_ in msg.data[3 + 2 * k:3 + 2 * k + m]:
            self._learn_built(s_, msg.src, now, out)  # counts of my other tiles it supports go down too
        self._receive(tiles, None, out, as_root=True, parents=parents, giver_knows=msg.src)

    def _may_split_later(self) -> bool:
        """Whether an asker should try me again: a split needs two mean build times of my work
        left, and my work only shrinks unless a trade or split brings me more."""
        return self.forest.remaining[self.me] >= 2 * self.ctx.mean_build_time - 1e-6

    def _choose_split(self) -> list[int] | None:
        """My subtree with a root candidate at its head and nearest half my remaining work.

        The tile I am placing cannot go. When it lies inside the chosen subtree, the branch that
        holds it is cut off at the nearest root candidate above it (it, or the top of its
        column) and stays with me as a tree of its own: both trees then end in a valid root, and
        the receiver need not wait for my placement. This is what lets a robot hand over the
        last stretch of its top layer, whose tiles otherwise wait on each other. Cutting above
        the placed tile (`cut_columns`) also lets its root go while it places a lower tile of
        another column; that is tried only when no subtree fits otherwise (seeds 0-39, wait
        after: Ex. 3 8.8 -> 8.3 s, Ex. 4 8.6 -> 8.8 s, Ex. 5 7.9 -> 7.8 s; always cutting
        made Ex. 5 worse, 8.4 s).
        """
        f = self.forest
        left = f.remaining[self.me]
        if not self.settings.trading or left < 2 * self.ctx.mean_build_time - 1e-6:
            return None
        roots_ok = self.root_candidates
        building = self.building
        blocked = {building}
        if self.pending is not None:  # the tile a trade I asked for hangs under stays, and so do the tiles above it
            node = self.pending.trade.parent
            while node is not None and node not in blocked:
                blocked.add(node)
                node = f.parent.get(node)
        best: tuple[bool, float, int] | None = None
        for t in f.members[self.me]:
            if t in f.built or t not in roots_ok or t in blocked or t in self.auction_round:
                continue
            work = f.work[t]
            inside, kept = self._branch_kept(t)
            if inside:
                if kept is None or (kept != building and not self.settings.cut_columns):
                    continue
                work -= f.work[kept]
            elif t == f.roots[self.me] and not (building is not None and f.parent.get(building) is None):
                continue  # my root may go only when the tile I am placing is, or becomes, a root
            if work > left / 2 + 1e-6:
                continue
            whole = not inside or kept == building  # no column of mine is cut: preferred
            key = (whole, work, -t)
            if best is None or key > best:
                best = key
        if best is None:
            return None
        head = -best[2]
        _, kept = self._branch_kept(head)
        if kept is not None:
            above = f.parent[kept]
            f.prune_children(above, set(f.children[above]) - {kept})
            self.unbuilt_children[above] = self._waiting_children(above)
        if head == f.roots[self.me]:
            f.roots[self.me] = kept if kept is not None else building
        return f.unbuilt_subtree(head)

    def _choose_urgent(self, above: int) -> list[int] | None:
        """For a kind 3 ask: a ready tile with more than `above` tiles on the chain above it, one
        that I will not place next, with the tiles from it up to the nearest root candidate
        (its column, in a cube); None when I have no such tile.

        Other branches hanging from that stretch must end in root candidates: they stay with me
        as trees of their own, as in `_choose_split`. If my root goes, the largest of them is my
        root. This is list scheduling's "longest chain first" spread over neighbours: without
        it, a robot that drew long placements sits on a backlog of tiles that others wait on
        while its neighbours place top tiles that nothing waits on.
        """
        if not self.settings.trading:
            return None
        f, ctx = self.forest, self.ctx
        ready = sorted((p, t) for p, t in set(self.heap) if self._is_ready(t))
        if len(ready) < 2:
            return None
        mine_next = ready[0][1]
        # the tile I am placing stays, and so does the tile a trade I asked for will hang under
        blocked = {self.building, self.pending.trade.parent if self.pending else None}
        for _, tile in ready[1:]:
            if ctx.supported_count[tile] <= above:
                continue
            path = [tile]
            while path[-1] not in self.root_candidates and f.parent.get(path[-1]) is not None:
                path.append(f.parent[path[-1]])
            head = path[-1]
            if head not in self.root_candidates or any(p in f.built or p in blocked or p in self.auction_round for p in path):
                continue
            on_path = set(path)
            if mine_next in on_path:
                continue
            cut = [c for p in path[1:] for c in f.children[p] if c not in on_path and c not in f.built]
            if any(c not in self.root_candidates for c in cut) or (head == f.roots[self.me] and not cut):
                continue
            for p in path[1:]:
                f.prune_children(p, on_path)
                self.unbuilt_children[p] = self._waiting_children(p)
            if head == f.roots[self.me]:  # my root goes: the largest branch cut off is my root now
                f.roots[self.me] = max(cut, key=lambda c: (f.work[c], -c))
            return [head, *reversed(path[:-1])]
        return None

    def _ask_for_urgent(self, ready: int, out: Output) -> bool:
        """About to place `ready`, which at most `steal_below` tiles wait on: ask the N1 neighbour
        with the most ready tiles that more tiles wait on (at least `steal_backlog` in my model,
        one of which it is likely placing) for one of them (type 9, kind 3). I wait for the
        answer (a round trip) up to `steal_wait_s`, then take the best of my heap; an answer that
        comes later is still taken."""
        mine = self.ctx.supported_count[ready]
        if mine > self.settings.steal_below:
            return False
        now = self.now
        best: tuple[int, int] | None = None
        for r in self.n1:
            if r in self.known_finished or r in self.split_declined or self.split_retry_at.get(r, 0.0) > now:
                continue
            urgent = sum(1 for t in self._ready_in_model(r) if self.ctx.supported_count[t] > mine)
            if urgent >= self.settings.steal_backlog and (best is None or urgent > best[0]):
                best = (urgent, r)
        if best is None:
            return False
        msg = self._send(best[1], MsgType.SPLIT_REQUEST, (3, mine), out)
        self.pending_split = (msg.seq, best[1])
        self.urgent_ask = msg.seq
        out.timers.append((self.settings.steal_wait_s, ("steal", msg.seq)))
        return True

    def _branch_kept(self, head: int) -> tuple[bool, int | None]:
        """Whether the tile I am placing lies in `head`'s subtree, and if so the branch I keep:
        the root candidate nearest above that tile (itself included) and below `head`, or None
        when there is none and the subtree cannot go."""
        node, kept = self.building, None
        while node is not None:
            if node == head:
                return True, kept
            if kept is None and node in self.root_candidates:
                kept = node
            node = self.forest.parent.get(node)
        return False, None
