"""Opening Zenoh sessions from one endpoint string: `embedded` (an in-process router) or a router.

Why one function: `cosim run --zenoh`, `record`, `replay --to zenoh`, `serve` and the live
viewer all take the same ENDPOINT argument, and they must agree on the safe defaults:

- multicast scouting is always off (nothing is announced on the LAN, no stray peers join);
- `embedded` and `cosim serve` listen on loopback only unless told otherwise;
- a client opened before its router fails at once with a clear message (Zenoh's own is
  `Unable to connect`), instead of blocking with `connect/timeout_ms: -1`.

TLS and user/password authentication come from a Zenoh JSON5 config file (`--zenoh-config
FILE`), loaded first; the endpoint and mode given on the command line then override its
`mode`, `listen/endpoints` / `connect/endpoints`, and scouting is switched off. For example, a
router with TLS and a user/password dictionary::

    {
      transport: {
        link: { tls: { listen_private_key: "server.key", listen_certificate: "server.crt",
                       root_ca_certificate: "ca.crt" } },
        auth: { usrpwd: { user: "cosim", password: "secret",
                          dictionary_file: "credentials.txt" } },  // lines of user:password
      },
    }

served with `cosim serve --listen tls/127.0.0.1:7447 --zenoh-config router.json5`; a client
config holds `transport/link/tls/root_ca_certificate` and `transport/auth/usrpwd/{user,password}`
and connects with `--connect tls/127.0.0.1:7447 --zenoh-config client.json5`.
"""

from __future__ import annotations

import ipaddress
import json
import re
import socket
from dataclasses import dataclass
from pathlib import Path

import zenoh

EMBEDDED = "embedded"
DEFAULT_LISTEN = "tcp/127.0.0.1:7447"


class ZenohSessionError(RuntimeError):
    """A session that could not be opened, with the endpoint and what to do about it."""


_RUST_LOCATION = re.compile(r"\s*\bat\s+\S+\.rs:\d+(:\d+)?\.?")


def zenoh_reason(exc: BaseException) -> str:
    """Zenoh's error text without the Rust source location it appends ("... at
    /root/.cargo/git/checkouts/zenoh-.../orchestrator.rs:447."): it says nothing to a user."""
    return _RUST_LOCATION.sub("", str(exc)).strip()


@dataclass
class OpenedSession:
    """A session plus the endpoint others connect to; `embedded` when we host the router."""

    session: zenoh.Session
    endpoint: str
    embedded: bool

    def close(self) -> None:
        if not self.session.is_closed():
            self.session.close()


def free_port(host: str = "127.0.0.1") -> int:
    """A TCP port free right now on `host` (racy by nature; good enough for loopback tests)."""
    with socket.socket(socket.AF_INET, socket.SOCK_STREAM) as s:
        s.bind((host, 0))
        return s.getsockname()[1]


def _base_config(config_file: str | Path | None) -> zenoh.Config:
    if config_file is None:
        return zenoh.Config()
    path = Path(config_file)
    if not path.is_file():
        raise ZenohSessionError(f"Zenoh config file {path} does not exist")
    try:
        return zenoh.Config.from_file(str(path))
    except Exception as exc:  # zenoh raises ZError with the JSON5 problem
        raise ZenohSessionError(
            f"Zenoh config file {path} is not valid: {zenoh_reason(exc)}"
        ) from None


def _insert(config: zenoh.Config, key: str, value: object) -> None:
    config.insert_json5(key, json.dumps(value))


def is_loopback(endpoint: str) -> bool:
    """True for `tcp/127.x.x.x:P`, `tcp/[::1]:P`, `tcp/localhost:P` (any link protocol)."""
    _, _, address = endpoint.partition("/")
    host = address.rsplit(":", 1)[0].strip("[]")
    if host == "localhost":
        return True
    try:
        return ipaddress.ip_address(host).is_loopback
    except ValueError:
        return False


def router_config(listen: list[str], config_file: str | Path | None = None) -> zenoh.Config:
    """A router listening on `listen`, multicast scouting off, on top of an optional file."""
    config = _base_config(config_file)
    _insert(config, "mode", "router")
    _insert(config, "listen/endpoints", listen)
    _insert(config, "scouting/multicast/enabled", False)
    return config


def client_config(connect: str, config_file: str | Path | None = None) -> zenoh.Config:
    """A client of the router at `connect`; it reconnects by itself if the router restarts."""
    config = _base_config(config_file)
    _insert(config, "mode", "client")
    _insert(config, "connect/endpoints", [connect])
    _insert(config, "scouting/multicast/enabled", False)
    return config


def open_router(listen: str | None = None, config_file: str | Path | None = None) -> OpenedSession:
    """Start an in-process router; `listen=None` picks a free loopback TCP port."""
    endpoint = listen or f"tcp/127.0.0.1:{free_port()}"
    try:
        session = zenoh.open(router_config([endpoint], config_file))
    except Exception as exc:
        raise ZenohSessionError(
            f"could not start a Zenoh router listening on {endpoint}: {zenoh_reason(exc)} "
            "(port in use? a bad TLS/auth config?)"
        ) from None
    return OpenedSession(session, endpoint, embedded=True)


def open_client(endpoint: str, config_file: str | Path | None = None) -> OpenedSession:
    """Connect to the router at `endpoint`; fails at once if nothing listens there."""
    try:
        session = zenoh.open(client_config(endpoint, config_file))
    except Exception as exc:
        raise ZenohSessionError(
            f"could not connect to a Zenoh router at {endpoint}: {zenoh_reason(exc)} "
            "(is `cosim serve` or another router running there?)"
        ) from None
    return OpenedSession(session, endpoint, embedded=False)


def embedded_listen(endpoint: str) -> str | None:
    """For `embedded` None (a free port), for `embedded:PORT` the loopback endpoint on PORT;
    ZenohSessionError for anything else that starts with `embedded`."""
    if endpoint == EMBEDDED:
        return None
    port = endpoint.removeprefix(f"{EMBEDDED}:")
    if not port.isdigit() or not 0 < int(port) < 65536:
        raise ZenohSessionError(f"{endpoint!r}: use 'embedded' or 'embedded:PORT' (1-65535)")
    return f"tcp/127.0.0.1:{int(port)}"


def is_embedded(endpoint: str) -> bool:
    return endpoint == EMBEDDED or endpoint.startswith(f"{EMBEDDED}:")


def open_session(endpoint: str, config_file: str | Path | None = None) -> OpenedSession:
    """`embedded`: an in-process router on a free loopback port, `embedded:PORT` on that
    port (so a recorder or viewer can be started against it first); anything else: a client
    of the router there."""
    if is_embedded(endpoint):
        return open_router(embedded_listen(endpoint), config_file)
    return open_client(endpoint, config_file)


def connectable(endpoint: str) -> str:
    """The endpoint a local process connects to for a router listening on `endpoint`.

    A router listening on a wildcard address (`0.0.0.0`, `[::]`) is reached on loopback.
    """
    proto, _, address = endpoint.partition("/")
    host, _, port = address.rpartition(":")
    if host in ("0.0.0.0", "[::]"):
        host = "127.0.0.1" if host == "0.0.0.0" else "[::1]"
    return f"{proto}/{host}:{port}"
