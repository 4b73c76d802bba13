"""Approach zones: mutual exclusion among 2-3 contenders under every delivery order, and a holder that dies."""

from __future__ import annotations

import random

import pytest

from m3lab.runtime.control import ZoneReply, ZoneRequest
from m3lab.runtime.zones import ZoneTable


class Net:
    """In-flight records delivered in a random order; the holders of each zone checked after every step."""

    def __init__(self, n: int, seed: int) -> None:
        self.tables = {i: ZoneTable(i) for i in range(n)}
        for t in self.tables.values():
            for j in self.tables:
                t.peer_up(j)
        self.flight: list[tuple[int, object]] = []
        self.rng = random.Random(seed)
        self.alive = set(self.tables)
        self.entries: list[int] = []

    def send(self, out) -> None:  # type: ignore[no-untyped-def]
        self.flight.extend(out)

    def request(self, i: int, zone: str = "cache-a") -> None:
        out, held = self.tables[i].request(zone)
        self.send(out)
        if held:
            self.entries.append(i)

    def step(self) -> None:
        dst, msg = self.flight.pop(self.rng.randrange(len(self.flight)))
        if dst not in self.alive:
            return
        t = self.tables[dst]
        if isinstance(msg, ZoneRequest):
            self.send(t.on_request(msg))
        elif isinstance(msg, ZoneReply) and t.on_reply(msg):
            self.entries.append(dst)
        self.check()

    def holders(self, zone: str = "cache-a") -> list[int]:
        return [i for i in self.alive if self.tables[i].holds(zone)]

    def check(self) -> None:
        assert len(self.holders()) <= 1, f"two robots in the zone: {self.holders()}"

    def kill(self, i: int) -> None:
        self.alive.discard(i)
        self.flight = [(d, m) for d, m in self.flight if getattr(m, "robot", None) != i]
        for j in self.alive:
            for zone in self.tables[j].peer_down(i):
                self.entries.append(j)
        self.check()


@pytest.mark.parametrize("n", [2, 3])
@pytest.mark.parametrize("seed", range(40))
def test_contenders_enter_one_at_a_time_in_any_delivery_order(n: int, seed: int) -> None:
    net = Net(n, seed)
    rounds = {i: 2 for i in range(n)}  # each robot wants the zone twice
    for i in range(n):
        net.request(i)
    for _ in range(10_000):
        if net.flight:
            net.step()
        holders = net.holders()
        if holders and net.rng.random() < 0.3:
            (h,) = holders
            net.send(net.tables[h].release("cache-a"))
            rounds[h] -= 1
            if rounds[h]:
                net.request(h)
        if not net.flight and not net.holders() and not any(rounds.values()):
            break
    assert sorted(net.entries) == sorted(i for i in range(n) for _ in range(2)), "every request granted, once"


def test_a_robot_alone_holds_at_once_and_two_zones_are_independent() -> None:
    t = ZoneTable(0)
    assert t.request("cache-a") == ([], True)
    net = Net(2, 0)
    net.request(0, "cache-a")
    net.request(1, "face-front")
    while net.flight:
        net.step()
    assert net.tables[0].holds("cache-a") and net.tables[1].holds("face-front")


@pytest.mark.parametrize("seed", range(20))
def test_a_holder_that_dies_frees_its_zone(seed: int) -> None:
    net = Net(3, seed)
    net.request(0)
    while net.flight:
        net.step()
    assert net.holders() == [0]
    net.request(1)
    net.request(2)
    while net.flight:
        net.step()
    assert net.holders() == [0], "the others wait while robot 0 holds the zone"
    net.kill(0)  # its liveliness token goes
    while net.flight:
        net.step()
    first = net.holders()
    assert len(first) == 1 and first[0] in (1, 2)
    net.send(net.tables[first[0]].release("cache-a"))
    while net.flight:
        net.step()
    assert net.holders() == [3 - first[0]]


def test_a_stale_reply_never_lets_a_robot_in() -> None:
    t = ZoneTable(0)
    t.peer_up(1)
    out, held = t.request("z")
    assert not held and out[0][1].stamp == 1
    t.release("z")
    out, _ = t.request("z")
    assert not t.on_reply(ZoneReply(zone="z", stamp=1, robot=1)), "a reply to the first request"
    assert t.on_reply(ZoneReply(zone="z", stamp=out[0][1].stamp, robot=1))


def test_a_robot_that_appears_while_another_waits_is_asked_too() -> None:
    a, b, c = ZoneTable(0), ZoneTable(1), ZoneTable(2)
    a.peer_up(1)
    b.peer_up(0)
    out, held = a.request("z")
    assert not held
    late = a.peer_up(2)
    assert [d for d, _ in late] == [2]
    assert not a.on_reply(b.on_request(out[0][1])[0][1])
    c.peer_up(0)
    assert a.on_reply(c.on_request(late[0][1])[0][1])


def test_a_scan_also_asks_about_every_tile_reported_placed_while_it_waited_for_the_faces():
    """A tile put down while the scanning robot waited for the faces' zones must be in what the
    inspection believes built (else its neighbours come out wrong): the scan asks about it too."""
    from types import SimpleNamespace

    from m3lab.runtime.robot import _Scans

    from m3lab.coordinator.runtime import WallClockRunner

    scans = _Scans.__new__(_Scans)
    runner = WallClockRunner(SimpleNamespace(me=1, reported={5, 9}), None)   # type: ignore[arg-type]
    scans.robot = SimpleNamespace(run=SimpleNamespace(runner=runner))
    assert scans._with_reported((4, 6, 7)) == (4, 5, 6, 7, 9)
    scans.robot = SimpleNamespace(run=None)           # no run (yet): the tiles asked for
    assert scans._with_reported((4,)) == (4,)


def test_a_failed_placement_keeps_its_zones_and_a_done_one_frees_them():
    """A robot that failed stands where it failed: its zone stays held, so no other robot is let
    into it (a take-away run: a robot let into a failed one's face came within 10 cm of it)."""
    from types import SimpleNamespace

    from m3lab.runtime.robot import _CycleZones

    released: list[str] = []
    zones = _CycleZones(SimpleNamespace(zones=SimpleNamespace(release=released.append)))
    zones.zones.held = ["face-front"]
    zones.end(3, SimpleNamespace(done=False))
    zones.end(3, None)
    assert released == [] and zones.zones.held == ["face-front"]
    zones.end(3, SimpleNamespace(done=True))
    assert released == ["face-front"] and zones.zones.held == []
