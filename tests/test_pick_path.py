"""One pick path: a demonstration-derived grasp executed by the operator's Execute
(``TeleopSession.execute``) on the twin passes through the demonstrated waypoints and lifts the
object by contact physics; and the benchmark's loop reads no ground truth to decide."""

from __future__ import annotations

import inspect
import os
from pathlib import Path

os.environ.setdefault("MUJOCO_GL", "egl")

import numpy as np  # noqa: E402
import pytest  # noqa: E402

from scenes.tabletop import TabletopConfig, TabletopScene  # noqa: E402
from teleograsp.bench.pool import TrialTask  # noqa: E402
from teleograsp.bench.world import HARD_AREA, World, library_for  # noqa: E402

pytestmark = pytest.mark.slow


@pytest.fixture(scope="module")
def demo_folder(tmp_path_factory: pytest.TempPathFactory) -> Path:
    """One screwdriver demonstration given through TeleopSession by the scripted operator."""
    from grasping.encoder.api import DEFAULT_WEIGHTS
    from teleograsp.bench.demonstrator import demo_dir, run_demonstration

    if not DEFAULT_WEIGHTS.is_file():
        pytest.skip("the shipped encoder weights are needed")
    root = tmp_path_factory.mktemp("demos")
    rec = run_demonstration(TrialTask("demonstrations", "operator", 0, 0,
                                      {"kind": "screwdriver", "index": 0, "root": str(root)}))
    assert "error" not in rec.info, rec.info
    return demo_dir(root, "screwdriver", 0)


def test_execute_runs_the_demonstrated_approach_and_lifts(demo_folder: Path) -> None:
    from grasping.demos.engine import LEARNED_RULES, GraspEngine
    from grasping.demos.library import DemoLibrary
    from grasping.search import engine_searcher
    from robots.xarm6.kinematics import XArm6Kinematics
    from webteleop.session import TeleopSession

    lib = DemoLibrary(None)
    for d in DemoLibrary(demo_folder).list():
        lib.add(d)
    cfg = TabletopConfig(objects=("screwdriver_precision",), seed=123, x_range=HARD_AREA[0],
                         y_range=HARD_AREA[1])
    world = World.build(cfg, library_for(None))
    try:
        session = TeleopSession(world.arm, XArm6Kinematics(), wrist_camera=world.camera,
                                searcher=engine_searcher(GraspEngine(lib)),
                                detection_joints=world.q_detection.copy)
        session.search(wait=True)
        sel = session.selected
        assert sel is not None, session.status
        g = session.grasps_for(sel)[0]
        assert g.provenance in LEARNED_RULES and g.waypoints is not None, g
        tcp: list[np.ndarray] = []
        body = world.scene.data.body(int(world.scene.object_body_ids[0]))
        z0, z_max = float(body.xpos[2]), [0.0]

        def record(m, d) -> None:  # noqa: ANN001 - MuJoCo model, data
            tcp.append(world.arm.get_state().T_world_tcp[:3, 3].copy())
            z_max[0] = max(z_max[0], float(body.xpos[2]) - z0)

        world.arm.step_callback = record
        assert session.execute(wait=True), session.status
        world.arm.step_callback = None
        assert f"executed the {g.provenance} grasp" in session.status, session.status
        path = np.stack(tcp)
        plan = session.planner.approach_poses(g, world.arm.kin.fk(world.q_detection))
        for T in plan:  # every rest point of the demonstrated approach was passed within 5 mm
            assert np.linalg.norm(path - T[:3, 3], axis=1).min() < 0.005
        assert len(plan) >= 2  # the demonstration's shape, not just a pre-grasp
        assert session._s.last_pick is not None and session._s.last_pick.held, session.status
        # the operator's result line is the pick's own description, with the planned lift
        line = session.last_execute
        assert f": {session._s.last_pick.describe()}; lifted " in line, line
        lifted_cm = float(line.rsplit("; lifted ", 1)[1].removesuffix(" cm"))
        assert any(abs(lifted_cm - h * 100) < 0.5 for h in session.planner.config.lifts), line
        assert z_max[0] > 0.10  # lifted by contact physics
        assert float(body.xpos[2]) - z0 > 0.10  # and still in the hand after the retreat
    finally:
        world.close()


GT_METHODS = [(TabletopScene, "object_poses"), (TabletopScene, "object_positions"),
              (TabletopScene, "object_aabbs")]
ALLOWED = {"teleograsp.bench.scoring", "teleograsp.bench.oracle", "teleograsp.bench.demonstrator"}


def test_the_pick_loop_reads_ground_truth_only_to_score(monkeypatch) -> None:
    """Every read of the simulator's object poses or segmentation during a trial comes from
    the scoring module (or the oracle), never from the loop, the methods or the pick."""
    from scenes.cameras import WristCamera
    from teleograsp.bench import runners

    callers: list[str] = []

    def spy(cls, name):  # noqa: ANN001, ANN202
        orig = getattr(cls, name)

        def wrapped(self, *a, **k):  # noqa: ANN001, ANN202
            mod = inspect.getmodule(inspect.stack()[1].frame)
            callers.append(mod.__name__ if mod else "?")
            return orig(self, *a, **k)
        monkeypatch.setattr(cls, name, wrapped)

    for cls, name in [*GT_METHODS, (WristCamera, "segmentation")]:
        spy(cls, name)
    for method in ("ours", "centroid"):
        rec = runners.run_normal(TrialTask("normal", method, 0, 1, {
            "objects_per_scene": 3, "max_attempts": 2, "render_width": 320}))
        assert "error" not in rec.info, rec.info
        assert any(a.attempted for a in rec.attempts)
    outside = sorted({c for c in callers if c not in ALLOWED and not c.startswith("scenes.")})
    assert outside == [], f"ground truth read by {outside}"
    assert "teleograsp.bench.scoring" in callers


def test_no_bench_module_but_scoring_names_the_simulators_truth() -> None:
    """A static check beside the dynamic one: the loop, methods, execution and runners do not
    name the simulator's ground-truth accessors."""
    import teleograsp.bench as pkg

    names = ("object_poses", "object_positions", "object_aabbs", "segmentation(",
             "geom_object", "match_masks", "surface_world", "on_table")
    root = Path(pkg.__file__).parent
    for f in ("trial.py", "execute.py", "methods.py", "runners.py", "experiments.py",
              "world.py"):
        text = (root / f).read_text()
        if f == "methods.py":  # the oracle's proposer, named as such, reads it via scoring
            text = text.split("def propose_oracle")[0] + text.split("def ours")[1]
        if f == "world.py":  # the camera is built with the scene's geom->object map
            text = text.replace("geom_object=scene.geom_object", "")
        if f == "runners.py":  # the trial record keeps the scene as placed
            text = text.replace("object_truth", "")
        found = [n for n in names if n in text]
        assert found == [], f"{f} names {found}"
