"""m3lab's detector against the reference AprilTag 3 library on a few frames of the hard set."""

from __future__ import annotations

import sys
from pathlib import Path

import numpy as np
import pytest

sys.path.insert(0, str(Path(__file__).resolve().parents[2] / "bench"))

from bench_tags_hard import Reference, hard_frame, m3lab_detector, score  # noqa: E402


@pytest.fixture(scope="module")
def frames():
    pytest.importorskip("pupil_apriltags")
    return [hard_frame(seed) for seed in range(4)]


def test_the_hard_set_has_small_tags(frames):
    for _, truths, kinds in frames:
        sides = [np.linalg.norm(c - np.roll(c, -1, axis=0), axis=1).mean() for c in truths.values()]
        assert 9.0 <= min(sides) and max(sides) <= 26.0 and kinds


def test_recall_at_least_the_reference_libraries_and_no_wrong_id(frames):
    reference = score(Reference(), frames)
    ours = score(m3lab_detector("apriltag"), frames)
    assert ours["found"] >= reference["found"] > 0
    assert ours["wrong_ids"] == 0
    assert ours["corner_error_px"]["p95"] <= 1.1 * reference["corner_error_px"]["p95"]
