"""The JSONL transcript of serial traffic written by `record://` and played by `replay://`.

One JSON object a line: `{"t": seconds since the port was opened, "dir": "tx"|"rx", "data": "<hex>"}`,
where `tx` is what the host sent. Plain text so that a person can read and diff a recording.
"""

from __future__ import annotations

import json
import time
from dataclasses import dataclass
from pathlib import Path
from typing import IO

from m3lab.errors import ConfigError

DIRECTIONS = ("tx", "rx")


@dataclass(frozen=True)
class Chunk:
    """Bytes that crossed the port in one direction at one moment."""

    t: float
    dir: str
    data: bytes

    def to_json(self) -> str:
        return json.dumps({"t": round(self.t, 6), "dir": self.dir, "data": self.data.hex()})


def read_transcript(path: str | Path) -> list[Chunk]:
    """Parse a transcript; a malformed line is a ConfigError naming the file and line."""
    p = Path(path)
    from m3lab.config import read_text

    lines = read_text(p, "transcript").splitlines()  # names the byte offset of a non-UTF-8 byte
    chunks = []
    for n, line in enumerate(lines, start=1):
        if line.strip():
            chunks.append(_parse_line(line, f"{p}:{n}"))
    return chunks


def _parse_line(line: str, where: str) -> Chunk:
    try:
        obj = json.loads(line)
    except json.JSONDecodeError as exc:
        raise ConfigError(f"{where}: not JSON: {exc.msg}") from None
    if not isinstance(obj, dict):
        raise ConfigError(f"{where}: expected an object with keys t, dir, data")
    t, direction, data = obj.get("t"), obj.get("dir"), obj.get("data")
    if isinstance(t, bool) or not isinstance(t, (int, float)) or t < 0:
        raise ConfigError(f"{where}: 't' must be a non-negative number of seconds, got {t!r}")
    if direction not in DIRECTIONS:
        raise ConfigError(f"{where}: 'dir' must be 'tx' or 'rx', got {direction!r}")
    if not isinstance(data, str):
        raise ConfigError(f"{where}: 'data' must be a hex string, got {data!r}")
    try:
        raw = bytes.fromhex(data)
    except ValueError:
        raise ConfigError(f"{where}: 'data' is not hex: {data[:40]!r}") from None
    return Chunk(float(t), direction, raw)


class TranscriptWriter:
    """Appends chunks to a new transcript file, flushing each line so a crash loses nothing."""

    def __init__(self, path: str | Path, overwrite: bool = False) -> None:
        self.path = Path(path)
        self._file: IO[str] = open(self.path, "w" if overwrite else "x", encoding="ascii")
        self._t0 = time.monotonic()

    def write(self, direction: str, data: bytes) -> None:
        if data and not self._file.closed:
            chunk = Chunk(time.monotonic() - self._t0, direction, bytes(data))
            self._file.write(chunk.to_json() + "\n")
            self._file.flush()

    def close(self) -> None:
        self._file.close()


def write_transcript(path: str | Path, chunks: list[Chunk], overwrite: bool = False) -> None:
    """Write chunks with their own times (used to build transcripts in tests and tools)."""
    with open(path, "w" if overwrite else "x", encoding="ascii") as f:
        for chunk in chunks:
            f.write(chunk.to_json() + "\n")
