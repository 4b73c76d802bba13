"""Section 3.5's error correction: missed placements found by the scanning robot and auctioned.

The simulator plays the world: a placement may leave no tile, and the scanning robot's scans
are answered from the tiles really in place. The agents see only messages: the assembly robots
never learn of a miss but from the scanning robot.
"""

from __future__ import annotations

from dataclasses import replace

import pytest

from m3lab.cli.main import main
from m3lab.coordinator.agent import Output
from m3lab.coordinator.inspector import InspectorAgent, Scan, ScanDone
from m3lab.coordinator.messages import Message, MsgType
from m3lab.planning.context import PlanningContext
from m3lab.sim.buildtimes import PAPER_DISTRIBUTION, expected_times
from m3lab.sim.engine import PlacementFaults
from m3lab.sim.network import NetworkSettings
from m3lab.sim.run import SimConfig, no_trading, run
from m3lab.structure.loader import load_structure


def corrected(structure: str, robots: int, seed: int = 0, loss: float = 0.0, **faults) -> tuple[dict, object]:
    cfg = no_trading(SimConfig(robots=robots, seed=seed, network=NetworkSettings(loss=loss)))
    cfg = replace(cfg, agent=replace(cfg.agent, error_correction=True), faults=PlacementFaults(**faults))
    return run(load_structure(structure), cfg, record_log=True)


def test_removed_tiles_are_found_auctioned_and_placed_again() -> None:
    """The paper's testbed runs (Table 3): tiles removed during the build are placed again."""
    removed = {7, 4, 5, 8, 13}
    result, trace = corrected("testbed", 2, seed=1, first_fails=frozenset(removed))
    assert sorted(trace.failed) == sorted(removed)
    assert sorted(t for _, t in trace.inspector.missing_found) == sorted(removed)
    assert sorted(t for _, t, _ in trace.inspector.awards) == sorted(removed)
    assert result["violations"] == 0 and result["built_once"]
    placed_again = {p.tile for p in trace.placements if p.tile in removed and
                    p.start > min(t for t, x in trace.inspector.missing_found if x == p.tile)}
    assert placed_again == removed
    # nothing was placed on a removed tile before it stood again
    assert result["placements_failed"] == result["missing_detected"] == result["tiles_reawarded"] == 5


@pytest.mark.parametrize("look", [True, False])
def test_a_rebuild_looks_at_its_spot_first_unless_the_robot_cannot_look(look: bool) -> None:
    """An M3 robot (one laser plane) rebuilds on the scanning robot's word: `m3lab robot` runs
    its agent with look_before_rebuild off; the simulator's robots look (the world answers)."""
    removed = {7, 4, 5}
    cfg = no_trading(SimConfig(robots=2, seed=1))
    cfg = replace(cfg, agent=replace(cfg.agent, error_correction=True, look_before_rebuild=look),
                  faults=PlacementFaults(first_fails=frozenset(removed)))
    result, trace = run(load_structure("testbed"), cfg, record_log=True)
    assert result["built_once"] and result["violations"] == 0 and result["tiles_reawarded"] == 3
    assert result["checks_before_placing"] == (3 if look else 0)


def test_each_award_goes_to_the_lowest_bid() -> None:
    result, trace = corrected("cube:4", 7, seed=3, probability=0.15)
    assert result["missing_detected"] >= 3
    bids: dict[tuple[int, int], dict[int, int]] = {}
    for e in trace.log:
        if e["type"] == int(MsgType.BID) and len(e["data"]) == 3:
            bids.setdefault((e["data"][0], e["data"][1]), {})[e["src"]] = e["data"][2]
    awards = [e for e in trace.log if e["type"] == int(MsgType.AWARD)]
    assert awards
    for e in awards:
        tile, rnd, winner = e["data"]
        offered = bids[(tile, rnd)]
        assert winner == min(offered, key=lambda r: (offered[r], r))


@pytest.mark.parametrize("seed", range(4))
def test_every_tile_stands_at_the_end_under_misses_and_message_loss(seed: int) -> None:
    result, trace = corrected("cube:4", 7, seed=seed, loss=0.2, probability=0.2)
    assert result["placements_failed"] > 0
    assert result["violations"] == 0 and result["built_once"]
    assert result["missing_detected"] == result["placements_failed"]
    assert trace.inspector.stopped


def test_without_misses_the_inspection_only_delays_the_build() -> None:
    plain, _ = run(load_structure("cube:3"), no_trading(SimConfig(robots=3, seed=2)))
    checked, _ = corrected("cube:3", 3, seed=2)
    assert checked["placements_failed"] == checked["missing_detected"] == 0
    assert checked["built_once"] and checked["violations"] == 0
    assert checked["makespan"] > plain["makespan"]  # each tile waits for its supports to be seen
    assert checked["error_correction_messages"] > 0 and checked["messages_sent"] <= plain["messages_sent"] + 5


