"""The same agent, in wall time, over Zenoh on loopback: every tile built once, in order."""

from __future__ import annotations

from dataclasses import replace

from m3lab.coordinator.agent import AgentSettings
from m3lab.coordinator.team import run_team
from m3lab.errors import M3labError
from m3lab.planning.context import PlanningContext
from m3lab.planning.planner import make_plan
from m3lab.sim.buildtimes import BuildTimeDistribution, expected_times
from m3lab.structure.cube import cube


def test_three_robots_build_a_cube_over_zenoh():
    s = cube(3)
    dist = BuildTimeDistribution.parse("fixed:0.05")
    ctx = PlanningContext.of(s, expected_times(s, dist))
    plan = make_plan(ctx, 3).plan
    settings = replace(AgentSettings(), grace_s=0.5, end_repeat_s=0.1, stuck_after_s=1.0, refused_cooldown_s=0.5)
    durations = {t: 0.05 for t in ctx.to_build}
    record = run_team(ctx, plan, durations, settings, timeout_s=60)
    assert sorted(record.placements) == sorted(ctx.to_build)
    assert all(len(p) == 1 for p in record.placements.values()), "a tile was placed twice"
    assert record.violations == 0
    robots = {p[0][0] for p in record.placements.values()}
    assert robots == {0, 1, 2}


def test_missed_placements_are_found_and_placed_again_over_zenoh():
    """The scanning robot's coordinator as one more Zenoh node: tiles 7 and 13 of the testbed
    leave nothing the first time; both are found, auctioned and placed again."""
    from m3lab.coordinator.inspector import InspectorSettings
    from m3lab.coordinator.reliable import RetrySettings
    from m3lab.sim.engine import PlacementFaults
    from m3lab.structure.loader import load_structure

    s = load_structure("testbed")
    ctx = PlanningContext.of(s, expected_times(s, BuildTimeDistribution.parse("fixed:0.05")))
    plan = make_plan(ctx, 2).plan
    retry = RetrySettings(timeout_s=0.05, max_timeout_s=0.4)
    settings = replace(AgentSettings(), trading=False, error_correction=True, grace_s=0.5, end_repeat_s=0.1,
                       stuck_after_s=1.0, refused_cooldown_s=0.5, retry=retry)
    durations = {t: 0.05 for t in ctx.to_build}
    record = run_team(ctx, plan, durations, settings, timeout_s=60,
                      faults=PlacementFaults(first_fails=frozenset({7, 13}), scan_s=0.1),
                      inspector_settings=InspectorSettings(bid_timeout_s=0.5, rescan_s=0.1, retry=retry))
    assert sorted(record.failed) == [7, 13]
    assert sorted(t for _, t in record.inspector.missing_found) == [7, 13]
    assert sorted(record.placements) == sorted(ctx.to_build)
    assert all(len(p) == (2 if t in (7, 13) else 1) for t, p in record.placements.items())
    assert record.violations == 0


def test_two_runs_on_one_network_never_mix():
    """Two teams with the same lab key, building at once on one Zenoh network (the second's first
    robot connects to the first's): each hears only its own run, builds every tile once, and
    rejects nothing, because the other run's messages never even reach it."""
    import threading

    from m3lab.coordinator.team import free_tcp_ports

    s = cube(3)
    dist = BuildTimeDistribution.parse("fixed:0.3")
    ctx = PlanningContext.of(s, expected_times(s, dist))
    plan = make_plan(ctx, 3).plan
    settings = replace(AgentSettings(), grace_s=0.5, end_repeat_s=0.1, stuck_after_s=1.0, refused_cooldown_s=0.5)
    durations = {t: 0.3 for t in ctx.to_build}  # runs of about 3 s: the two teams overlap on a loaded host
    key = bytes(range(32))
    records = {}

    hung = {}

    def team(name: str, **kw) -> None:  # type: ignore[no-untyped-def]
        try:
            records[name] = run_team(ctx, plan, durations, settings, timeout_s=60, key=key, **kw)
        except M3labError as exc:  # the control's teams take each other's messages: one may never end
            if kw.get("run_id") != "same":
                raise
            hung[name] = exc

    def both(**kw) -> None:  # type: ignore[no-untyped-def]
        # every port both teams listen on, each free at once (a base port's next ones may not be: CI
        # once found one taken and the first team never started)
        ports = free_tcp_ports(2 * 3)
        first = threading.Thread(target=team, args=("a",), kwargs={"ports": ports[:3], **kw})
        first.start()
        team("b", ports=ports[3:], join=[f"tcp/127.0.0.1:{ports[0]}"], **kw)
        first.join(90)

    both()
    for record in records.values():
        assert sorted(record.placements) == sorted(ctx.to_build)
        assert all(len(p) == 1 for p in record.placements.values())
        assert record.intake.rejected_total == 0 and record.intake.accepted > 0
    assert records["a"].run_id != records["b"].run_id
    records.clear()
    both(run_id="same")  # the control: one run id, and the two teams do hear each other
    assert hung or sum(r.intake.rejected_total for r in records.values()) > 0
