"""Reading a recording back: how many messages each topic holds, up to a tear.

A run killed mid-way leaves an MCAP without its summary and with its last chunk cut; the
stream reader takes every complete record before the cut, so what was flushed is not lost.
"""

from __future__ import annotations

from collections.abc import Iterator
from dataclasses import dataclass
from pathlib import Path

from m3lab.errors import ConfigError


@dataclass(frozen=True)
class RecordingCounts:
    """Messages per topic; `complete` False when the file ends in a torn record (a killed run)."""

    counts: dict[str, int]
    complete: bool


def count_messages(path: str | Path) -> RecordingCounts:
    recording = RecordingMessages(path)
    counts: dict[str, int] = {}
    for topic, _ in recording:
        counts[topic] = counts.get(topic, 0) + 1
    return RecordingCounts(dict(sorted(counts.items())), recording.complete)


@dataclass
class RecordingMessages:
    """Iterated: every message of the recording as (topic, data), in the file's order, up to a
    tear. `complete` (once iterated): whether the file ended in its footer."""

    path: str | Path
    complete: bool = False

    def __iter__(self) -> Iterator[tuple[str, bytes]]:
        from mcap.exceptions import McapError
        from mcap.records import Channel, Footer, Message
        from mcap.stream_reader import StreamReader

        topics: dict[int, str] = {}
        self.complete = False
        try:
            with open(self.path, "rb") as f:
                try:
                    for record in StreamReader(f).records:
                        if isinstance(record, Channel):
                            topics[record.id] = record.topic
                        elif isinstance(record, Message):
                            yield topics.get(record.channel_id, str(record.channel_id)), record.data
                        elif isinstance(record, Footer):
                            self.complete = True
                except (McapError, EOFError, ValueError):
                    self.complete = False  # torn at the end: everything before it was given
        except OSError as exc:
            raise ConfigError(f"{self.path}: cannot read the recording ({exc.strerror or exc})") from None