@pytest.mark.parametrize("method,structure,robots,seed,loss", [
    ("m3lab", "cube:4", 7, 1, 0.0), ("m3lab", "cube:4", 7, 5, 0.3), ("paper", "cube:4", 7, 2, 0.0),
    ("paper", "cube:3", 7, 0, 0.3), ("m3lab", "example11", 4, 1, 0.3), ("m3lab", "testbed", 2, 0, 0.3),
])
def test_trading_and_error_correction_run_together(method: str, structure: str, robots: int, seed: int,
                                                   loss: float) -> None:
    """The default method (and the paper's) with missed placements: every tile stands once at the
    end, nothing before its supports or before a tile that hangs under it, and every agent's
    state stays consistent after every event. A tile found missing is never traded or split off
    again: once a robot wins it, it places it itself."""
    from m3lab.coordinator.methods import method_settings

    agent = replace(method_settings(method), error_correction=True)
    cfg = SimConfig(robots=robots, seed=seed, agent=agent, check_invariants=True,
                    network=NetworkSettings(loss=loss, duplication=loss, jitter_s=0.5 if loss else 0.005),
                    faults=PlacementFaults(probability=0.2))
    result, trace = run(load_structure(structure), cfg)
    assert result["placements_failed"] > 0 and result["missing_detected"] == result["placements_failed"]
    assert result["violations"] == 0 and result["order_violations"] == 0 and result["built_once"]
    for at, tile, winner in trace.inspector.awards:
        again = [p for p in trace.placements if p.tile == tile and p.start >= at]
        assert again and again[0].robot == winner, f"tile {tile} awarded to {winner}, placed by {again[0].robot}"


def test_the_default_method_takes_missed_placements_and_removals(capsys) -> None:
    import json

    assert main(["sim", "--structure", "testbed", "--robots", "2", "--remove", "7,13", "--json"]) == 0
    out = json.loads(capsys.readouterr().out)
    assert out["trading"] and out["placements_failed"] == 2 and out["missing_detected"] == 2
    assert out["built_once"] and out["violations"] == 0
    assert main(["sim", "--structure", "testbed", "--robots", "2", "--no-trading", "--remove", "99"]) == 2
    assert "[99]" in capsys.readouterr().err


def test_sim_command_reports_the_correction(capsys) -> None:
    import json

    assert main(["sim", "--structure", "testbed", "--robots", "2", "--no-trading", "--remove", "7,13", "--json"]) == 0
    out = json.loads(capsys.readouterr().out)
    assert out["placements_failed"] == 2 and out["missing_detected"] == 2 and out["tiles_reawarded"] == 2
    assert out["built_once"] and out["violations"] == 0


# ---- the scanning robot's coordinator alone --------------------------------------------------

@pytest.fixture()
def inspector() -> InspectorAgent:
    structure = load_structure("cube:2")
    ctx = PlanningContext.of(structure, expected_times(structure, PAPER_DISTRIBUTION))
    return InspectorAgent(3, 3, ctx)


def msg(src: int, mtype: MsgType, data: tuple[int, ...], seq: int = 1) -> Message:
    return Message(src, 3, mtype, seq, data)


def sent(out: Output, mtype: MsgType) -> list[Message]:
    return [m for m in out.messages if m.type == mtype]


def test_inspector_scans_what_is_reported_and_tells_everyone_what_it_saw(inspector) -> None:
    out = inspector.handle(msg(0, MsgType.PLACED_REPORT, (1,)), 0.0)
    assert [a for a in out.actions if isinstance(a, Scan)] == [Scan((1,))]
    assert sent(out, MsgType.ACK)
    out = inspector.handle(ScanDone(((1, 1),)), 10.0)
    assert sorted(m.dst for m in sent(out, MsgType.SENSED_PRESENT)) == [0, 1, 2]
    assert 1 in inspector.present


