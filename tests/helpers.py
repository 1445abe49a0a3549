"""Helpers the tests and the ``scripts/`` benchmarks share: a free loopback port, waiting on a
condition, a call on its own thread, headless chromium through Playwright, and the operator
app on the twin."""

from __future__ import annotations

import shutil
import socket
import threading
import time
from contextlib import contextmanager
from typing import TYPE_CHECKING, Any, Callable, Iterator

if TYPE_CHECKING:
    from webteleop.app import AppConfig, TeleopApp
    from webteleop.session import TeleopSession
    from webteleop.wiring import TwinRig

CHROMIUM_ARGS = ["--no-sandbox", "--disable-gpu", "--disable-background-networking",
                 "--disable-component-update", "--disable-sync", "--no-first-run"]
"""Flags of every headless chromium the tests and benchmarks start (no GPU, no network of
its own, no first-run pages)."""


def free_port() -> int:
    """A TCP port on 127.0.0.1 that nothing listens on now (the OS picks it)."""
    with socket.socket(socket.AF_INET, socket.SOCK_STREAM) as s:
        s.bind(("127.0.0.1", 0))
        return int(s.getsockname()[1])


def poll(pred: Callable[[], Any], timeout: float, interval: float = 0.05) -> bool:
    """Whether ``pred()`` turned true within ``timeout`` s (asked every ``interval`` s)."""
    t_end = time.monotonic() + timeout
    while time.monotonic() < t_end:
        if pred():
            return True
        time.sleep(interval)
    return False


def wait_for(pred: Callable[[], Any], timeout: float, what: str, interval: float = 0.05) -> None:
    """Wait until ``pred()`` is true.

    Raises:
        AssertionError: it was not within ``timeout`` s; the message names ``what``.
    """
    if not poll(pred, timeout, interval):
        raise AssertionError(f"timed out after {timeout} s waiting for {what}")


def in_thread(fn: Callable[..., Any], *args: Any, **kw: Any) -> tuple[threading.Thread, list]:
    """Start ``fn(*args, **kw)`` on a daemon thread: (the thread, a list that receives what
    the call returned, or the exception it raised, once it ends)."""
    out: list = []

    def run() -> None:
        try:
            out.append(fn(*args, **kw))
        except BaseException as e:  # noqa: BLE001 - the caller looks at what it raised
            out.append(e)

    t = threading.Thread(target=run, daemon=True)
    t.start()
    return t, out


def chromium_path() -> str | None:
    """The installed chromium (Debian's ``chromium``, else ``chromium-browser``), or None."""
    return shutil.which("chromium") or shutil.which("chromium-browser")


@contextmanager
def headless_chromium(exe: str) -> Iterator[Any]:
    """A headless chromium ``exe`` (with :data:`CHROMIUM_ARGS`) through Playwright's sync
    API, closed on the way out."""
    from playwright.sync_api import sync_playwright

    with sync_playwright() as p:
        browser = p.chromium.launch(executable_path=exe, headless=True, args=CHROMIUM_ARGS)
        try:
            yield browser
        finally:
            browser.close()


@contextmanager
def open_twin_app(config: AppConfig, token: str | None = None,
             **rig: Any) -> Iterator[tuple[TwinRig, TeleopSession, TeleopApp]]:
    """The operator app (``config``) over a twin rig (``build_twin_rig(**rig)``) and its
    session (``token``): (rig, session, app). On the way out the session is stopped and
    given 10 s to go idle, then the app and the rig are closed."""
    from webteleop.app import TeleopApp
    from webteleop.wiring import build_twin_rig, session_for

    twin = build_twin_rig(**rig)
    session = session_for(twin, token=token)
    app = TeleopApp(session, twin.user_camera, twin.wrist_camera, config)
    try:
        yield twin, session, app
    finally:
        session.stop()
        session.wait_idle(10.0)
        app.stop()
        twin.close()
