"""Authenticated envelopes for every message between m3lab processes, sans I/O.

The lab network is shared with other people's machines, so nothing that arrives is trusted
until it proves it came from a holder of the lab's key, in this run, and has not been seen
before. A message is sealed as

    b"M3A1" | sender u16 | epoch u64 | counter u64 | body length u32 | body | HMAC-SHA256 tag (32 bytes)

with the tag over a domain string, the run's id and everything before the tag. The sender is
the signer's robot index, its epoch the time it booted (ns since 1970; a restarted robot's is
larger, so its new messages are told from replays of its old ones), and the counter numbers
its envelopes from 1 in that epoch. The receiver's per-sender `ReplayWindow` accepts each
(sender, epoch, counter) once: a replayed copy, even one that looks like a retransmission, is
rejected before the agent sees it (the agent's own retransmissions are new envelopes). A
relay in m3lab's protocol is a new message that the relaying robot originates and signs; an
envelope passed on unchanged keeps its originator's signature, since the tag covers the
originator and not the hop.

Rejections are `Rejected(kind, detail)`, kind one of REJECTION_KINDS; the transport counts
them and never acts on the message.
"""

from __future__ import annotations

import hashlib
import hmac
import os
import re
import secrets
import stat
import struct
import threading
import time
from dataclasses import dataclass, field
from pathlib import Path

from m3lab.errors import ConfigError

MAGIC = b"M3A1"
HEADER = struct.Struct(">4sHQQI")
TAG_BYTES = 32
KEY_MIN_BYTES = 32
DOMAIN = b"m3lab envelope v1\0"
#: the largest envelope accepted, up to 2000 tiles: the biggest message (a type 4 or a split
#: offer naming every tile and its parent, as JSON) is under 14 bytes a tile; envelope_limit()
#: allows 32 bytes a tile above that
MAX_ENVELOPE_BYTES = 64 * 1024
WINDOW = 1024  # counters accepted behind the newest seen, each once
KEY_ENV = "M3LAB_LAB_KEY"
KEY_FILE_ENV = "M3LAB_LAB_KEY_FILE"
REJECTION_KINDS = ("oversized", "truncated", "unsigned", "forged", "replayed")
_CHUNK = re.compile(r"^[A-Za-z0-9_\-.]+$")


class Rejected(Exception):
    """An envelope that is not acted on; `kind` says why (REJECTION_KINDS)."""

    def __init__(self, kind: str, detail: str) -> None:
        super().__init__(f"{kind}: {detail}")
        self.kind = kind
        self.detail = detail


def check_key_chunk(value: str, what: str) -> str:
    """A lab prefix or run id: one Zenoh key-expression chunk, no wildcards or separators."""
    if not _CHUNK.match(value):
        raise ConfigError(f"{what} {value!r}: use letters, digits, '_', '-' and '.' only (one key-expression chunk)")
    return value


def envelope_limit(tiles: int) -> int:
    """The size limit for a structure of `tiles` tiles: MAX_ENVELOPE_BYTES, or more for a large one."""
    return max(MAX_ENVELOPE_BYTES, 32 * tiles + 1024)


def new_run_id() -> str:
    return secrets.token_hex(8)


def new_epoch() -> int:
    """A boot epoch: later than any earlier boot of this machine (ns since 1970)."""
    return time.time_ns()


# -- the key -----------------------------------------------------------------------------------

def load_lab_key(environ: dict[str, str] | None = None, key_file: str | Path | None = None) -> bytes | None:
    """The lab's key: `key_file`, else $M3LAB_LAB_KEY_FILE, else $M3LAB_LAB_KEY (hex); None if none is set.

    A key file holds the key in hex (at least 32 bytes) and may be read by its owner only; one
    inside the m3lab repository is refused, so that a key is never committed.
    """
    environ = os.environ if environ is None else environ
    path = key_file or environ.get(KEY_FILE_ENV)
    if path:
        return _key_from_file(Path(path))
    text = environ.get(KEY_ENV)
    if text:
        return _key_from_hex(text.strip(), f"${KEY_ENV}")
    return None


def _key_from_file(path: Path) -> bytes:
    where = f"lab key file {path}"
    try:
        info = path.stat()
    except OSError as exc:
        raise ConfigError(f"{where}: {exc.strerror}") from None
    if info.st_mode & (stat.S_IRWXG | stat.S_IRWXO):
        raise ConfigError(f"{where}: readable by others (mode {stat.S_IMODE(info.st_mode):o}); chmod 600 it")
    repo = Path(__file__).resolve().parents[2]
    if (repo / ".git").exists() and path.resolve().is_relative_to(repo):
        raise ConfigError(f"{where}: inside the repository {repo}; keep the lab's key out of it")
    try:
        text = path.read_text(encoding="ascii").strip()
    except (OSError, UnicodeDecodeError) as exc:
        raise ConfigError(f"{where}: not a hex key ({exc})") from None
    return _key_from_hex(text, where)


