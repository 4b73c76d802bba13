"""The event model refuses what no run can say, by name, before any view sees it."""

from __future__ import annotations

import math

import numpy as np
import pytest

from m3lab.errors import ConfigError
from m3lab.viz.events import EventLog, Fanout, Image, LaserScan, Pose2D, RobotPose, TileChange


def test_a_tile_state_outside_the_list_is_refused():
    with pytest.raises(ConfigError, match="tile 3: state 'gone' is not one of planned, building, standing"):
        TileChange(1.0, 3, "gone")  # type: ignore[arg-type]


@pytest.mark.parametrize("t", [-1.0, math.nan, math.inf])
def test_a_time_that_is_not_seconds_from_0_is_refused(t):
    with pytest.raises(ConfigError, match="times are finite seconds"):
        EventLog([RobotPose(t, "1", Pose2D(0, 0))])


@pytest.mark.parametrize("pixels", [np.zeros((4, 4), np.int64), np.zeros((4, 4, 4), np.uint8), np.zeros((0, 3), np.uint8)])
def test_an_image_of_an_unknown_layout_is_refused(pixels):
    with pytest.raises(ConfigError, match="image from overhead-1"):
        Image(0.0, "overhead-1", pixels)


def test_a_scan_needs_one_range_per_angle():
    with pytest.raises(ConfigError, match="3 angles for 2 ranges"):
        LaserScan(0.0, "1", (0.0, 0.1, 0.2), (1.0, 1.0))


def test_the_log_sorts_by_time_and_names_the_robots():
    log = EventLog()
    both = Fanout(log, None)
    both.emit(TileChange(2.0, 1, "standing", "2"))
    both.emit(TileChange(1.0, 1, "building", "2"))
    both.emit(RobotPose(0.5, "scanner", Pose2D(0, 0)))
    assert [e.t for e in log.of(TileChange)] == [1.0, 2.0]
    assert log.robots() == ["2", "scanner"] and log.end_time() == 2.0
    with pytest.raises(ConfigError, match="not a run event"):
        log.emit({"t": 1.0})  # type: ignore[arg-type]


def test_a_fetch_and_place_machine_is_followed_from_its_start():
    from m3lab.behaviours.cycle import FetchAndPlace
    from m3lab.viz.behaviour_events import TransitionEvents
    from m3lab.viz.events import BehaviourTransition, RobotState
    from m3lab.viz.tables import manipulation_times

    now = [0.0]
    log = EventLog()
    follow = TransitionEvents(log, "1", lambda: now[0], tile=3)
    machine = FetchAndPlace()
    follow.attach(machine)
    for step_s in (4.0, 2.0, 3.0, 1.0, 5.0, 2.0, 6.0):  # to_cache ... placing, each step's seconds
        now[0] += step_s
        machine.outcome(True, step_s)
    moves = log.of(BehaviourTransition)
    assert (moves[0].source, moves[0].target) == ("", "to_cache") and moves[-1].target == "done"
    assert log.of(RobotState)[-1] == RobotState(23.0, "1", "done", 3)
    kind, times = manipulation_times(log)
    assert kind == "phases"
    t = times["1"]
    assert (t["travel"].n, t["travel"].median_s) == (3, 4.0)  # 4, 1, 5
    assert (t["pick"].median_s, t["place"].median_s, t["align"].median_s) == (3.0, 6.0, 2.0)
