"""The encoder's stage commands: a fast ``--help`` (torch loads only when a command runs) and
``eval-encoder --shapes`` on a set made by ``build-shapes``."""

from __future__ import annotations

import json
import os
import subprocess
import sys
from pathlib import Path

import pytest

REPO = Path(__file__).resolve().parent.parent


@pytest.mark.parametrize("module", ["grasping.encoder.shapeset", "grasping.encoder.train",
                                    "grasping.encoder.evaluate"])
def test_stage_help_does_not_import_torch(module, tmp_path):
    code = (f"import sys; import {module} as m\n"
            "try:\n    m.main(['--help'])\nexcept SystemExit:\n    pass\n"
            "print('TORCH', 'torch' in sys.modules)")
    env = {**os.environ,
           "PYTHONPATH": os.pathsep.join(x for x in (str(REPO), os.environ.get("PYTHONPATH"))
                                         if x)}
    res = subprocess.run([sys.executable, "-c", code], env=env, cwd=tmp_path,
                         capture_output=True, text=True, timeout=120, check=False)
    assert "usage: grasping" in res.stdout, res.stderr[-2000:]
    assert "TORCH False" in res.stdout


def test_eval_encoder_on_a_smoke_set_from_build_shapes(tmp_path, capsys):
    # The shipped weights trained on every type of a smoke set's held-out split: evaluating
    # `build-shapes --size smoke` with them used to end in "argmax of an empty sequence".
    from grasping.encoder import evaluate, shapeset

    shapes = tmp_path / "smoke.npz"
    assert shapeset.main(["--size", "smoke", "--out", str(shapes)]) == 0
    out_dir = tmp_path / "eval"
    assert evaluate.main(["--shapes", str(shapes), "--out-dir", str(out_dir),
                          "--no-baselines"]) == 0
    text = capsys.readouterr().out
    assert "NOT a held-out figure" in text
    res = json.loads((out_dir / "eval_full.json").read_text())
    assert res["seen_in_training"] is True and res["queries"] > 0 and res["library"] > 0
    assert 0.0 <= res["encoder"]["top1_type"] <= 1.0

