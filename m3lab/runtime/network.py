"""The Zenoh session of an m3lab process on the lab network (`network:` in the lab file).

With endpoints, they are the lab's Zenoh routers (zenohd on the lab's server, or the router
that `m3lab demo` and the tests start on loopback, `open_router`): every process connects to
them as a client, so its traffic and its liveliness tokens reach every other process through
them, whatever machine it runs on. Without endpoints, the process is a peer found by Zenoh's
multicast scouting (one Wi-Fi segment; unreliable there, zenoh #113, so labs name a router).
"""

from __future__ import annotations

import json
from collections.abc import Sequence
from typing import TYPE_CHECKING

from m3lab.errors import ConfigError
from m3lab.schema.lab import NetworkSpec

if TYPE_CHECKING:
    from m3lab.labconfig import LabConfig


def lab_key(lab: LabConfig) -> bytes:
    """The lab's key (network.key_file, else $M3LAB_LAB_KEY_FILE / $M3LAB_LAB_KEY); refused without
    one: every process of the lab signs and checks with it."""
    from m3lab.coordinator.auth import load_lab_key

    key = load_lab_key(key_file=lab.key_file)
    if key is None:
        raise ConfigError(f"{lab.path}: no lab key (network.key_file, $M3LAB_LAB_KEY_FILE or $M3LAB_LAB_KEY): "
                          "the lab's processes act on signed messages only")
    return key


def lab_zenoh_config(network: NetworkSpec):  # type: ignore[no-untyped-def]
    """A Zenoh config for one process of the lab: a client of its routers, or a scouting peer."""
    import zenoh

    cfg = zenoh.Config()
    if network.endpoints:
        cfg.insert_json5("mode", '"client"')
        cfg.insert_json5("connect/endpoints", json.dumps(list(network.endpoints)))
        cfg.insert_json5("scouting/multicast/enabled", "false")
    else:
        cfg.insert_json5("mode", '"peer"')
        cfg.insert_json5("scouting/multicast/enabled", "true")
    return cfg


def open_lab_session(network: NetworkSpec):  # type: ignore[no-untyped-def]
    """A Zenoh session on the lab network; a ConfigError naming the endpoints if none answers."""
    import zenoh

    try:
        return zenoh.open(lab_zenoh_config(network))
    except zenoh.ZError as exc:
        where = ", ".join(network.endpoints) or "multicast scouting"
        raise ConfigError(f"network.endpoints {where}: cannot open a Zenoh session ({exc}); is the lab's "
                          "Zenoh router running?") from None


def open_router(endpoints: Sequence[str]):  # type: ignore[no-untyped-def]
    """A Zenoh router listening on `endpoints`: the simulated lab's stand-in for the lab's zenohd."""
    import zenoh

    cfg = zenoh.Config()
    cfg.insert_json5("mode", '"router"')
    cfg.insert_json5("listen/endpoints", json.dumps(list(endpoints)))
    cfg.insert_json5("scouting/multicast/enabled", "false")
    try:
        return zenoh.open(cfg)
    except zenoh.ZError as exc:
        raise ConfigError(f"cannot listen on {', '.join(endpoints)} ({exc})") from None
