"""The sans-I/O agent, driven by hand: acknowledgements, duplicates, forwarding, confirmations."""

from __future__ import annotations

from m3lab.coordinator.agent import (
    AgentSettings, AssemblyAgent, Build, Output, PendingTrade, PlacementDone, StartSignal, TimerFired,
)
from m3lab.coordinator.messages import Message, MsgType
from m3lab.planning.context import PlanningContext
from m3lab.planning.planner import make_plan
from m3lab.planning.roots import ring_neighbours
from m3lab.planning.trades import Trade
from m3lab.sim.buildtimes import PAPER_DISTRIBUTION, expected_times
from m3lab.structure.cube import cube


def team(n=4, robots=4, **settings):
    s = cube(n)
    ctx = PlanningContext.of(s, expected_times(s, PAPER_DISTRIBUTION))
    plan = make_plan(ctx, robots).plan
    n1 = ring_neighbours(s, plan.roots)
    agents = [AssemblyAgent(r, ctx, plan, n1[r], AgentSettings(**settings)) for r in range(robots)]
    for a in agents:
        a.n1_of = {r: n1[r] for r in range(robots)}
    return ctx, plan, agents


def kinds(messages):
    return sorted((m.dst, int(m.type)) for m in messages)


def test_start_is_relayed_and_a_ready_tile_is_built():
    ctx, plan, agents = team()
    out = agents[0].handle(StartSignal(), 0.0)
    starts = [m for m in out.messages if m.type == MsgType.START]
    assert {m.dst for m in starts} >= set(agents[0].n1)
    assert len(out.actions) == 1 and isinstance(out.actions[0], Build)
    tile = out.actions[0].tile
    assert plan.owner[tile] == 0
    assert all(s in ctx.structure.prebuilt for s in ctx.cons_pred[tile]), "first tile must need no support"


def test_every_point_to_point_message_is_acked_and_duplicates_are_not_reprocessed():
    ctx, plan, agents = team()
    a = agents[1]
    a.handle(StartSignal(), 0.0)
    other = a.n1[0]
    tile = next(t for t, r in plan.owner.items() if r == other)
    msg = Message(other, 1, MsgType.BUILT, 1, (tile,))
    out1 = a.handle(msg, 1.0)
    out2 = a.handle(msg, 1.5)
    for out in (out1, out2):
        acks = [m for m in out.messages if m.type == MsgType.ACK]
        assert [(m.dst, m.data) for m in acks] == [(other, (1,))]
    assert a.link.stats.duplicates_dropped == 1
    assert tile in a.forest.built


def test_unacked_message_is_retransmitted_with_backoff_until_acked():
    ctx, plan, agents = team()
    a = agents[0]
    out = a.handle(StartSignal(), 0.0)
    tile = out.actions[0].tile
    out = a.handle(PlacementDone(tile), 5.0)
    built = [m for m in out.messages if m.type == MsgType.BUILT]
    assert {m.dst for m in built} == set(a.n1)
    msg = built[0]
    delays = []
    token = ("rtx", msg.dst, msg.seq)
    for _ in range(3):
        out = a.handle(TimerFired(token), 10.0)
        resent = [m for m in out.messages if m.seq == msg.seq]
        assert resent == [msg]
        delays.append(next(d for d, t in out.timers if t == token))
    assert delays == sorted(delays) and delays[-1] <= a.settings.retry.max_timeout_s
    a.handle(Message(msg.dst, 0, MsgType.ACK, 0, (msg.seq,)), 11.0)
    out = a.handle(TimerFired(token), 20.0)
    assert not [m for m in out.messages if m.seq == msg.seq]


def test_confirmation_request_is_answered_with_type_1_only_when_built():
    ctx, plan, agents = team()
    a = agents[0]
    out = a.handle(StartSignal(), 0.0)
    tile = out.actions[0].tile
    asker = 2
    out = a.handle(Message(asker, 0, MsgType.CONFIRM_REQUEST, 1, (tile, asker)), 1.0)
    assert not [m for m in out.messages if m.type == MsgType.BUILT and m.dst == asker]
    a.handle(PlacementDone(tile), 3.0)
    out = a.handle(Message(asker, 0, MsgType.CONFIRM_REQUEST, 2, (tile, asker)), 4.0)
    assert [(m.dst, m.data) for m in out.messages if m.type == MsgType.BUILT] == [(asker, (tile,))]


