"""Who may act: many browsers (and a headset) may watch one session, one at a time holds control.

:class:`ControlArbiter` keeps the connected clients, which of them presented the access token
(required when the server listens on anything but loopback) and which one holds control.
:class:`~webteleop.client.ClientHandle` is what a UI calls: every action goes through the
arbiter first, and a viewer's request changes nothing; the refusal is told to that viewer only.

Who may take control: with no token (a loopback binding), a client the UI *vouched* for (a
browser on the page this process served: right ``Origin``, or the headset page's cookie) and
in-process callers; a remote client nothing vouches for may watch but never take control. With
a token, every client presents it first. Wrong tokens are throttled per address and logged at
WARNING with the address (aggregated, so one client cannot flood the log).
"""

from __future__ import annotations

import hmac
import logging
import secrets
import threading

from webteleop.access import FailureThrottle, WarningLimiter

LOOPBACK_HOSTS = ("127.0.0.1", "localhost", "::1")
log = logging.getLogger(__name__)


def needs_token(host: str) -> bool:
    """Whether binding ``host`` needs an access token (anything but loopback does)."""
    return host not in LOOPBACK_HOSTS


def new_token() -> str:
    return secrets.token_urlsafe(9)


class ControlArbiter:
    """Clients, tokens and the one control holder. Thread-safe.

    Args:
        token: access token; None (a loopback binding) means a client may take control when
            its UI vouched for it (see the module docstring).
        max_failures: wrong tokens allowed per address per ``failure_window_s``.
    """

    def __init__(self, token: str | None = None, *, max_failures: int = 5,
                 failure_window_s: float = 60.0) -> None:
        self.token = token
        self._lock = threading.Lock()
        self._clients: set[str] = set()
        self._authed: set[str] = set()
        self._vouched: set[str] = set()
        self._address: dict[str, str] = {}
        self._holder: str | None = None
        self.throttle = FailureThrottle(max_failures, failure_window_s)
        self._warn = WarningLimiter(log)

    def register(self, client_id: str, *, vouched: bool = True,
                 address: str | None = None) -> None:
        """Add a client. ``vouched``: its UI vouches that it is the page this process served
        (in-process callers are); ``address``: where it connects from (throttling, logs)."""
        with self._lock:
            self._clients.add(client_id)
            if vouched:
                self._vouched.add(client_id)
            else:
                self._vouched.discard(client_id)
            if address is not None:
                self._address[client_id] = str(address)

    def unregister(self, client_id: str) -> bool:
        """Forget a client; returns True if it held control (which is now free)."""
        with self._lock:
            self._clients.discard(client_id)
            self._authed.discard(client_id)
            self._vouched.discard(client_id)
            self._address.pop(client_id, None)
            held = self._holder == client_id
            if held:
                self._holder = None
            return held

    @property
    def holder(self) -> str | None:
        with self._lock:
            return self._holder

    def _is_authed(self, client_id: str) -> bool:
        if self.token is None:
            return client_id in self._vouched
        return client_id in self._authed

    def is_authenticated(self, client_id: str) -> bool:
        with self._lock:
            return self._is_authed(client_id)

    def address_of(self, client_id: str) -> str:
        with self._lock:
            return self._address.get(client_id, client_id)

    def authenticate(self, client_id: str, token: str) -> bool:
        """Check ``token`` (constant-time); on success the client may take control. Wrong
        tokens are counted per address: past the limit, attempts are refused unchecked."""
        ok, _ = self.try_token(client_id, token)
        return ok

    def try_token(self, client_id: str, token: object) -> tuple[bool, str]:
        """:meth:`authenticate` with the reason: ``(accepted, message)``."""
        if self.token is None:
            with self._lock:
                if client_id in self._vouched:
                    return True, "no token needed"
            return False, (f"client {client_id}: this server has no access token; take control "
                           "from the page it serves")
        address = self.address_of(client_id)
        wait = self.throttle.blocked_for(address)
        if wait > 0:
            self._warn.warn(f"throttled:{address}", "access token attempts from %s throttled "
                            "(client %s)", address, client_id)
            return False, f"too many wrong access tokens: try again in {wait:.0f} s"
        try:
            given = token.strip().encode("utf-8") if isinstance(token, str) else b""
        except UnicodeEncodeError:  # a lone surrogate is not a token
            given = b""
        ok = bool(given) and hmac.compare_digest(given, self.token.encode())
        if ok:
            with self._lock:
                self._authed.add(client_id)
            return True, "token accepted"
        self.throttle.failed(address)
        self._warn.warn(f"wrong:{address}", "wrong access token from %s (client %s)",
                        address, client_id)
        return False, "wrong access token"

    def take(self, client_id: str) -> tuple[bool, str]:
        """Give control to ``client_id`` if it is authenticated and nobody else holds it."""
        with self._lock:
            if not self._is_authed(client_id):
                if self.token is None:
                    return False, (f"client {client_id}: not the page this server served "
                                   "(foreign or missing Origin); control refused")
                return False, f"client {client_id}: enter the access token first"
            if self._holder not in (None, client_id):
                return False, f"client {self._holder} holds control; it must release it first"
            self._holder = client_id
            return True, f"client {client_id} has control"

    def release(self, client_id: str) -> tuple[bool, str]:
        with self._lock:
            if self._holder != client_id:
                return False, f"client {client_id} does not hold control"
            self._holder = None
            return True, f"client {client_id} released control"

    def may_act(self, client_id: str) -> bool:
        with self._lock:
            return self._holder == client_id
