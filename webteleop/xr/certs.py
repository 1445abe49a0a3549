"""TLS for the WebXR page: browsers grant WebXR only to a secure context, so a headset on the
LAN needs HTTPS. Use the operator's own certificate, or generate a self-signed one (the
``openssl`` command-line tool; see ``docs/webxr.md`` for trusting it on a Quest)."""

from __future__ import annotations

import ipaddress
import shutil
import socket
import ssl
import subprocess
from pathlib import Path

from grasping.errors import InvalidInputError, ServiceUnavailableError


def _san_entries(hosts: list[str]) -> str:
    out = []
    for h in dict.fromkeys(hosts):
        try:
            ipaddress.ip_address(h)
            out.append(f"IP:{h}")
        except ValueError:
            out.append(f"DNS:{h}")
    return ",".join(out)


def default_hosts() -> list[str]:
    """Names the certificate should cover: loopback, this machine's name and its LAN address."""
    hosts = ["localhost", "127.0.0.1", socket.gethostname()]
    try:
        with socket.socket(socket.AF_INET, socket.SOCK_DGRAM) as s:
            s.connect(("10.255.255.255", 1))  # no packet is sent: this only picks a route
            hosts.append(s.getsockname()[0])
    except OSError:
        pass
    return hosts


def generate_self_signed(folder: Path, hosts: list[str] | None = None,
                         days: int = 825) -> tuple[Path, Path]:
    """Write ``cert.pem`` and ``key.pem`` (RSA 2048, SHA-256, subjectAltName = ``hosts``)
    into ``folder``; returns their paths. An existing pair is kept.

    Raises:
        ServiceUnavailableError: no ``openssl`` on PATH, or it failed.
    """
    folder = Path(folder).expanduser()
    cert, key = folder / "cert.pem", folder / "key.pem"
    if cert.is_file() and key.is_file():
        return cert, key
    exe = shutil.which("openssl")
    if exe is None:
        raise ServiceUnavailableError("cannot generate a self-signed certificate: no openssl "
                                      "on PATH (install it, or pass --xr-cert/--xr-key)")
    folder.mkdir(parents=True, exist_ok=True)
    names = hosts or default_hosts()
    cmd = [exe, "req", "-x509", "-newkey", "rsa:2048", "-sha256", "-nodes", "-days", str(days),
           "-keyout", str(key), "-out", str(cert), "-subj", "/CN=teleograsp webxr",
           "-addext", f"subjectAltName={_san_entries(names)}",
           "-addext", "basicConstraints=critical,CA:TRUE",
           "-addext", "keyUsage=critical,digitalSignature,keyEncipherment,keyCertSign",
           "-addext", "extendedKeyUsage=serverAuth"]
    res = subprocess.run(cmd, capture_output=True, text=True, timeout=60, check=False)
    if res.returncode != 0:
        raise ServiceUnavailableError(f"openssl failed: {res.stderr.strip()[-400:]}")
    key.chmod(0o600)
    return cert, key


def server_context(cert: Path, key: Path) -> ssl.SSLContext:
    """A TLS server context over a PEM certificate (chain) and its private key.

    Raises:
        InvalidInputError: a file is missing or they do not form a valid pair.
    """
    cert, key = Path(cert).expanduser(), Path(key).expanduser()
    for p, what in ((cert, "certificate"), (key, "private key")):
        if not p.is_file():
            raise InvalidInputError(f"TLS {what} {p} does not exist")
    ctx = ssl.SSLContext(ssl.PROTOCOL_TLS_SERVER)
    try:
        ctx.load_cert_chain(str(cert), str(key))
    except ssl.SSLError as e:
        raise InvalidInputError(f"TLS certificate {cert} / key {key} unusable: {e}") from None
    return ctx
