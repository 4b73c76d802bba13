"""m3lab: the lab controller for the M3 multi-robot assembly testbed."""

from __future__ import annotations


def __getattr__(name: str) -> str:
    """`m3lab.__version__`, read from the installed metadata only when asked: importlib.metadata
    costs more than the rest of `m3lab --help`."""
    if name != "__version__":
        raise AttributeError(f"module 'm3lab' has no attribute {name!r}")
    from importlib.metadata import PackageNotFoundError, version

    try:
        return version("m3lab")
    except PackageNotFoundError:  # running from a source tree that is not installed
        return "0.0.0+src"
