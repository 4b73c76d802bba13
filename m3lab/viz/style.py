"""The colours of the tile states, one table for the live view, the recording and the report."""

from __future__ import annotations

#: state -> (hex colour, opacity): planned tiles are ghosts, what stands is solid, what is gone is loud
STATE_STYLE: dict[str, tuple[str, float]] = {
    "planned": ("#9e9e9e", 0.25),
    "building": ("#ff9800", 0.8),
    "standing": ("#1f77b4", 1.0),
    "missing": ("#d62728", 0.6),
    "fallen": ("#8e44ad", 0.9),
    "taken-away": ("#e377c2", 0.6),
}


def rgba(state: str) -> tuple[float, float, float, float]:
    """The state's colour as r, g, b, a in [0, 1]."""
    colour, alpha = STATE_STYLE[state]
    return (int(colour[1:3], 16) / 255, int(colour[3:5], 16) / 255, int(colour[5:7], 16) / 255, alpha)