def test_trade_request_for_a_tile_being_built_is_refused():
    ctx, plan, agents = team()
    giver = agents[0]
    out = giver.handle(StartSignal(), 0.0)
    building = out.actions[0].tile
    receiver = giver.n1[0]
    out = giver.handle(Message(receiver, 0, MsgType.TRADE_REQUEST, 1, (1, building)), 1.0)
    answers = [m for m in out.messages if m.type == MsgType.TRADE_ANSWER]
    assert [(m.dst, m.data) for m in answers] == [(receiver, (0, 1))]
    assert giver.forest.owner[building] == 0


def test_accepted_trade_moves_the_subtree_and_forwards_later_support_messages():
    ctx, plan, agents = team(n=4, robots=4)
    giver, receiver_id = agents[0], agents[0].n1[0]
    giver.handle(StartSignal(), 0.0)
    f = giver.forest
    head = next(t for t in sorted(f.members[0]) if t != f.roots[0] and t != giver.building
                and f.unbuilt_subtree(t) and giver.building not in f.unbuilt_subtree(t)
                and any(s not in f.built for s in ctx.cons_pred[t]))
    tiles = f.unbuilt_subtree(head)
    out = giver.handle(Message(receiver_id, 0, MsgType.TRADE_REQUEST, 1, (len(tiles), *tiles)), 1.0)
    assert [(m.dst, m.data) for m in out.messages if m.type == MsgType.TRADE_ANSWER] == [(receiver_id, (1, 1))]
    lost = [m for m in out.messages if m.type == MsgType.NODES_LOST]
    assert {m.dst for m in lost} == set(giver.n1) - {receiver_id}
    assert all(f.owner[t] == receiver_id for t in tiles)
    # a robot outside the giver's knowledge builds a support of the traded head: the giver forwards it
    support = next(s for s in ctx.cons_pred[head] if s not in f.built)
    out = giver.handle(Message(3, 0, MsgType.SUPPORT_BUILT, 2 if receiver_id == 3 else 1, (support, head)), 2.0)
    fwd = [m for m in out.messages if m.type == MsgType.SUPPORT_BUILT]
    assert [(m.dst, m.data) for m in fwd] == [(receiver_id, (support, head))]


def test_a_trade_is_told_with_type_4_to_every_n1_neighbour_the_giver_included():
    """Section 3.2.2: the giver does not know where the nodes will hang until type 4 says so."""
    ctx, plan, agents = team(n=4, robots=4)
    for a in agents:
        a.handle(StartSignal(), 0.0)
    receiver = agents[0]
    f = receiver.forest
    g_r = ctx.structure.route_graph
    trade = next(
        Trade(0.0, head, parent, tuple(f.unbuilt_subtree(head)), f.owner[head], 0, 0.0)
        for parent in sorted(f.members[0]) if parent != receiver.building
        for head in sorted(g_r.predecessors(parent))
        if f.owner.get(head) in receiver.n1 and head != f.roots[f.owner[head]]
        and head != agents[f.owner[head]].building
        and agents[f.owner[head]].building not in f.unbuilt_subtree(head)
        and not f.creates_cycle(head, parent)
    )
    giver = agents[trade.giver]
    request, _ = receiver.link.send(trade.giver, MsgType.TRADE_REQUEST, (len(trade.tiles), *trade.tiles))
    out = giver.handle(request, 1.0)
    answer = next(m for m in out.messages if m.type == MsgType.TRADE_ANSWER)
    assert answer.data == (1, 1)
    assert all(giver.forest.owner[t] == 0 for t in trade.tiles)
    assert giver.forest.parent[trade.head] is None  # not known yet
    receiver.pending = PendingTrade(1, trade)
    out = receiver.handle(answer, 1.1)
    told = [m for m in out.messages if m.type == MsgType.NODES_RECEIVED]
    assert {m.dst for m in told} == set(receiver.n1)
    assert receiver.forest.parent[trade.head] == trade.parent
    to_giver = next(m for m in told if m.dst == trade.giver)
    giver.handle(to_giver, 1.2)
    assert giver.forest.parent[trade.head] == trade.parent
    assert trade.head in giver.forest.children[trade.parent]


