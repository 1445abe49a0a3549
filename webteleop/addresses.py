"""How the app's servers name themselves in the URLs they print: the viser app and the headset
bridge use the same host name, so the banner shows one address for the machine."""

from __future__ import annotations

LOOPBACK = ("127.0.0.1", "::1", "localhost")
WILDCARD = ("0.0.0.0", "::", "")


def url_host(host: str) -> str:
    """The host to print for a server bound to ``host``: ``localhost`` for loopback, this
    machine's LAN address for a wildcard binding (what another device on the network opens),
    else ``host`` itself."""
    if host in LOOPBACK:
        return "localhost"
    if host in WILDCARD:
        from webteleop.certs import default_hosts

        return default_hosts()[-1]
    return host
