"""Who may talk to the app's websockets: the ``Origin`` rule, failed-token throttling and
warning aggregation (one client must not flood the log).

A browser always sends ``Origin`` with a websocket handshake, and a web page cannot forge it: a
connection whose ``Origin`` is not one of the pages this process serves (or an
``--allow-origin`` entry) comes from some other site the operator has open, and is refused. A
client without ``Origin`` is not a browser page (a script on a machine that can reach the port):
it may watch, and takes control only with the access token (or, on the headset bridge, the
cookie its own served page carries).
"""

from __future__ import annotations

import logging
import threading
import time
from collections import deque
from typing import Iterable
from urllib.parse import urlsplit

LOOPBACK_NAMES = ("localhost", "127.0.0.1", "[::1]")
WILDCARD_HOSTS = ("0.0.0.0", "::", "")


def normalize_origin(origin: str) -> str | None:
    """``scheme://host[:port]`` lower-cased with the default port dropped; None if malformed."""
    if not isinstance(origin, str) or len(origin) > 512:
        return None
    try:
        parts = urlsplit(origin.strip())
        port = parts.port
    except ValueError:
        return None
    scheme = parts.scheme.lower()
    host = (parts.hostname or "").lower()
    if scheme not in ("http", "https") or not host or parts.path not in ("", "/") \
            or parts.query or parts.username or parts.password:
        return None
    if ":" in host:
        host = f"[{host}]"
    if port is None or (scheme, port) in (("http", 80), ("https", 443)):
        return f"{scheme}://{host}"
    return f"{scheme}://{host}:{port}"


def host_names(bind_host: str) -> list[str]:
    """The names a browser may use to reach a server bound to ``bind_host``."""
    names: list[str] = list(LOOPBACK_NAMES)
    if bind_host in WILDCARD_HOSTS:
        from webteleop.certs import default_hosts

        names += default_hosts()
    elif bind_host not in ("127.0.0.1", "localhost", "::1"):
        names.append(bind_host if ":" not in bind_host else f"[{bind_host}]")
    return list(dict.fromkeys(n.lower() for n in names))


class OriginPolicy:
    """The origins allowed to open a websocket: the served pages plus ``extra``.

    Args:
        bind_host: the address the server binds (a wildcard adds this machine's names).
        port: the served page's port.
        schemes: ``("http",)`` or ``("https",)`` as served.
        extra: further origins (``--allow-origin``), e.g. ``https://quest.local:8443``.
    """

    def __init__(self, bind_host: str, port: int, schemes: Iterable[str] = ("http",),
                 extra: Iterable[str] = ()) -> None:
        allowed: set[str] = set()
        for scheme in schemes:
            for name in host_names(bind_host):
                o = normalize_origin(f"{scheme}://{name}:{port}")
                if o is not None:
                    allowed.add(o)
        for e in extra:
            o = normalize_origin(e)
            if o is None:
                from teleograsp.core.errors import InvalidInputError

                raise InvalidInputError(f"--allow-origin {e!r} is not an origin "
                                        "(scheme://host[:port], e.g. https://quest.local:8443)")
            allowed.add(o)
        self.allowed = frozenset(allowed)

    def check(self, origin: str | None) -> str:
        """``"absent"`` (no header: not a browser page), ``"ours"`` or ``"foreign"``."""
        if origin is None:
            return "absent"
        o = normalize_origin(origin)
        return "ours" if o is not None and o in self.allowed else "foreign"


class FailureThrottle:
    """At most ``limit`` failed attempts per key in ``window_s``; beyond that, refused until
    the window has passed. Thread-safe."""

    def __init__(self, limit: int = 5, window_s: float = 60.0) -> None:
        self.limit, self.window_s = limit, window_s
        self._lock = threading.Lock()
        self._fails: dict[str, deque[float]] = {}

    def _recent(self, key: str, now: float) -> deque[float]:
        q = self._fails.setdefault(key, deque())
        while q and now - q[0] > self.window_s:
            q.popleft()
        return q

    def blocked_for(self, key: str) -> float:
        """Seconds until ``key`` may try again (0 = now)."""
        now = time.monotonic()
        with self._lock:
            q = self._recent(key, now)
            if len(q) < self.limit:
                return 0.0
            return max(self.window_s - (now - q[0]), 0.0)

    def failed(self, key: str) -> None:
        now = time.monotonic()
        with self._lock:
            self._recent(key, now).append(now)
            if len(self._fails) > 10_000:  # forget idle keys (bounded memory)
                for k in [k for k, v in self._fails.items() if not v][:5_000]:
                    del self._fails[k]


class WarningLimiter:
    """Log the first ``burst`` warnings per key, then one summary line per ``period_s``
    with the count suppressed meanwhile. Thread-safe."""

    def __init__(self, logger: logging.Logger, burst: int = 5, period_s: float = 10.0) -> None:
        self.logger, self.burst, self.period_s = logger, burst, period_s
        self._lock = threading.Lock()
        self._state: dict[str, list[float]] = {}  # key -> [count in burst, suppressed, t_last]

    def warn(self, key: str, msg: str, *args: object) -> bool:
        """Log ``msg % args`` for ``key`` unless it is flooding; returns whether it logged."""
        now = time.monotonic()
        with self._lock:
            st = self._state.setdefault(key, [0, 0, now])
            if st[0] < self.burst:
                st[0] += 1
                st[2] = now
                suppressed = 0
            elif now - st[2] >= self.period_s:
                suppressed = int(st[1])
                st[1], st[2] = 0, now
            else:
                st[1] += 1
                return False
            if len(self._state) > 10_000:
                self._state.clear()
        if suppressed:
            self.logger.warning(msg + " (%d similar warnings suppressed)", *args, suppressed)
        else:
            self.logger.warning(msg, *args)
        return True