def test_with_built_batch_placements_are_told_two_at_a_time_but_supports_of_a_neighbours_tile_at_once():
    ctx, plan, agents = team(n=6, robots=7, built_batch=2)
    agent = agents[0]
    out = agent.handle(StartSignal(), 0.0)
    untold = {r: [] for r in agent.n1}
    urgent_seen = batched_seen = False
    now = 0.0
    while out.actions:
        tile = out.actions[0].tile
        f = agent.forest
        urgent = {r for r in agent.n1 if any(f.owner.get(s) == r and s not in f.built for s in ctx.cons_succ[tile])}
        now += 1.0
        out = agent.handle(PlacementDone(tile), now)
        told = {m.dst: m.data for m in out.messages if m.type in (MsgType.BUILT, MsgType.BUILT_LIST)}
        assert all(len(m.data) == 1 for m in out.messages if m.type == MsgType.BUILT)  # type 1 stays one node
        for r in agent.n1:
            untold[r].append(tile)
            if r in urgent or len(untold[r]) == 2:
                assert told.get(r) == tuple(untold[r]), (tile, r, told)
                urgent_seen |= r in urgent and len(untold[r]) == 1
                batched_seen |= len(untold[r]) == 2
                untold[r] = []
            else:
                assert r not in told, (tile, r, told)
        if agent.finished:
            break
    assert urgent_seen and batched_seen, "the plan had both kinds of placement"
    if agent.finished:  # finishing tells everything still untold
        assert all(not v for v in agent.untold.values())


def test_with_built_batch_a_neighbour_hears_the_untold_placements_before_it_gets_tiles():
    ctx, plan, agents = team(n=6, robots=7, built_batch=2)
    agent = agents[0]
    out = agent.handle(StartSignal(), 0.0)
    tile = out.actions[0].tile
    agent.handle(PlacementDone(tile), 1.0)
    quiet = [r for r in agent.n1 if agent.untold[r] == [tile]]
    assert quiet, "the first placement supports no neighbour's tile here"
    receiver = quiet[0]
    f = agent.forest
    head = next(t for t in sorted(f.members[0], reverse=True) if t != f.roots[0] and t != agent.building
                and f.unbuilt_subtree(t) and agent.building not in f.unbuilt_subtree(t))
    tiles = f.unbuilt_subtree(head)
    out = agent.handle(Message(receiver, 0, MsgType.TRADE_REQUEST, 1, (len(tiles), *tiles)), 2.0)
    to_receiver = [m for m in out.messages if m.dst == receiver and m.type != MsgType.ACK]
    assert [(m.type, m.data) for m in to_receiver][:2] == [(MsgType.TRADE_ANSWER, (1, 1)), (MsgType.BUILT, (tile,))]
    assert agent.untold[receiver] == []


def test_with_built_batch_a_neighbours_remaining_work_is_discounted_by_its_untold_progress():
    ctx, plan, agents = team(n=6, robots=7, built_batch=2)
    agent = agents[0]
    agent.handle(StartSignal(), 0.0)
    r = agent.n1[0]
    tile = next(t for t in sorted(agent.forest.members[r]) if t not in agent.forest.built)
    agent.handle(Message(r, 0, MsgType.BUILT, 1, (tile,)), 10.0)
    model = agent.forest.remaining[r]
    mean = ctx.mean_build_time
    agent.now = 13.0
    assert agent._estimated_remaining()[r] == model - 3.0
    agent.now = 40.0  # at most one placement (K - 1) can be untold
    assert abs(agent._estimated_remaining()[r] - (model - mean)) < 1e-9
    assert agent._estimated_remaining()[0] == agent.forest.remaining[0]  # my own work is exact
    paper = team(n=6, robots=7)[2][0]
    paper.handle(StartSignal(), 0.0)
    paper.now = 40.0
    assert paper._estimated_remaining() == list(paper.forest.remaining)