def _key_from_hex(text: str, where: str) -> bytes:
    try:
        key = bytes.fromhex(text)
    except ValueError:
        raise ConfigError(f"{where}: expected the key in hex (`openssl rand -hex 32`)") from None
    if len(key) < KEY_MIN_BYTES:
        raise ConfigError(f"{where}: the key is {len(key)} bytes; use at least {KEY_MIN_BYTES}")
    return key


# -- sealing and opening -----------------------------------------------------------------------

def _tag(key: bytes, run_id: str, signed: bytes) -> bytes:
    return hmac.new(key, DOMAIN + run_id.encode() + b"\0" + signed, hashlib.sha256).digest()


class Signer:
    """One process's sealing of its outgoing messages (thread-safe: one counter for all)."""

    def __init__(self, key: bytes, run_id: str, sender: int, epoch: int | None = None) -> None:
        if not 0 <= sender < 1 << 16:
            raise ValueError(f"sender {sender} does not fit the envelope's 16 bits")
        self.key, self.run_id, self.sender = key, run_id, sender
        self.epoch = new_epoch() if epoch is None else epoch
        self._counter = 0
        self._lock = threading.Lock()

    def seal(self, body: bytes) -> bytes:
        with self._lock:
            self._counter += 1
            counter = self._counter
        signed = HEADER.pack(MAGIC, self.sender, self.epoch, counter, len(body)) + body
        return signed + _tag(self.key, self.run_id, signed)


@dataclass(frozen=True)
class Opened:
    sender: int
    epoch: int
    counter: int
    body: bytes


@dataclass
class ReplayWindow:
    """Which (epoch, counter) of each sender have been accepted: each once, newer epochs reset."""

    size: int = WINDOW
    _epoch: dict[int, int] = field(default_factory=dict)
    _top: dict[int, int] = field(default_factory=dict)
    _seen: dict[int, int] = field(default_factory=dict)  # bit i: counter top - i accepted

    def check(self, sender: int, epoch: int, counter: int) -> str | None:
        """Why (sender, epoch, counter) is a replay, or None if it is new."""
        current = self._epoch.get(sender)
        if current is None or epoch > current:
            return None
        if epoch < current:
            return f"epoch {epoch} of robot {sender} is older than its current {current} (before a restart)"
        top = self._top[sender]
        if counter > top:
            return None
        behind = top - counter
        if behind >= self.size:
            return f"counter {counter} of robot {sender} is {behind} behind the newest, outside the window"
        if self._seen[sender] >> behind & 1:
            return f"counter {counter} of robot {sender} was accepted before"
        return None

    def accept(self, sender: int, epoch: int, counter: int) -> None:
        if self._epoch.get(sender) != epoch:
            self._epoch[sender], self._top[sender], self._seen[sender] = epoch, counter, 1
            return
        top = self._top[sender]
        if counter > top:
            self._seen[sender] = (self._seen[sender] << (counter - top) | 1) & ((1 << self.size) - 1)
            self._top[sender] = counter
        else:
            self._seen[sender] |= 1 << (top - counter)


class Verifier:
    """One receiver's opening of envelopes: size, framing, signature, then the replay window."""

    def __init__(self, key: bytes, run_id: str, max_bytes: int = MAX_ENVELOPE_BYTES,
                 window: ReplayWindow | None = None) -> None:
        self.key, self.run_id, self.max_bytes = key, run_id, max_bytes
        self.window = window or ReplayWindow()
        self._lock = threading.Lock()

    def open(self, payload: bytes, sender: int | None = None) -> Opened:
        """The authenticated envelope, or Rejected; the window records it only when all checks pass.

        `sender`: the robot the transport says it came from (the key expression's); an envelope
        signed by another is rejected as "forged" before the window sees it."""
        if len(payload) > self.max_bytes:
            raise Rejected("oversized", f"{len(payload)} bytes, more than {self.max_bytes}")
        if not payload.startswith(MAGIC):
            raise Rejected("unsigned", f"{len(payload)} bytes that are no m3lab envelope")
        if len(payload) < HEADER.size + TAG_BYTES:
            raise Rejected("truncated", f"{len(payload)} bytes, shorter than an empty envelope")
        _, signer, epoch, counter, length = HEADER.unpack_from(payload)
        if len(payload) != HEADER.size + length + TAG_BYTES:
            raise Rejected("truncated", f"{len(payload)} bytes for a body of {length}")
        signed, tag = payload[:-TAG_BYTES], payload[-TAG_BYTES:]
        if not hmac.compare_digest(tag, _tag(self.key, self.run_id, signed)):
            raise Rejected("forged", f"the signature of a message from robot {signer} does not verify "
                                     "under this run's key")
        if sender is not None and sender != signer:
            raise Rejected("forged", f"signed by robot {signer} but sent as robot {sender}")
        with self._lock:
            replay = self.window.check(signer, epoch, counter)
            if replay is not None:
                raise Rejected("replayed", replay)
            self.window.accept(signer, epoch, counter)
        return Opened(signer, epoch, counter, signed[HEADER.size:])
