"""How to build a tabletop scene (:class:`TabletopConfig`), and the table area the arm passes
over, which taller objects keep out of. :mod:`scenes.tabletop` builds the scene from it."""

from __future__ import annotations

from dataclasses import dataclass

from scenes.view import detection_view_area

VIEW_AREA = detection_view_area()
"""The default placement area: object centres at least 5 cm inside the wrist image's footprint
on the table at the detection pose (:func:`scenes.view.detection_view_area`), so the first
picture sees every object whole."""

ARM_PATH_XY: tuple[float, float, float, float] = (0.19, 0.42, -0.13, 0.13)
"""(x_min, x_max, y_min, y_max), world metres: the table area the xArm6 (gripper and wrist camera
included) passes over on its joint-space path from the home pose to the detection pose."""
ARM_PATH_CLEARANCE = 0.192
"""How tall (m above the table) an object whose footprint reaches into :data:`ARM_PATH_XY` may
be: the arm's lowest collision geometry on that path is 0.197 m up (at home, the fingertips;
measured on the geoms' bounding boxes, which already err high), less 5 mm. The 19 cm mustard
bottle of the hard set still stands anywhere; the 20-25 cm boxes, cans and bottles keep away.
``tests/test_scenes_tabletop.py`` re-measures both from the model, so they cannot go stale."""


@dataclass(frozen=True)
class TabletopConfig:
    """How to build a tabletop scene.

    Attributes:
        n_objects: how many objects (ignored when ``objects`` is given).
        seed: seeds object choice, placement, resting pose and yaw.
        objects: explicit object type names (may repeat), or None = random from the library.
        categories: restrict the random choice to these categories.
        graspable_only: restrict the random choice to objects that fit the gripper.
        x_range: (min, max) object centre x, metres, in front of the arm (default: inside the
            wrist camera's view from the detection pose, :data:`VIEW_AREA`).
        y_range: (min, max) object centre y (default: the same).
        gap: smallest clearance between object footprints (m).
        arm_keep_out: (x_min, x_max, y_min, y_max) table area under the arm's path from home
            to the detection pose (with the arm): objects taller than ``arm_clearance`` keep
            their footprints out of it.
        arm_clearance: the tallest object allowed to reach into ``arm_keep_out`` (m).
        redraws: with random objects (``objects`` None), how many fresh draws of the object
            types to try when a draw does not fit; after that the scene holds fewer objects
            than asked (``TabletopScene.requested`` says how many were asked, and a warning
            says so).
        random_rest: pick a random stable resting orientation per object (else upright).
        with_arm: include the xArm6 (False = objects, table and a stand-in wrist camera at
            the detection pose, looking down; for object-only rendering).
        settle_time: longest simulated settling time (s).
        settle_speed: objects count as settled below this speed (m/s and rad/s).
        drop_height: clearance (m) above the table at which objects are released.
        table_half: (x, y) half size of the table top (m); the table is centred at x = 0.35.
        user_camera_pos: ZED-like user camera position (world, m).
        user_camera_target: the point it looks at.
        user_camera_fovy: its vertical field of view (deg).
        shadows: the key light casts shadows (prettier, ~2x slower to render on a CPU).
    """

    n_objects: int = 5
    seed: int = 0
    objects: tuple[str, ...] | None = None
    categories: tuple[str, ...] | None = None
    graspable_only: bool = False
    x_range: tuple[float, float] = VIEW_AREA[0]
    y_range: tuple[float, float] = VIEW_AREA[1]
    gap: float = 0.01
    arm_keep_out: tuple[float, float, float, float] = ARM_PATH_XY
    arm_clearance: float = ARM_PATH_CLEARANCE
    redraws: int = 3
    random_rest: bool = True
    with_arm: bool = True
    settle_time: float = 2.0
    settle_speed: float = 0.01
    drop_height: float = 0.002
    table_half: tuple[float, float] = (0.6, 0.6)
    user_camera_pos: tuple[float, float, float] = (1.05, 0.55, 0.65)
    user_camera_target: tuple[float, float, float] = (0.42, 0.0, 0.02)
    user_camera_fovy: float = 60.0
    shadows: bool = False