def _placing_a_lower_tile_under_my_root(cut_columns: bool):
    """cube:3, 2 robots: robot 0 (root 24) has left only 24, the top 27 of the column next to
    it and 18 under 27, which it is placing; 27 hangs under 24, so 24's subtree holds 18."""
    ctx, plan, agents = team(n=3, robots=2, split=True, cut_columns=cut_columns)
    giver = agents[0]
    f = giver.forest
    assert f.roots[0] == 24 and f.parent[27] == 24 and f.parent[18] == 27
    for t in sorted(f.members[0] - {24, 27, 18}):
        f.mark_built(t)
    for t in sorted(f.members[1]):
        f.mark_built(t)
    giver.started, giver.building = True, 18
    out = giver.handle(Message(1, 0, MsgType.SPLIT_REQUEST, 1, (0,)), 1.0)
    return giver, [m.data for m in out.messages if m.type == MsgType.SPLIT_REQUEST]


def test_a_split_may_cut_off_the_column_being_placed_to_hand_over_the_root():
    giver, replies = _placing_a_lower_tile_under_my_root(cut_columns=True)
    assert replies == [(1, 1, 1, 24, 1, 15)]      # offer: the root alone, and 15 under it is built
    f = giver.forest
    assert f.owner[24] == 1 and f.parent[27] is None and f.roots[0] == 27
    assert sorted(giver.own_unbuilt) == [18, 27]  # the column stays, under its own valid root
    assert not f.creates_cycle(18, 27)


def test_without_column_cuts_that_split_is_declined():
    giver, replies = _placing_a_lower_tile_under_my_root(cut_columns=False)
    assert replies == [(2, 1, 1)]                 # declined, still busy
    assert giver.forest.owner[24] == 0


# ---- asking for a tile that others wait on (type 9, kind 3) ---------------------------------

def _backlog(steal_urgent=True):
    """cube:3, 2 robots: robot 0 (root 24) has its bottom layer placed and is placing 11; its
    other middle-layer tiles 12, 15 and 18 are ready, and each carries a top tile."""
    ctx, plan, agents = team(n=3, robots=2, split=True, steal_urgent=steal_urgent)
    giver = agents[0]
    f = giver.forest
    assert f.roots[0] == 24 and f.parent[18] == 27 and f.parent[15] == 24
    for t in (2, 3, 5, 6, 9):
        giver._learn_built(t, 0, 0.0, Output())
    giver.started, giver.building = True, 11
    giver.heap = [(p, t) for p, t in giver.heap if t != 11]
    return ctx, agents, giver


def test_a_kind_3_ask_gets_a_waited_on_ready_tile_that_the_giver_would_not_place_next():
    ctx, agents, giver = _backlog()
    mine_next = giver._peek_ready()
    out = giver.handle(Message(1, 0, MsgType.SPLIT_REQUEST, 1, (3, 0)), 1.0)
    (offer,) = [m.data for m in out.messages if m.type == MsgType.SPLIT_REQUEST]
    kind, seq, k, head = offer[:4]
    assert (kind, seq, k) == (1, 1, 2)
    tile, parent = offer[4:6]
    assert parent == head and head in ctx.structure.root_candidates and giver.forest.parent[tile] == head
    assert tile in (12, 15, 18) and tile != mine_next and ctx.supported_count[tile] == 1
    f = giver.forest
    assert f.owner[head] == 1 and f.owner[tile] == 1
    assert giver._peek_ready() == mine_next       # it keeps what it places next
    for t in f.members[0] - f.built:               # what stays hangs under my own tiles or is a root
        assert f.parent[t] is None or f.owner[f.parent[t]] == 0
        assert f.parent[t] is not None or t in ctx.structure.root_candidates


def test_a_kind_3_ask_may_take_the_givers_root_when_the_rest_of_its_top_can_be_cut_off():
    import heapq

    ctx, agents, giver = _backlog()
    f = giver.forest
    giver.heap = [(p, t) for p, t in giver.heap if t != 18]
    f.mark_built(18)              # left ready: 12 and 15, and 27 that nothing waits on
    giver.heap = [(p - 10.0 if t == 12 else p, t) for p, t in giver.heap]
    heapq.heapify(giver.heap)     # suppose its heap puts 12 first: what can go is 15, under the root 24
    assert giver._peek_ready() == 12
    out = giver.handle(Message(1, 0, MsgType.SPLIT_REQUEST, 1, (3, 0)), 1.0)
    (offer,) = [m.data for m in out.messages if m.type == MsgType.SPLIT_REQUEST]
    assert offer[:6] == (1, 1, 2, 24, 15, 24)
    assert f.owner[24] == 1 and f.parent[21] is None and f.parent[27] is None
    assert f.roots[0] == 21       # the larger of the two top branches cut off is its root now


