"""Id lists on the command line: `7,4-5` is ids 7, 4 and 5 (tiles, tags)."""

from __future__ import annotations

from m3lab.errors import ConfigError


def parse_id_ranges(text: str, where: str, example: str = "1-9,12") -> list[int]:
    """The ids of `text` (empty: none); `where` names the option in the error, `example` shows the form."""
    ids: list[int] = []
    if not text.strip():
        return ids
    try:
        for part in text.split(","):
            lo, _, hi = part.strip().partition("-")
            ids += list(range(int(lo), int(hi or lo) + 1))
    except ValueError:
        raise ConfigError(f"{where} {text!r}: expected ids like {example}") from None
    return ids
