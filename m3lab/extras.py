"""Optional dependencies: the core installs with pip alone; heavier libraries come in extras.

A command that needs a library from an extra imports it through `require`, so that a user
without it is told, in one line and exit 2, which extra to install rather than shown a traceback.
"""

from __future__ import annotations

import importlib
from types import ModuleType

from m3lab.errors import M3labError

PACKAGE = "m3lab"


class MissingExtra(M3labError):
    """A library from one of m3lab's extras is not installed (or is installed but cannot load)."""


def install_hint(extra: str) -> str:
    return f"pip install '{PACKAGE}[{extra}]'"


def require(module: str, extra: str) -> ModuleType:
    """Import `module`, or raise MissingExtra naming the extra that provides it.

    A module that is present but fails to load (a shared library it links against is missing,
    as open3d without libusb) is reported with the loader's own reason beside the hint.
    """
    try:
        return importlib.import_module(module)
    except ModuleNotFoundError as exc:
        if exc.name is not None and exc.name != module and not module.startswith(exc.name + "."):
            raise MissingExtra(f"{module} cannot be imported ({exc}): {install_hint(extra)}") from None
        raise MissingExtra(f"{module} is not installed: {install_hint(extra)}") from None
    except (ImportError, OSError) as exc:
        reason = str(exc).splitlines()[0] if str(exc) else type(exc).__name__
        raise MissingExtra(f"{module} is installed but cannot be loaded ({reason}): "
                           f"reinstall with {install_hint(extra)}") from None