def test_a_kind_3_ask_is_declined_when_the_only_waited_on_ready_tile_is_the_givers_next():
    ctx, agents, giver = _backlog()
    f = giver.forest
    for t in (15, 18):
        f.mark_built(t)
    giver.heap = [(p, t) for p, t in giver.heap if t not in (15, 18)]
    out = giver.handle(Message(1, 0, MsgType.SPLIT_REQUEST, 1, (3, 0)), 1.0)
    assert [m.data for m in out.messages if m.type == MsgType.SPLIT_REQUEST] == [(2, 1, 1)]
    assert f.owner[12] == 0


def test_a_robot_about_to_place_a_tile_nothing_waits_on_first_asks_a_neighbour_with_a_backlog():
    ctx, agents, giver = _backlog()
    asker = agents[1]
    f = asker.forest
    for t in (2, 3, 5, 6, 9, 11):
        f.mark_built(t)       # the asker's model of robot 0: 12, 15 and 18 ready, each under a top tile
    for t in sorted(f.members[1], key=lambda t: ctx.height[t]):
        if ctx.supported_count[t] > 0:
            asker._learn_built(t, 1, 0.0, Output())
    asker.started = True
    top = asker._peek_ready()
    assert top is not None and ctx.supported_count[top] == 0
    out = asker.handle(TimerFired(("split",)), 2.0)
    assert not out.actions                                      # it waits for the answer
    (ask,) = [m for m in out.messages if m.type == MsgType.SPLIT_REQUEST]
    assert ask.dst == 0 and ask.data == (3, 0)
    reply = giver.handle(ask, 2.01)
    (offer,) = [m for m in reply.messages if m.type == MsgType.SPLIT_REQUEST]
    out = asker.handle(offer, 2.02)
    (build,) = out.actions
    assert build.tile == offer.data[4]                          # the waited-on tile before its own top tile


def test_without_steal_urgent_the_robot_places_its_top_tile_at_once():
    ctx, agents, giver = _backlog(steal_urgent=False)
    asker = agents[1]
    f = asker.forest
    for t in (2, 3, 5, 6, 9, 11):
        f.mark_built(t)
    for t in sorted(f.members[1], key=lambda t: ctx.height[t]):
        if ctx.supported_count[t] > 0:
            asker._learn_built(t, 1, 0.0, Output())
    asker.started = True
    top = asker._peek_ready()
    out = asker.handle(TimerFired(("split",)), 2.0)
    assert [a.tile for a in out.actions] == [top]
    assert not [m for m in out.messages if m.type == MsgType.SPLIT_REQUEST]


def test_a_split_ask_is_declined_for_good_by_a_robot_with_under_two_mean_build_times_left():
    ctx, plan, agents = team(n=3, robots=2, split=True)
    giver = agents[0]
    f = giver.forest
    for t in sorted(f.members[0] - {24}, key=lambda t: ctx.height[t]):
        f.mark_built(t)
    giver.started, giver.building = True, 24
    out = giver.handle(Message(1, 0, MsgType.SPLIT_REQUEST, 1, (0,)), 1.0)
    assert [m.data for m in out.messages if m.type == MsgType.SPLIT_REQUEST] == [(2, 1, 0)]


def test_news_that_closes_a_loop_in_a_stale_model_of_a_tree_makes_the_tile_below_a_root():
    ctx, plan, agents = team(n=3, robots=2)
    me = agents[1]
    f = me.forest
    assert f.parent[27] == 24 and f.owner[24] == 0
    # robot 0 cut 27 off as a root of its own and now reports 24 hanging under 27
    me.handle(Message(0, 1, MsgType.NODES_RECEIVED, 1, (24, 27)), 1.0)
    assert f.parent[24] == 27 and f.parent[27] is None
    assert 27 not in f.unbuilt_subtree(24) or 24 not in f.unbuilt_subtree(27)