def test_inspector_auctions_a_missing_tile_to_the_lowest_bid(inspector) -> None:
    inspector.handle(msg(0, MsgType.PLACED_REPORT, (2,)), 0.0)
    out = inspector.handle(ScanDone(((2, -1),)), 10.0)
    assert sorted((m.dst, m.data) for m in sent(out, MsgType.MISSING)) == [(0, (2, 1)), (1, (2, 1)), (2, (2, 1))]
    inspector.handle(msg(0, MsgType.BID, (2, 1, 9000), seq=2), 10.1)
    inspector.handle(msg(1, MsgType.BID, (2, 1), seq=1), 10.1)           # finished: no bid
    inspector.handle(msg(2, MsgType.BID, (2, 0, 1), seq=1), 10.1)        # a stale round: ignored
    assert 2 in inspector.auctions
    out = inspector.handle(msg(2, MsgType.BID, (2, 1, 4000), seq=2), 10.2)
    assert sorted((m.dst, m.data) for m in sent(out, MsgType.AWARD)) == [(0, (2, 1, 2)), (1, (2, 1, 2)), (2, (2, 1, 2))]
    assert inspector.awards[-1][1:] == (2, 2)


def test_a_tile_that_fell_off_a_support_in_doubt_is_auctioned_after_the_support(inspector) -> None:
    """Tile 1 is seen, then taken away; tile 5, put onto it meanwhile, falls. The scan that finds
    5 missing calls 1 missing for the first time (a seen tile needs two looks): 5's auction waits
    for 1's second look, so every robot hears of 1's miss first and rebuilds 5 only once 1 is seen."""
    inspector.handle(msg(0, MsgType.PLACED_REPORT, (1,)), 0.0)
    inspector.handle(ScanDone(((1, 1),)), 10.0)
    inspector.handle(msg(0, MsgType.PLACED_REPORT, (5,), seq=2), 20.0)
    out = inspector.handle(ScanDone(((1, -1), (5, -1))), 30.0)
    assert not sent(out, MsgType.MISSING) and inspector.deferred == {5}
    assert [a for a in out.actions if isinstance(a, Scan)] == [Scan((1,))]   # the support's second look
    out = inspector.handle(ScanDone(((1, -1),)), 40.0)
    assert [m.data for m in sent(out, MsgType.MISSING) if m.dst == 0] == [(1, 1), (5, 1)]
    assert not inspector.deferred


def test_a_support_left_in_doubt_does_not_hold_the_auction_forever(inspector) -> None:
    inspector.handle(msg(0, MsgType.PLACED_REPORT, (1,)), 0.0)
    inspector.handle(ScanDone(((1, 1),)), 10.0)
    inspector.handle(msg(0, MsgType.PLACED_REPORT, (5,), seq=2), 20.0)
    inspector.handle(ScanDone(((1, -1), (5, -1))), 30.0)
    out = inspector.handle(ScanDone(((1, 0),)), 40.0)   # its second look undetermined
    assert [m.data for m in sent(out, MsgType.MISSING) if m.dst == 0] == [(5, 1)]


def test_inspector_awards_at_the_timeout_among_the_bids_in(inspector) -> None:
    inspector.handle(msg(0, MsgType.PLACED_REPORT, (3,)), 0.0)
    inspector.handle(ScanDone(((3, -1),)), 10.0)
    inspector.handle(msg(1, MsgType.BID, (3, 1, 500), seq=1), 10.1)
    from m3lab.coordinator.agent import TimerFired

    out = inspector.handle(TimerFired(("auction", 3)), 15.0)
    assert {m.data for m in sent(out, MsgType.AWARD)} == {(3, 1, 1)}


def test_a_run_with_misses_replays_identically(tmp_path, capsys) -> None:
    log = tmp_path / "ec.jsonl"
    assert main(["sim", "--structure", "testbed", "--robots", "2", "--no-trading", "--remove", "7,13",
                 "--log", str(log)]) == 0
    assert main(["replay", str(log), "--verify"]) == 0
    out = capsys.readouterr().out
    assert "identical" in out and "13 missing" in out and "15 award" in out


def test_team_command_corrects_over_zenoh_and_its_log_checks(tmp_path, capsys) -> None:
    import json

    log = tmp_path / "team.jsonl"
    assert main(["team", "--structure", "testbed", "--robots", "2", "--no-trading", "--remove", "7",
                 "--speedup", "50", "--log", str(log), "--json"]) == 0
    out = json.loads(capsys.readouterr().out)
    assert out["placements_failed"] == out["missing_detected"] == 1 and out["built_once"] and out["violations"] == 0
    assert main(["replay", str(log), "--verify"]) == 0
    assert "every tile once" in capsys.readouterr().out
    # the default method (trading, splits) with error correction, over Zenoh too
    assert main(["team", "--structure", "testbed", "--robots", "2", "--remove", "7,13", "--speedup", "50", "--json"]) == 0
    out = json.loads(capsys.readouterr().out)
    assert out["placements_failed"] == out["missing_detected"] == 2 and out["built_once"] and out["violations"] == 0
