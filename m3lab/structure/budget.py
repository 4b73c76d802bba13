"""Refuse a structure too big for this machine before building it, with the estimate.

The figure per tile is measured (docs/validation.md): a cube:20 (8,000 tiles) loaded, planned for 7
robots and simulated peaks at 76 MB above the interpreter, 9.8 kB a tile; a cube:30 loaded with
its planning context at 6.0 kB a tile. The graphs grow linearly with the tiles, so the estimate
is tiles x BYTES_PER_TILE; it is refused when above MEMORY_SHARE of the memory available now.
"""

from __future__ import annotations

from pathlib import Path

from m3lab.errors import ConfigError

BYTES_PER_TILE = 10_000
MEMORY_SHARE = 0.8
#: below this many tiles the check is not worth reading /proc/meminfo
CHECKED_FROM_TILES = 20_000


def available_bytes(meminfo: Path = Path("/proc/meminfo")) -> int | None:
    """MemAvailable of the Linux kernel, or None where there is none."""
    try:
        for line in meminfo.read_text().splitlines():
            if line.startswith("MemAvailable:"):
                return int(line.split()[1]) * 1024
    except (OSError, ValueError, IndexError):
        return None
    return None


def check_fits(tiles: int, what: str, available: int | None = None) -> None:
    """A ConfigError with the estimate when `tiles` tiles would not fit in memory now."""
    if tiles < CHECKED_FROM_TILES:
        return
    available = available_bytes() if available is None else available
    if available is None:
        return
    need = tiles * BYTES_PER_TILE
    if need > MEMORY_SHARE * available:
        raise ConfigError(f"{what}: {tiles:,} tiles need about {need / 1e9:.1f} GB ({BYTES_PER_TILE / 1000:.0f} kB a "
                          f"tile), more than {MEMORY_SHARE:.0%} of the {available / 1e9:.1f} GB available: refused")
