"""TLS for the WebXR page: browsers grant WebXR only to a secure context, so a headset on the
LAN needs HTTPS. Use the operator's own certificate, or generate a self-signed one (the
``openssl`` command-line tool; see ``docs/webxr.md`` for trusting its ``ca.pem`` on a Quest)."""

from __future__ import annotations

import ipaddress
import os
import shutil
import socket
import ssl
import subprocess
from pathlib import Path

from teleograsp.core.errors import InvalidInputError, ServiceUnavailableError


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


def _name_constraints(hosts: list[str]) -> str:
    out = []
    for h in dict.fromkeys(hosts):
        try:
            ip = ipaddress.ip_address(h)
            mask = "255.255.255.255" if ip.version == 4 else "FFFF:" * 7 + "FFFF"
            out.append(f"permitted;IP:{h}/{mask}")
        except ValueError:
            out.append(f"permitted;DNS:{h}")
    return ",".join(out)


def _openssl(exe: str, *args: str) -> str:
    res = subprocess.run([exe, *args], capture_output=True, text=True, timeout=60, check=False)
    if res.returncode != 0:
        raise ServiceUnavailableError(f"openssl {args[0]} failed: {res.stderr.strip()[-400:]}")
    return res.stdout


def _valid_for(exe: str, cert: Path, seconds: int) -> bool:
    res = subprocess.run([exe, "x509", "-in", str(cert), "-noout", "-checkend", str(seconds)],
                         capture_output=True, text=True, timeout=30, check=False)
    return res.returncode == 0


def _is_leaf(exe: str, cert: Path) -> bool:
    res = subprocess.run([exe, "x509", "-in", str(cert), "-noout", "-ext", "basicConstraints"],
                         capture_output=True, text=True, timeout=30, check=False)
    return res.returncode == 0 and "CA:FALSE" in res.stdout


def generate_self_signed(folder: Path, hosts: list[str] | None = None, days: int = 30,
                         ca_days: int = 90) -> tuple[Path, Path]:
    """Make a headset certificate in ``folder``; returns ``(cert.pem, key.pem)``.

    Two certificates: ``ca.pem``, a short-lived authority (``ca_days``) that may sign only for
    ``hosts`` (X.509 name constraints, ``pathlen:0``), the one the headset trusts; and the
    server's leaf ``cert.pem`` (``CA:FALSE``, subjectAltName = ``hosts``, serverAuth, ``days``),
    sent with ``ca.pem`` as its chain. A leaked authority key can mint certificates only for
    these names. An existing leaf valid for another day is kept; an expiring one is re-signed
    by the same authority (no reinstall) while that is valid; a pair made by older versions
    (a self-signed ``CA:TRUE`` certificate) is replaced.

    Raises:
        ServiceUnavailableError: no ``openssl`` on PATH, or it failed.
    """
    folder = Path(folder).expanduser()
    cert, key = folder / "cert.pem", folder / "key.pem"
    ca, ca_key = folder / "ca.pem", folder / "ca-key.pem"
    exe = shutil.which("openssl")
    if exe is None:
        if cert.is_file() and key.is_file():
            return cert, key
        raise ServiceUnavailableError("cannot generate a self-signed certificate: no openssl "
                                      "on PATH (install it, or pass --xr-cert/--xr-key)")
    if cert.is_file() and key.is_file() and ca.is_file() and _is_leaf(exe, cert) \
            and _valid_for(exe, cert, 86_400):
        return cert, key
    folder.mkdir(parents=True, exist_ok=True, mode=0o700)
    names = hosts or default_hosts()
    if not (ca.is_file() and ca_key.is_file() and _valid_for(exe, ca, days * 86_400)):
        _openssl(exe, "req", "-x509", "-newkey", "ec", "-pkeyopt", "ec_paramgen_curve:P-256",
                 "-sha256", "-nodes", "-days", str(ca_days), "-keyout", str(ca_key),
                 "-out", str(ca), "-subj", f"/CN=teleograsp webxr CA for {names[-1]}",
                 "-addext", "basicConstraints=critical,CA:TRUE,pathlen:0",
                 "-addext", "keyUsage=critical,keyCertSign,cRLSign",
                 "-addext", f"nameConstraints=critical,{_name_constraints(names)}")
        ca_key.chmod(0o600)
    csr, ext = folder / "leaf.csr", folder / "leaf.ext"
    ext.write_text("basicConstraints=critical,CA:FALSE\n"
                   "keyUsage=critical,digitalSignature,keyEncipherment\n"
                   "extendedKeyUsage=serverAuth\n"
                   f"subjectAltName={_san_entries(names)}\n")
    try:
        _openssl(exe, "req", "-newkey", "rsa:2048", "-nodes", "-keyout", str(key),
                 "-out", str(csr), "-subj", "/CN=teleograsp webxr")
        key.chmod(0o600)
        leaf = _openssl(exe, "x509", "-req", "-in", str(csr), "-CA", str(ca), "-CAkey",
                        str(ca_key), "-set_serial", str(int.from_bytes(os.urandom(8), "big")),
                        "-days", str(days), "-sha256", "-extfile", str(ext))
    finally:
        csr.unlink(missing_ok=True)
        ext.unlink(missing_ok=True)
    cert.write_text(leaf + ca.read_text())  # leaf first, then its chain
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
