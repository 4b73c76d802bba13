"""The one overwrite policy: a file m3lab writes is refused if it exists, unless --overwrite.

Every output (results, plots, logs, recordings) is checked here before any work starts, so a
long run never ends by failing to write what it computed.
"""

from __future__ import annotations

import os
from pathlib import Path

from m3lab.errors import ConfigError


def prepare_output(path: str | os.PathLike[str], *, overwrite: bool, flag: str = "--out",
                   directory: bool = False) -> Path:
    """Check that `path` can be written now: its folder exists and is writable, and it does not
    exist yet unless `overwrite` (a directory: it may exist if empty). Returns it as a Path.

    `flag` names the option in the one-line error (`--log run.jsonl: ...`).
    """
    out = Path(path)
    parent = out.parent if str(out.parent) else Path(".")
    if not parent.is_dir():
        raise ConfigError(f"{flag} {out}: the folder {parent} does not exist")
    if not os.access(parent, os.W_OK | os.X_OK):
        raise ConfigError(f"{flag} {out}: the folder {parent} is not writable")
    if directory:
        if out.exists() and not out.is_dir():
            raise ConfigError(f"{flag} {out}: exists and is not a directory")
        if out.is_dir() and any(out.iterdir()) and not overwrite:
            raise ConfigError(f"{flag} {out}: the directory is not empty (use --overwrite)")
        return out
    if out.is_dir():
        raise ConfigError(f"{flag} {out}: is a directory, expected a file")
    if out.exists() and not overwrite:
        raise ConfigError(f"{flag} {out}: the file exists (use --overwrite to replace it)")
    return out
