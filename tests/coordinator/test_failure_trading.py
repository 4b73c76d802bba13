"""Robot failure with node trading (types 17 to 19, m3lab.coordinator.failure): the survivors say
what they own, nothing is traded meanwhile, and a robot told it was declared failed stops."""

from __future__ import annotations

from dataclasses import replace

from m3lab.coordinator.agent import AssemblyAgent, StartSignal, TimerFired
from m3lab.coordinator.failure import FailureSettings
from m3lab.coordinator.inspector import InspectorAgent
from m3lab.coordinator.messages import UNSEQUENCED, Message, MsgType
from m3lab.coordinator.methods import method_settings
from m3lab.coordinator.settings import PendingTrade
from m3lab.planning.context import PlanningContext
from m3lab.planning.planner import make_plan
from m3lab.planning.roots import ring_neighbours
from m3lab.planning.trades import Trade
from m3lab.sim.buildtimes import PAPER_DISTRIBUTION, expected_times
from m3lab.structure.cube import cube

ROBOTS = 3
VI = ROBOTS
SETTINGS = replace(method_settings("m3lab"), error_correction=True, failure=FailureSettings())


def team():
    s = cube(3)
    ctx = PlanningContext.of(s, expected_times(s, PAPER_DISTRIBUTION))
    plan = make_plan(ctx, ROBOTS).plan
    n1 = ring_neighbours(s, plan.roots)
    agents = [AssemblyAgent(r, ctx, plan, n1[r], SETTINGS) for r in range(ROBOTS)]
    for a in agents:
        a.n1_of = {r: n1[r] for r in range(ROBOTS)}
        a.inspector = VI
        a.handle(StartSignal(), 0.0)
    vi = InspectorAgent(VI, ROBOTS, ctx)
    vi.watch_failures(plan.owner, SETTINGS.failure, ask_owners=True)
    vi.handle(StartSignal(), 0.0)
    return ctx, plan, agents, vi


def of_type(out, mtype: MsgType) -> list[Message]:
    return [m for m in out.messages if m.type == mtype]


def silence(vi: InspectorAgent, robot: int, until: float):
    """Every robot but `robot` beats to the scanning robot until `until`; the last output."""
    out = None
    t = 2.0
    while t <= until:
        for r in range(ROBOTS):
            if r != robot:
                vi.handle(Message(r, VI, MsgType.HEARTBEAT, UNSEQUENCED, ()), t - 0.1)
        out = vi.handle(TimerFired(("hb",)), t)
        if robot in vi.failed_robots:
            return out
        t += 2.0
    return out


def test_the_scanning_robot_asks_the_survivors_and_auctions_what_nobody_claims():
    ctx, plan, agents, vi = team()
    out = silence(vi, 2, 40.0)
    assert vi.failed_robots == {2}
    asked = of_type(out, MsgType.ROBOT_FAILED)
    assert sorted(m.dst for m in asked) == [0, 1] and all(m.data == (2, 1) for m in asked)
    assert not of_type(out, MsgType.MISSING)        # nothing is auctioned before every answer is in
    # robot 0 answers with its own tiles; robot 1 has taken one of robot 2's tiles by a trade
    taken = min(t for t, r in plan.owner.items() if r == 2)
    mine0 = sorted(t for t, r in plan.owner.items() if r == 0)
    mine1 = sorted(t for t, r in plan.owner.items() if r == 1) + [taken]
    vi.handle(Message(0, VI, MsgType.OWNED, 1, (1, *mine0)), 41.0)
    out = vi.handle(Message(1, VI, MsgType.OWNED, 1, (1, *mine1)), 41.5)
    assert sorted(m.dst for m in of_type(out, MsgType.CLAIMS_CLOSED)) == [0, 1]
    queued = {vi.failed_open, *vi.failed_tiles}
    assert queued == {t for t, r in plan.owner.items() if r == 2} - {taken}
    assert of_type(out, MsgType.MISSING)            # the first of them, lowest first


