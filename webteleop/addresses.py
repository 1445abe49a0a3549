"""How the app's servers name themselves in the URLs they print: the viser app and the headset
bridge use the same host name, so the banner shows one address for the machine first; a wildcard
binding (``0.0.0.0``) listens on every interface, so the banner also lists each interface's
address (``http://0.0.0.0:8080`` means nothing to another computer's browser)."""

from __future__ import annotations

import array
import fcntl
import ipaddress
import socket
import struct
from urllib.parse import urlsplit, urlunsplit

LOOPBACK = ("127.0.0.1", "::1", "localhost")
WILDCARD = ("0.0.0.0", "::", "")
_SIOCGIFCONF = 0x8912  # Linux: the IPv4 address of every interface that is up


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


def interface_addresses() -> list[tuple[str, str]]:
    """``(interface, IPv4 address)`` of every interface that is up, loopback last (Linux
    ``SIOCGIFCONF``; elsewhere, or when that fails, the address of the default route)."""
    out: list[tuple[str, str]] = []
    try:
        with socket.socket(socket.AF_INET, socket.SOCK_DGRAM) as s:
            size = 40 * 128
            buf = array.array("B", b"\0" * size)
            addr, _ = buf.buffer_info()
            got = struct.unpack("iL", fcntl.ioctl(s.fileno(), _SIOCGIFCONF,
                                                  struct.pack("iL", size, addr)))[0]
            data = buf.tobytes()[:got]
            for off in range(0, len(data), 40):  # struct ifreq: name[16], sockaddr_in
                name = data[off:off + 16].split(b"\0", 1)[0].decode(errors="replace")
                out.append((name, socket.inet_ntoa(data[off + 20:off + 24])))
    except (OSError, struct.error):
        pass
    if not out:
        try:
            with socket.socket(socket.AF_INET, socket.SOCK_DGRAM) as s:
                s.connect(("10.255.255.255", 1))  # no packet is sent: this only picks a route
                out.append(("default route", s.getsockname()[0]))
        except OSError:
            pass
    out.sort(key=lambda t: ipaddress.ip_address(t[1]).is_loopback)
    return out


def other_urls(url: str, host: str) -> list[str]:
    """For a server bound to ``host`` and printed as ``url``: the same URL at each other
    address it answers on (every interface for a wildcard binding, loopback last; nothing for
    any other binding)."""
    if host not in WILDCARD:
        return []
    parts = urlsplit(url)
    shown = parts.hostname or ""
    out = []
    for ip in dict.fromkeys(ip for _, ip in interface_addresses()):
        if ip != shown:
            netloc = ip if parts.port is None else f"{ip}:{parts.port}"
            out.append(urlunsplit(parts._replace(netloc=netloc)))
    return out
