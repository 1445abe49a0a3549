"""The settings every test runs under (tests/conftest.py) hold: a clone's test run is the same
every time and leaves nothing in the repository."""

from __future__ import annotations

import os
from pathlib import Path

from hypothesis import settings

REPO = Path(__file__).resolve().parent.parent


def test_hypothesis_is_derandomised_without_a_database():
    if os.environ.get("HYPOTHESIS_PROFILE", "ci") != "ci":
        return  # someone asked for the exploring profile on purpose
    assert settings.default.derandomize is True
    assert settings.default.database is None
    assert settings.default.deadline is None


def test_tests_run_outside_the_repository(tmp_path):
    cwd = Path.cwd().resolve()
    assert REPO != cwd and REPO not in cwd.parents
    import mujoco

    m = mujoco.MjModel.from_xml_string(
        "<mujoco><worldbody><body><freejoint/><geom size='.1'/></body></worldbody></mujoco>")
    d = mujoco.MjData(m)
    d.qpos[:] = float("nan")  # MuJoCo warns (it would write MUJOCO_LOG.TXT into the cwd)
    mujoco.mj_step(m, d)
    assert not (REPO / "MUJOCO_LOG.TXT").exists()
    assert not (cwd / "MUJOCO_LOG.TXT").exists()  # the warning went to logging
