"""The addresses another machine can open: a server bound to a wildcard (``0.0.0.0``) listens on
every interface, but ``http://0.0.0.0:8080`` means nothing to another computer's browser."""

from __future__ import annotations

import array
import fcntl
import ipaddress
import socket
import struct

WILDCARD_HOSTS = ("0.0.0.0", "::", "")
LOOPBACK_NAMES = ("127.0.0.1", "localhost", "::1")
_SIOCGIFCONF = 0x8912  # Linux: the IPv4 address of every interface that is up


def interface_addresses() -> list[tuple[str, str]]:
    """``(interface, IPv4 address)`` of every interface that is up, loopback last (Linux
    ``SIOCGIFCONF``; elsewhere the address of the default route)."""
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
                ip = socket.inet_ntoa(data[off + 20:off + 24])
                out.append((name, ip))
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


def reachable_urls(host: str, port: int, scheme: str = "http", path: str = "") -> list[str]:
    """The URLs a browser should open for a server bound to ``host``: for a wildcard, one per
    interface (loopback last); for loopback, ``localhost``; else ``host`` itself."""
    if host in LOOPBACK_NAMES:
        return [f"{scheme}://localhost:{port}{path}"]
    if host in WILDCARD_HOSTS:
        addrs = [ip for _, ip in interface_addresses()]
        if addrs:
            return [f"{scheme}://{ip}:{port}{path}" for ip in dict.fromkeys(addrs)]
        return [f"{scheme}://{socket.gethostname()}:{port}{path}"]
    return [f"{scheme}://{host}:{port}{path}"]
