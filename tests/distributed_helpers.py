"""Process helpers for the distributed tests: loopback endpoints, bounded start, sure cleanup
(a free port: :func:`tests.helpers.free_port`)."""

from __future__ import annotations

import os
import subprocess
import sys
import time
from pathlib import Path

REPO = Path(__file__).resolve().parent.parent


def endpoint(port: int) -> str:
    return f"tcp/127.0.0.1:{port}"


class Procs:
    """Started subprocesses; ``cleanup()`` kills every one still running."""

    def __init__(self) -> None:
        self.procs: list[subprocess.Popen] = []

    def start(self, *args: str, ready: str = "ready", timeout: float = 60.0) -> subprocess.Popen:
        path = os.pathsep.join(x for x in (str(REPO), os.environ.get("PYTHONPATH")) if x)
        env = {**os.environ, "MUJOCO_GL": os.environ.get("MUJOCO_GL", "egl"),
               "PYTHONUNBUFFERED": "1", "PYTHONPATH": path}
        # The working directory is the test session's temporary one (tests/conftest.py), so a
        # MUJOCO_LOG.TXT or any other stray file lands there, not in the repository.
        p = subprocess.Popen([sys.executable, "-m", *args], cwd=Path.cwd(), env=env,
                             stdout=subprocess.PIPE, stderr=subprocess.STDOUT, text=True)
        self.procs.append(p)
        deadline = time.monotonic() + timeout
        lines = []
        assert p.stdout is not None
        while time.monotonic() < deadline:
            line = p.stdout.readline()
            if not line:
                break
            lines.append(line)
            if ready in line:
                return p
        self.kill(p)
        raise RuntimeError(f"{args[0]} did not start within {timeout} s:\n{''.join(lines)}")

    @staticmethod
    def kill(p: subprocess.Popen) -> None:
        if p.poll() is None:
            p.kill()
        p.wait(10)
        if p.stdout is not None:
            p.stdout.close()

    def cleanup(self) -> None:
        for p in self.procs:
            self.kill(p)
        self.procs.clear()
