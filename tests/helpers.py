"""Helpers the tests and the ``scripts/`` benchmarks share: a free loopback port, waiting on a
condition, and headless chromium through Playwright."""

from __future__ import annotations

import shutil
import socket
import time
from contextlib import contextmanager
from typing import Any, Callable, Iterator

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
