"""The model check of the protocol's core (m3lab.coordinator.modelcheck), bounded to run in
seconds: breadth first, so every execution up to the depth it reports is explored. The larger
bounds are bench/bench_modelcheck.py."""

from __future__ import annotations

import pytest

from m3lab.coordinator.messages import MsgType
from m3lab.coordinator.modelcheck import SCENARIOS, Violation, check


@pytest.mark.parametrize("name", sorted(SCENARIOS))
def test_no_state_within_the_bound_breaks_a_property_with_two_losses_and_two_duplicates(name):
    report = check(name, k=2, max_states=150)
    assert report.states >= 150 or not report.truncated
    assert report.complete_depth is None or report.complete_depth >= 3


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


@pytest.mark.slow
def test_the_award_scenario_reaches_the_auction():
    report = check("award", k=0, max_states=3000)
    assert report.covers(MsgType.PLACED_REPORT, MsgType.SENSED_PRESENT, MsgType.MISSING, MsgType.AWARD)
