"""Settings every test runs under.

- Hypothesis is derandomised (examples follow from each test's source, the same on every run and
  machine), keeps no example database (a failure found once is not replayed into every later
  run of a clone; it is fixed and pinned as an explicit example instead) and has no deadline
  (a loaded CI machine is slow, not wrong); its caches live in the temp folder.
  ``HYPOTHESIS_PROFILE=explore`` searches randomly.
- MuJoCo's warnings go to Python's ``warnings``/logging instead of ``MUJOCO_LOG.TXT`` in the
  working directory, and the tests run in a temporary working directory, so nothing is written
  into the repository (subprocesses inherit it).
- ``chromium``: a headless chromium (Playwright) for a module's browser tests, which skip where
  none is installed.
"""

from __future__ import annotations

import logging
import os
import tempfile
from pathlib import Path

import pytest
from hypothesis import settings
from hypothesis.configuration import set_hypothesis_home_dir

# Hypothesis keeps caches (constants, unicode tables) under ./.hypothesis by default, the working
# directory at its import: the repository root. Keep them in the temp folder instead.
set_hypothesis_home_dir(Path(tempfile.gettempdir()) / "teleograsp-hypothesis")
settings.register_profile("ci", derandomize=True, database=None, deadline=None,
                          print_blob=True)
settings.register_profile("explore", derandomize=False, database=None, deadline=None,
                          max_examples=500)
settings.load_profile(os.environ.get("HYPOTHESIS_PROFILE", "ci"))

os.environ.setdefault("MUJOCO_GL", "egl")
os.environ.setdefault("PYOPENGL_PLATFORM", "egl")

REPO = Path(__file__).resolve().parent.parent


def _mujoco_warning(message: str) -> None:
    logging.getLogger("mujoco").warning("%s", message.strip())


def pytest_configure(config: pytest.Config) -> None:
    import mujoco

    mujoco.set_mju_user_warning(_mujoco_warning)


@pytest.fixture(scope="module")
def chromium():
    """A headless chromium for this module's browser tests (skipped where none is installed)."""
    from tests.helpers import chromium_path, headless_chromium

    exe = chromium_path()
    if exe is None:
        pytest.skip("Debian chromium not found (apt-get install -y chromium)")
    with headless_chromium(exe) as browser:
        yield browser


@pytest.fixture(scope="session", autouse=True)
def _tmp_working_directory(tmp_path_factory: pytest.TempPathFactory):
    """Run every test in a temporary folder: a stray relative path lands there, not in the repo."""
    before = Path.cwd()
    os.chdir(tmp_path_factory.mktemp("cwd"))
    yield
    os.chdir(before)
