"""A run always ends: repeated end broadcasts do not keep a finished robot waiting, and the
scanning robot stops resending to robots that have finished."""

from __future__ import annotations

from m3lab.coordinator.agent import AgentSettings, AssemblyAgent, TimerFired
from m3lab.coordinator.inspector import InspectorAgent
from m3lab.coordinator.messages import Message, MsgType
from m3lab.planning.context import PlanningContext
from m3lab.planning.planner import make_plan
from m3lab.planning.roots import ring_neighbours
from m3lab.sim.buildtimes import PAPER_DISTRIBUTION, expected_times
from m3lab.sim.engine import ending_bound_s
from m3lab.structure.cube import cube


def finished_agent(robots=3, **settings) -> AssemblyAgent:
    s = cube(3)
    ctx = PlanningContext.of(s, expected_times(s, PAPER_DISTRIBUTION))
    plan = make_plan(ctx, robots).plan
    n1 = ring_neighbours(s, plan.roots)
    a = AssemblyAgent(0, ctx, plan, n1[0], AgentSettings(**settings))
    a.started = True
    for t in list(a.forest.members[0]):
        a.forest.mark_built(t)
    a.handle(TimerFired(("split",)), 0.0)   # any event: it has nothing left, so it finishes
    assert a.finished
    return a


def test_repeats_of_known_ends_do_not_reset_the_give_up_clock():
    a = finished_agent(end_give_up_s=100.0)
    end = Message(1, 0, MsgType.END, 0, (0, 1))
    a.handle(end, 1.0)                    # news: robot 1 has finished
    for t in range(2, 200, 2):            # robot 1 repeats the same list; robot 2 is stuck
        a.handle(end, float(t))
        a.handle(TimerFired(("end",)), float(t) + 0.5)
        if a.stopped:
            break
    assert a.stopped and a.gave_up
    assert a.last_end_news == 1.0


def test_knowing_everyone_finished_stops_resending_and_stops_after_the_grace_time():
    a = finished_agent(grace_s=30.0)
    out = a.handle(Message(1, 0, MsgType.END, 0, (0, 1, 2)), 5.0)
    assert (30.0, ("stop",)) in out.timers
    assert not a.link.unacked and {1, 2} <= a.link.forgotten
    a.handle(TimerFired(("stop",)), 35.0)
    assert a.stopped and not a.gave_up


def test_the_scanning_robot_stops_once_the_robots_it_waits_on_have_finished():
    s = cube(2)
    ctx = PlanningContext.of(s, expected_times(s, PAPER_DISTRIBUTION))
    vi = InspectorAgent(2, 2, ctx)
    for t in ctx.to_build:
        vi.reported.add(t)
    from m3lab.coordinator.inspector import ScanDone
    vi.handle(ScanDone(tuple((t, 1) for t in ctx.to_build)), 10.0)
    assert vi.link.unacked and not vi.stopped    # its sightings are not acknowledged: robots stopped
    vi.handle(Message(0, 2, MsgType.END, 0, (0,)), 11.0)
    assert not vi.stopped
    vi.handle(Message(1, 2, MsgType.END, 0, (0, 1)), 12.0)
    assert vi.stopped and not vi.link.unacked


def test_the_ending_bound_follows_the_settings():
    s = AgentSettings()
    assert ending_bound_s(s, 7) == 7 * s.end_give_up_s + s.grace_s + 2 * s.end_repeat_s
    assert ending_bound_s(AgentSettings(error_correction=True), 7) > ending_bound_s(s, 7)
