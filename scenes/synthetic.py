"""A small synthetic tabletop for perception tests and benchmarks.

A MuJoCo scene built with ``MjSpec``: a grey table plane at z = 0, coloured boxes, cylinders,
spheres and thin discs at random poses, and a pinhole camera looking straight down from
``height`` metres, rendered offscreen. It returns the :class:`~teleograsp.core.frame.RGBDFrame` a
camera would deliver plus the ground truth (instance masks, object poses and sizes).

The ground truth is for *scoring only*: nothing in :mod:`grasping.perception` reads it.
This fixture exists so the perception stage can be tested without the full robot scene
(``scenes.TabletopScene``). It is a scene (MuJoCo, numpy and ``teleograsp.core`` only), so it
lives in ``scenes/`` rather than inside the perception package it tests; the perception tests,
``grasping detect --synthetic-seed`` and the perception/engine/distributed scripts use it.
"""

from __future__ import annotations

from dataclasses import dataclass

import mujoco
import numpy as np
from numpy.typing import NDArray

from teleograsp.core.frame import CameraIntrinsics, D435I_640x480, RGBDFrame
from teleograsp.core.transforms import R_MJCAM_CV, make_T, rot_x

_COLOURS = np.array([
    [0.85, 0.15, 0.12], [0.15, 0.55, 0.85], [0.20, 0.70, 0.25], [0.95, 0.80, 0.10],
    [0.60, 0.25, 0.70], [0.95, 0.50, 0.10], [0.10, 0.70, 0.70], [0.80, 0.30, 0.55],
    [0.35, 0.25, 0.15], [0.90, 0.90, 0.85],
])
KINDS = ("box", "cylinder", "sphere", "disc")


@dataclass(frozen=True)
class SyntheticObject:
    """Ground truth of one object: kind, world position of its centre, yaw, half sizes (m)."""

    kind: str
    position: NDArray[np.float64]
    yaw: float
    half_size: NDArray[np.float64]


@dataclass(frozen=True)
class SyntheticScene:
    """A rendered frame and its ground truth.

    Attributes:
        frame: the RGB-D frame (exact depth unless noise was asked for).
        gt_masks: (K, H, W) bool, visible pixels of each object.
        objects: the K objects, same order as ``gt_masks``.
    """

    frame: RGBDFrame
    gt_masks: NDArray[np.bool_]
    objects: list[SyntheticObject]


def _sample_object(rng: np.random.Generator, kind: str) -> tuple[NDArray[np.float64], float]:
    if kind == "box":
        hs = np.array([rng.uniform(0.015, 0.045), rng.uniform(0.01, 0.025),
                       rng.uniform(0.01, 0.04)])
    elif kind == "cylinder":
        r = rng.uniform(0.012, 0.035)
        hs = np.array([r, r, rng.uniform(0.01, 0.05)])
    elif kind == "sphere":
        r = rng.uniform(0.012, 0.03)
        hs = np.array([r, r, r])
    else:  # thin disc: a plate or a coin
        r = rng.uniform(0.02, 0.045)
        hs = np.array([r, r, rng.uniform(0.0075, 0.01)])
    return hs, float(rng.uniform(-np.pi, np.pi))


