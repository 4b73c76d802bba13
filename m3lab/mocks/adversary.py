"""A peer on the lab network that does not hold the lab's key: it sniffs a run and floods it.

It connects to the robots' Zenoh endpoints as any machine on the network could, subscribes to
everything under the lab's prefix (so it learns the run's id and captures genuine envelopes),
and publishes on the robots' own keys: forged envelopes (well formed, signed under a key of its
own), unsigned messages (the JSON forgery of issue 14), replays of the captured envelopes,
truncated and oversized copies of them, and random bytes. The flood test and
`bench/bench_security.py` use it; what it sends is counted by kind in `sent`.
"""

from __future__ import annotations

import hashlib
import json
import random
import re
import secrets
import threading
import time
from dataclasses import dataclass, field

from m3lab.coordinator.auth import MAX_ENVELOPE_BYTES, Signer
from m3lab.coordinator.messages import Message, MsgType
from m3lab.coordinator.runtime import encode, zenoh_config

KINDS = ("forged", "unsigned", "replayed", "truncated", "oversized", "garbage")
_INBOX = re.compile(r"^(?P<prefix>[^/]+)/(?P<run>[^/]+)/robot/(?P<dst>\d+)/from/(?P<src>\d+)$")


@dataclass
class Adversary:
    endpoints: list[str]
    prefix: str = "m3lab"
    seed: int = 0
    captured: list[tuple[str, bytes]] = field(default_factory=list)
    sent: dict[str, int] = field(default_factory=lambda: dict.fromkeys(KINDS, 0))

    def __post_init__(self) -> None:
        import zenoh

        self._rng = random.Random(self.seed)
        self._lock = threading.Lock()
        self.session = zenoh.open(zenoh_config([], self.endpoints))
        self._sub = self.session.declare_subscriber(f"{self.prefix}/**", self._sniff)
        self._own_key = secrets.token_bytes(32)
        self._mine: set[bytes] = set()

    def _sniff(self, sample) -> None:  # type: ignore[no-untyped-def]
        payload = bytes(sample.payload.to_bytes())
        with self._lock:
            if hashlib.sha256(payload).digest() not in self._mine:  # its own puts come back too
                self.captured.append((str(sample.key_expr), payload))

    def wait_for_traffic(self, timeout_s: float) -> bool:
        deadline = time.monotonic() + timeout_s
        while time.monotonic() < deadline:
            with self._lock:
                if self.captured:
                    return True
            time.sleep(0.01)
        return False

    def _target(self) -> tuple[str, str, int, int, bytes]:
        """A captured (key, run, dst, src, payload) to aim at."""
        with self._lock:
            key, payload = self._rng.choice(self.captured)
        m = _INBOX.match(key)
        assert m is not None, key
        return key, m["run"], int(m["dst"]), int(m["src"]), payload

    def _bad(self, kind: str) -> tuple[str, bytes]:
        key, run, dst, src, genuine = self._target()
        rng = self._rng
        if kind == "forged":  # a real envelope's shape, a tile list that would end the run, the wrong key
            msg = Message(src, dst, MsgType.BUILT_LIST, rng.randrange(1, 1000), tuple(range(1, 28)))
            return key, Signer(self._own_key, run, src).seal(encode(msg))
        if kind == "unsigned":
            d = {"src": src, "dst": dst, "type": 10, "seq": rng.randrange(1, 1000), "data": list(range(1, 28))}
            return key, json.dumps(d).encode()
        if kind == "replayed":
            return key, genuine
        if kind == "truncated":
            return key, genuine[:rng.randrange(4, len(genuine))]  # its magic kept: framing must catch it
        if kind == "oversized":
            return key, genuine + bytes(MAX_ENVELOPE_BYTES)
        return key, rng.randbytes(rng.randrange(1, 300))

    def flood(self, duration_s: float, rate_hz: float = 400.0) -> None:
        """Publish bad messages of every kind, in turn, for `duration_s`."""
        end = time.monotonic() + duration_s
        i = 0
        while time.monotonic() < end:
            kind = KINDS[i % len(KINDS)]
            key, payload = self._bad(kind)
            with self._lock:
                self._mine.add(hashlib.sha256(payload).digest())
            self.session.put(key, payload)
            self.sent[kind] += 1
            i += 1
            time.sleep(1.0 / rate_hz)

    def close(self) -> None:
        self._sub.undeclare()
        self.session.close()
