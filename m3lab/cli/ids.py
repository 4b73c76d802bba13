"""Tile id lists on the command line: `7,4-5` is tiles 7, 4 and 5."""

from __future__ import annotations

from m3lab.errors import ConfigError


def parse_tile_ids(text: str, where: str) -> list[int]:
    """The ids of `text` (empty: none); `where` names the option in the error."""
    ids: list[int] = []
    if not text.strip():
        return ids
    try:
        for part in text.split(","):
            lo, _, hi = part.strip().partition("-")
            ids += list(range(int(lo), int(hi or lo) + 1))
    except ValueError:
        raise ConfigError(f"{where} {text!r}: expected tile ids like 1-9,12") from None
    return ids