def make_scene(seed: int, num_objects: int, *, height: float = 0.45,
               intrinsics: CameraIntrinsics = D435I_640x480, kinds: tuple[str, ...] = KINDS,
               noise_std: float = 0.0, spread: float = 0.13, min_gap: float = 0.01,
               touching: bool = False, camera_tilt_deg: float = 0.0,
               camera_xy: tuple[float, float] = (0.0, 0.0), fingers_in_view: bool = False,
               extra_boxes: tuple[tuple[float, ...], ...] = ()) -> SyntheticScene:
    """Build and render a random tabletop.

    Args:
        seed: RNG seed; same seed, same scene.
        num_objects: objects to place (0 gives an empty table).
        height: camera height above the table (m); the camera looks straight down.
        intrinsics: camera model; the render uses its size and vertical field of view.
        kinds: object kinds to draw from (``KINDS``).
        noise_std: depth noise standard deviation at 1 m (grows with range squared), plus
            dropped pixels at depth edges, when > 0.
        spread: objects' centres lie in a square of this half side around the optical axis.
        min_gap: least gap between objects' bounding circles (m), unless ``touching``.
        touching: place the objects in a row, side by side, with no gap.
        camera_tilt_deg: tilt of the camera about its x axis (0 = straight down).
        camera_xy: camera position over the table (world x, y).
        fingers_in_view: add two dark finger-like blocks just below the camera at the image's
            bottom edge (the gripper seen by a wrist camera); they are not objects.
        extra_boxes: more boxes, each ``(x, y, yaw, half_x, half_y, half_z)``, appended to the
            objects (for hand-made cases: a wide tray, a thin sheet, a cube at the border).
    """
    rng = np.random.default_rng(seed)
    spec = mujoco.MjSpec()
    spec.visual.global_.offwidth = max(640, intrinsics.width)
    spec.visual.global_.offheight = max(480, intrinsics.height)
    spec.visual.headlight.ambient = [0.4, 0.4, 0.4]
    spec.visual.headlight.diffuse = [0.5, 0.5, 0.5]
    spec.visual.headlight.specular = [0.1, 0.1, 0.1]
    spec.worldbody.add_light(pos=[0.3, -0.2, 1.5], dir=[-0.2, 0.13, -1.0],
                             diffuse=[0.4, 0.4, 0.4], specular=[0.1, 0.1, 0.1])
    spec.worldbody.add_geom(type=mujoco.mjtGeom.mjGEOM_PLANE, size=[1.0, 1.0, 0.01],
                            rgba=[0.55, 0.55, 0.52, 1.0])
    objects: list[SyntheticObject] = []
    placed: list[tuple[NDArray[np.float64], float]] = []
    x_cursor = -spread
    for _ in range(num_objects):
        kind = str(kinds[int(rng.integers(len(kinds)))])
        hs, yaw = _sample_object(rng, kind)
        radius = float(np.hypot(hs[0], hs[1]))
        xy = None
        if touching:
            if kind == "box":
                yaw = 0.0
            half_x = hs[0] if kind == "box" else hs[0]
            xy = np.array([x_cursor + half_x, 0.0])
            x_cursor += 2 * half_x
        else:
            for _ in range(200):
                cand = rng.uniform(-spread, spread, size=2)
                if all(np.linalg.norm(cand - p) > radius + r + min_gap for p, r in placed):
                    xy = cand
                    break
        if xy is None:
            continue
        placed.append((xy, radius))
        pos = np.array([xy[0], xy[1], hs[2]])
        body = spec.worldbody.add_body(name=f"obj{len(objects)}", pos=pos.tolist(),
                                       quat=[np.cos(yaw / 2), 0, 0, np.sin(yaw / 2)])
        rgba = [*_COLOURS[len(objects) % len(_COLOURS)], 1.0]
        if kind == "box":
            body.add_geom(type=mujoco.mjtGeom.mjGEOM_BOX, size=hs.tolist(), rgba=rgba)
        elif kind == "sphere":
            body.add_geom(type=mujoco.mjtGeom.mjGEOM_SPHERE, size=[hs[0], 0, 0], rgba=rgba)
        else:
            body.add_geom(type=mujoco.mjtGeom.mjGEOM_CYLINDER, size=[hs[0], hs[2], 0], rgba=rgba)
        objects.append(SyntheticObject(kind, pos, yaw, hs))
    for x, y, yaw, hx, hy, hz in extra_boxes:
        hs = np.array([hx, hy, hz])
        pos = np.array([x, y, hz])
        body = spec.worldbody.add_body(name=f"obj{len(objects)}", pos=pos.tolist(),
                                       quat=[np.cos(yaw / 2), 0, 0, np.sin(yaw / 2)])
        body.add_geom(type=mujoco.mjtGeom.mjGEOM_BOX, size=hs.tolist(),
                      rgba=[*_COLOURS[len(objects) % len(_COLOURS)], 1.0])
        objects.append(SyntheticObject("box", pos, float(yaw), hs))
    tilt = np.deg2rad(camera_tilt_deg)
    cam_pos = np.array([camera_xy[0], camera_xy[1], height])
    spec.worldbody.add_camera(name="cam", pos=cam_pos.tolist(),
                              quat=[np.cos(tilt / 2), np.sin(tilt / 2), 0.0, 0.0],
                              fovy=intrinsics.fovy_deg)
    if fingers_in_view:
        for side in (-1.0, 1.0):  # 8-14 cm below the camera, toward the image's bottom edge
            spec.worldbody.add_geom(
                type=mujoco.mjtGeom.mjGEOM_BOX, size=[0.008, 0.01, 0.03],
                pos=[camera_xy[0] + side * 0.04, camera_xy[1] - 0.04, height - 0.11],
                rgba=[0.15, 0.15, 0.15, 1.0])
    model = spec.compile()
    data = mujoco.MjData(model)
    mujoco.mj_forward(model, data)
    h, w = intrinsics.height, intrinsics.width
    with mujoco.Renderer(model, h, w) as r:
        r.update_scene(data, "cam")
        rgb = r.render().copy()
        r.enable_depth_rendering()
        r.update_scene(data, "cam")
        depth = r.render().astype(np.float32)
        r.disable_depth_rendering()
        r.enable_segmentation_rendering()
        r.update_scene(data, "cam")
        seg = r.render()[..., 0].copy()
    geom_of_obj = [model.body(f"obj{i}").geomadr[0] for i in range(len(objects))]
    gt = np.stack([seg == g for g in geom_of_obj]) if geom_of_obj else np.zeros((0, h, w), bool)
    if noise_std > 0:
        depth = _add_noise(depth, noise_std, rng)
    T_world_camera = make_T(rot_x(tilt) @ R_MJCAM_CV, cam_pos)
    frame = RGBDFrame(rgb, depth, intrinsics, T_world_camera, stamp=0.0)
    return SyntheticScene(frame, gt, objects)


def _add_noise(depth: NDArray[np.float32], std_at_1m: float,
               rng: np.random.Generator) -> NDArray[np.float32]:
    """Range-dependent Gaussian noise, and dropouts on depth edges (as a stereo camera has)."""
    d = depth + rng.normal(0.0, 1.0, depth.shape).astype(np.float32) * std_at_1m * depth**2
    gy, gx = np.gradient(depth)
    edge = np.hypot(gx, gy) > 0.01
    drop = edge & (rng.random(depth.shape) < 0.5)
    d[drop] = 0.0
    return d.astype(np.float32)