def test_a_robot_holds_its_trades_and_claims_once_nothing_is_on_its_way():
    ctx, plan, agents, vi = team()
    a = agents[0]
    a.pending = None
    out = a.handle(Message(VI, 0, MsgType.ROBOT_FAILED, 1, (2, 1)), 40.0)
    assert 2 in a.declared_failed and 2 in a.link.forgotten and 2 not in a.n1
    [owned] = of_type(out, MsgType.OWNED)
    assert owned.dst == VI and owned.data == (1, *a.own_unbuilt)
    # held: a trade asked of it is refused until type 19
    peer = a.n1[0]
    some = a.forest.unbuilt_subtree(next(t for t in a.own_unbuilt if t != a.forest.roots[0]))
    out = a.handle(Message(peer, 0, MsgType.TRADE_REQUEST, 1, (len(some), *some)), 40.5)
    assert [m.data[0] for m in of_type(out, MsgType.TRADE_ANSWER)] == [0]
    assert not of_type(out, MsgType.TRADE_REQUEST) and not of_type(out, MsgType.SPLIT_REQUEST)
    a.handle(Message(VI, 0, MsgType.CLAIMS_CLOSED, 2, (1,)), 41.0)
    assert a.trades_held == 0


def test_a_claim_waits_for_the_answer_to_a_trade_of_its_own():
    ctx, plan, agents, vi = team()
    a = agents[0]
    giver = a.n1[0]
    head = min(t for t, r in plan.owner.items() if r == giver)
    a.pending = PendingTrade(7, Trade(0.0, head, a.own_unbuilt[0], (head,), giver, 0, 1.0))
    out = a.handle(Message(VI, 0, MsgType.ROBOT_FAILED, 1, (2, 1)), 40.0)
    assert not of_type(out, MsgType.OWNED)          # a tile may be on its way to me
    out = a.handle(Message(giver, 0, MsgType.TRADE_ANSWER, 1, (0, 7)), 40.5)
    assert [m.data[0] for m in of_type(out, MsgType.OWNED)] == [1]


def test_a_robot_declared_failed_is_told_and_stops():
    ctx, plan, agents, vi = team()
    silence(vi, 2, 40.0)
    out = vi.handle(Message(2, VI, MsgType.HEARTBEAT, UNSEQUENCED, ()), 45.0)   # it was alive after all
    [told] = of_type(out, MsgType.ROBOT_FAILED)
    assert told.dst == 2 and told.seq == UNSEQUENCED and told.data[0] == 2
    assert not of_type(vi.handle(Message(2, VI, MsgType.HEARTBEAT, UNSEQUENCED, ()), 45.5), MsgType.ROBOT_FAILED)
    b = agents[2]
    out = b.handle(told, 46.0)
    assert b.stopped and b.declared_failed_me and out.stopped
    assert not b.handle(TimerFired(("hb",)), 48.0).messages   # it places and says nothing more
    # a type 17 naming another robot, or not from the scanning robot, does not stop it
    c = agents[1]
    c.handle(Message(0, 1, MsgType.ROBOT_FAILED, UNSEQUENCED, (1, 0)), 46.0)
    assert not c.stopped


def test_only_the_failed_robots_neighbours_re_link_and_show_their_trees():
    ctx, plan, agents, vi = team()
    for a in agents:
        a.n1_of = {0: (1,), 1: (0, 2), 2: (1,)}   # a line 0 - 1 - 2: robot 2 is not robot 0's neighbour
        a.n1 = a.n1_of[a.me]
        a.untold = {r: [] for r in a.n1}
    out = agents[0].handle(Message(VI, 0, MsgType.ROBOT_FAILED, 1, (2, 1)), 40.0)
    assert agents[0].n1 == (1,) and not of_type(out, MsgType.NODES_RECEIVED)
    out = agents[0].handle(Message(VI, 0, MsgType.ROBOT_FAILED, 2, (1, 2)), 41.0)
    assert agents[0].n1 == () and 1 in agents[0].link.forgotten
    # robot 1's neighbours 0 and 2, with 1 gone, become each other's; 0 shows 2 its tree (type 4)
    a = agents[0]
    a.n1, a.n1_of = (1,), {0: (1,), 1: (0, 2), 2: (1,)}
    a.detector.declared.clear()
    a.link.forgotten.clear()
    out = a.handle(Message(VI, 0, MsgType.ROBOT_FAILED, 3, (1, 3)), 42.0)
    assert a.n1 == (2,)
    [shown] = of_type(out, MsgType.NODES_RECEIVED)
    assert shown.dst == 2 and sorted(shown.data[0::2]) == a.own_unbuilt
