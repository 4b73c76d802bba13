"""The model check of the protocol's core (m3lab.coordinator.modelcheck).

The pair scenario is searched completely (every reachable state, k = 0); the others are
bounded here (breadth first, so every execution up to the depth reported is explored); the
larger searches are bench/bench_modelcheck.py."""

from __future__ import annotations

import pytest

from m3lab.coordinator.messages import MsgType
from m3lab.coordinator.modelcheck import SCENARIOS, Violation, check


def test_the_pair_is_searched_completely_with_every_run_ending_well():
    report = check("pair", k=0)
    assert not report.truncated and report.complete_depth is None
    assert report.terminal > 0 and report.states > 1000
    assert report.covers(MsgType.START, MsgType.BUILT, MsgType.END)
    assert report.slept > 0   # the reduction left transitions out


@pytest.mark.parametrize("name", sorted(set(SCENARIOS) - {"pair"}))
def test_no_state_within_the_bound_breaks_a_property_with_two_losses_and_two_duplicates(name):
    report = check(name, k=2, max_states=300)
    assert report.truncated and report.complete_depth >= 2


def test_a_planted_counting_bug_is_caught(monkeypatch):
    """Adversarial: an agent that forgets to count a placed child is caught by its invariants."""
    from m3lab.coordinator.agent import AssemblyAgent

    real = AssemblyAgent._learn_built

    def forgetful(self, tile, by, now, out):
        parent = self.forest.parent.get(tile)
        real(self, tile, by, now, out)
        if parent in self.unbuilt_children:
            self.unbuilt_children[parent] += 1  # undo the count: the parent waits for ever

    monkeypatch.setattr(AssemblyAgent, "_learn_built", forgetful)
    with pytest.raises(Violation, match="unbuilt_children"):
        check("trade", k=0, max_states=200)


def test_a_robot_that_misses_the_end_of_its_placement_is_a_bad_end(monkeypatch):
    """Adversarial: a robot that never notices its placement ended never finishes: the complete
    search finds the quiet state in which it still runs."""
    from m3lab.coordinator.agent import AssemblyAgent

    real = AssemblyAgent._on_placed
    monkeypatch.setattr(AssemblyAgent, "_on_placed",
                        lambda self, tile, now, out: None if self.me == 1 else real(self, tile, now, out))
    with pytest.raises(Violation, match="terminal state"):
        check("pair", k=0, max_states=20_000)


@pytest.mark.slow
def test_sleep_sets_leave_out_transitions_never_states():
    """The reduction's soundness on a complete search: the same states with and without it."""
    reduced, full = check("pair", k=0), check("pair", k=0, reduce=False)
    assert reduced.states == full.states and reduced.terminal == full.terminal
    assert reduced.transitions < full.transitions


@pytest.mark.slow
def test_the_award_scenario_reaches_the_auction():
    report = check("award", k=0, max_states=3000)
    assert report.covers(MsgType.PLACED_REPORT, MsgType.SENSED_PRESENT, MsgType.MISSING, MsgType.AWARD)
