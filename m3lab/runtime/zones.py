"""Approach zones reserved over the network: Ricart-Agrawala among the robots present (sans I/O).

A zone is a place where two robots must never work at once: the approach in front of a parts
cache (`cache-<id>`), the approach in front of a face of the structure's base (`face-<name>`).
Each zone is its own Ricart-Agrawala mutual exclusion among the robots that are present, where
"present" is the robots' Zenoh liveliness tokens (`<prefix>/control/robot/<id>/alive`):

- to enter zone Z a robot stamps a request with its Lamport clock, sends it to every robot
  present, and enters once every one of them has replied to *that* request;
- a robot answers a request for Z at once, unless it holds Z, or it is itself waiting for Z with
  an earlier request ((stamp, index) ordered lexicographically): then it defers the reply until
  it leaves Z;
- a robot that is gone (its liveliness token deleted: its process ended, was killed, or lost the
  network) is no longer waited for, and the replies deferred to it are dropped; a robot that
  appears while another waits is sent the request too and waited for.

**Invariant.** Two robots hold the same zone at once only if one of them saw the other's
liveliness token go while the other was still running: a network partition, which the lab's
deadman (runtime/safety.py: no peer for longer than the setting makes the devices safe) turns
into a stop. Without a partition, of two robots i and j that both want Z, the one with the
earlier request (stamp, index) defers the other's reply until it has left Z, and the other
replies at once to it, so they enter one after the other; the tests check it with 2 and 3
contenders in every order of delivery, and with a holder that dies.

Replies name the request they answer (its stamp), so a late reply to an earlier request never
lets a robot in. A robot holds at most one cache zone and one face zone, and takes a cache's
before a face's (see `m3lab.runtime.robot`), so waiting on zones never forms a cycle.
"""

from __future__ import annotations

from dataclasses import dataclass, field

from m3lab.runtime.control import ZoneReply, ZoneRequest

Outgoing = list[tuple[int, ZoneRequest | ZoneReply]]   # (destination robot index, record)


@dataclass
class _Zone:
    stamp: int | None = None          # my pending or granted request
    waiting_for: set[int] = field(default_factory=set)
    held: bool = False
    deferred: set[tuple[int, int]] = field(default_factory=set)   # (robot, stamp) answered when I leave


class ZoneTable:
    """One robot's view of every zone: feed it requests, replies and presence; it says what to send
    and which zones it now holds."""

    def __init__(self, me: int) -> None:
        self.me = me
        self.clock = 0
        self.present: set[int] = set()    # other robots whose liveliness token is up
        self._zones: dict[str, _Zone] = {}

    def _zone(self, zone: str) -> _Zone:
        return self._zones.setdefault(zone, _Zone())

    def holds(self, zone: str) -> bool:
        return self._zones.get(zone, _Zone()).held

    def wanted(self) -> list[str]:
        return [z for z, s in self._zones.items() if s.stamp is not None and not s.held]

    def waiting_for(self, zone: str) -> set[int]:
        return set(self._zone(zone).waiting_for)

    # -- what this robot does ------------------------------------------------------------------
    def request(self, zone: str) -> tuple[Outgoing, bool]:
        """Ask for `zone`: the requests to send, and True if it is held already (no one to ask)."""
        z = self._zone(zone)
        if z.stamp is not None:
            return [], z.held
        self.clock += 1
        z.stamp, z.waiting_for = self.clock, set(self.present)
        z.held = not z.waiting_for
        return [(peer, ZoneRequest(zone=zone, stamp=z.stamp, robot=self.me)) for peer in sorted(self.present)], z.held

    def release(self, zone: str) -> Outgoing:
        """Leave (or stop waiting for) `zone`: the deferred replies to send."""
        z = self._zone(zone)
        out = [(peer, ZoneReply(zone=zone, stamp=stamp, robot=self.me)) for peer, stamp in sorted(z.deferred)]
        self._zones[zone] = _Zone()
        return out

    # -- what arrives --------------------------------------------------------------------------
    def on_request(self, msg: ZoneRequest) -> Outgoing:
        self.clock = max(self.clock, msg.stamp) + 1
        z = self._zone(msg.zone)
        mine_first = z.stamp is not None and (z.stamp, self.me) < (msg.stamp, msg.robot)
        if z.held or mine_first:
            z.deferred.add((msg.robot, msg.stamp))
            return []
        return [(msg.robot, ZoneReply(zone=msg.zone, stamp=msg.stamp, robot=self.me))]

    def on_reply(self, msg: ZoneReply) -> bool:
        """True if this reply lets the robot into the zone now."""
        z = self._zones.get(msg.zone)
        if z is None or z.stamp != msg.stamp or z.held:
            return False  # a reply to an earlier request, or one not needed
        z.waiting_for.discard(msg.robot)
        return self._grant(z)

    def peer_up(self, peer: int) -> Outgoing:
        """A robot appeared: it is asked for every zone this robot waits for."""
        if peer == self.me or peer in self.present:
            return []
        self.present.add(peer)
        out: Outgoing = []
        for name, z in self._zones.items():
            if z.stamp is not None and not z.held:
                z.waiting_for.add(peer)
                out.append((peer, ZoneRequest(zone=name, stamp=z.stamp, robot=self.me)))
        return out

    def peer_down(self, peer: int) -> list[str]:
        """A robot is gone: no one waits for it any more; the zones this robot now holds."""
        self.present.discard(peer)
        granted = []
        for name, z in self._zones.items():
            z.deferred = {(p, s) for p, s in z.deferred if p != peer}
            if z.stamp is not None and not z.held and peer in z.waiting_for:
                z.waiting_for.discard(peer)
                if self._grant(z):
                    granted.append(name)
        return granted

    @staticmethod
    def _grant(z: _Zone) -> bool:
        if not z.waiting_for and z.stamp is not None and not z.held:
            z.held = True
            return True
        return False
