"""A device thread reads the agent's state through its runner, never in the middle of a step."""

from __future__ import annotations

import threading
from types import SimpleNamespace

from m3lab.coordinator.runtime import WallClockRunner


class _HalfwayAgent:
    """An agent whose step adds a tile to `reported` in two halves, pausing between them."""

    me = 0

    def __init__(self) -> None:
        self.reported: set[int] = set()
        self.halfway, self.go_on = threading.Event(), threading.Event()

    def handle(self, event: object, now: float):  # type: ignore[no-untyped-def]
        self.reported.add(4)
        self.halfway.set()
        self.go_on.wait(5.0)
        self.reported.add(5)   # the step's second half: 4 and 5 are reported together
        return SimpleNamespace(messages=(), timers=(), actions=())


def test_read_waits_for_the_step_under_way() -> None:
    agent = _HalfwayAgent()
    runner = WallClockRunner(agent, None)   # type: ignore[arg-type]
    step = threading.Thread(target=runner._handle, args=(object(),))
    step.start()
    assert agent.halfway.wait(5.0)
    seen: list[set[int]] = []
    reader = threading.Thread(target=lambda: seen.append(runner.read(lambda a: set(a.reported))))
    reader.start()
    reader.join(0.2)
    assert reader.is_alive() and not seen      # the step is half done: the read waits
    agent.go_on.set()
    reader.join(5.0)
    step.join(5.0)
    assert seen == [{4, 5}]
