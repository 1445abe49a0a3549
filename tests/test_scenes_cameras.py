"""Simulated cameras: projection matches the intrinsics, deprojected depth lands on the true
surface (noise off), frames are well formed, segmentation is ground truth kept apart."""

from __future__ import annotations

import os

os.environ.setdefault("MUJOCO_GL", "egl")

import mujoco
import numpy as np
import pytest
from scipy import ndimage

from robots.xarm6 import model as M
from robots.xarm6.constants import DETECTION_HEIGHT
from robots.xarm6.twin import detection_pose_joints
from scenes.cameras import UserCamera, WristCamera
from scenes.library import ObjectLibrary
from scenes.stage import base_spec
from scenes.tabletop import TabletopConfig, TabletopScene
from teleograsp.core.frame import CameraIntrinsics, D435I_640x480, RGBDFrame
from teleograsp.core.transforms import inv_T, transform_points

VISIBLE_GROUPS = np.array([1, 1, 1, 0, 0, 0], dtype=np.uint8)


@pytest.fixture(scope="module")
def lib() -> ObjectLibrary:
    return ObjectLibrary.default()


@pytest.fixture(scope="module")
def detection_scene(lib: ObjectLibrary) -> TabletopScene:
    """Arm at the detection pose (wrist camera 0.45 m above the table, looking down)."""
    scene = TabletopScene.build(
        TabletopConfig(objects=("chocolate_bar", "soda_can", "sugar_box", "rubber_duck", "mug",
                                "steel_cube_15mm"), seed=3, random_rest=True,
                       x_range=(0.32, 0.48), y_range=(-0.14, 0.14)), lib)
    m, d = scene.model, scene.data
    d.qpos[M.arm_qpos_indices(m)] = detection_pose_joints()
    mujoco.mj_forward(m, d)
    return scene


def _interior(seg: np.ndarray, margin: int = 2) -> np.ndarray:
    """Pixels whose (2 margin + 1)^2 neighbourhood holds one label (no silhouette edge)."""
    k = 2 * margin + 1
    return ndimage.minimum_filter(seg, k) == ndimage.maximum_filter(seg, k)


def test_projection_matches_intrinsics() -> None:
    """Small spheres at known points appear where the pinhole model with K puts them, also for
    intrinsics with an off-centre principal point and fx != fy."""
    spec = base_spec(TabletopConfig(with_arm=False))
    pts = np.array([[0.45, 0.0, 0.004], [0.53, 0.08, 0.024], [0.38, -0.1, 0.054]])
    for i, p in enumerate(pts):
        spec.worldbody.add_geom(name=f"marker{i}", type=mujoco.mjtGeom.mjGEOM_SPHERE,
                                size=[0.004, 0, 0], pos=p.tolist(), contype=0, conaffinity=0)
    m = spec.compile()
    d = mujoco.MjData(m)
    mujoco.mj_forward(m, d)
    for K in (D435I_640x480, CameraIntrinsics(640, 480, 600.0, 630.0, 300.0, 262.0)):
        with WristCamera(m, d, noise=False, intrinsics=K) as cam:
            seg = cam.segmentation()  # body ids: markers are world geoms -> use geom ids
            r = cam._renderer
            r.enable_segmentation_rendering()
            r.update_scene(d, camera=cam.camera_id)
            ids = r.render()[..., 0]
            r.disable_segmentation_rendering()
            assert seg.shape == (480, 640)
            p_cam = transform_points(inv_T(cam.T_world_camera), pts)
            uv = K.project(p_cam)
            for i in range(len(pts)):
                v, u = np.nonzero(ids == m.geom(f"marker{i}").id)
                assert len(u) > 20
                np.testing.assert_allclose([u.mean(), v.mean()], uv[i], atol=0.25)


def test_wrist_camera_frame(detection_scene: TabletopScene) -> None:
    m, d = detection_scene.model, detection_scene.data
    with WristCamera(m, d, noise=True, seed=0, geom_object=detection_scene.geom_object) as cam:
        f = cam.capture()
        assert isinstance(f, RGBDFrame)
        assert f.rgb.shape == (480, 640, 3) and f.rgb.dtype == np.uint8
        assert f.depth.dtype == np.float32
        assert f.intrinsics == D435I_640x480
        assert abs(m.cam_fovy[cam.camera_id] - D435I_640x480.fovy_deg) < 1e-9
        # Optical axis straight down from 0.45 m at the detection pose; OpenCV frame.
        T = f.T_world_camera
        np.testing.assert_allclose(T[:3, 2], [0, 0, -1], atol=2e-3)
        assert abs(T[2, 3] - DETECTION_HEIGHT) < 2e-3
        # The camera rides on link6: its pose is link6's pose times the model's camera offset.
        b = m.body("link6").id
        T_world_link6 = np.eye(4)
        T_world_link6[:3, :3] = d.xmat[b].reshape(3, 3)
        T_world_link6[:3, 3] = d.xpos[b]
        from robots.xarm6.constants import T_LINK6_CAMERA

        np.testing.assert_allclose(T_world_link6 @ T_LINK6_CAMERA, T, atol=1e-6)
        seg = cam.segmentation()
        assert set(np.unique(seg)) >= {-1, 0, 1, 2}
        assert 0.5 < f.valid.mean() < 1.0  # some holes, mostly returns
        # Capture does not read ground truth into the frame: no segmentation field exists.
        assert not hasattr(f, "segmentation")


def test_deprojection_lands_on_true_surface(detection_scene: TabletopScene) -> None:
    """Noise off: deprojected depth through K and T_world_camera is within 3 mm of the surface
    that a ray from the camera centre hits (mj_ray), on objects and table, at 0.45 m range."""
    m, d = detection_scene.model, detection_scene.data
    with WristCamera(m, d, noise=False, geom_object=detection_scene.geom_object) as cam:
        f = cam.capture()
        seg = cam.segmentation()
    rng = np.random.default_rng(0)
    o = f.T_world_camera[:3, 3]
    geomid = np.zeros(1, dtype=np.int32)
    for label, sel, tol in (("objects", seg >= 0, 3e-3), ("table", seg < 0, 0.5e-3)):
        v, u = np.nonzero(sel & f.valid & _interior(seg))
        k = rng.choice(len(u), size=min(300, len(u)), replace=False)
        u, v = u[k], v[k]
        pw = f.T_world_camera[:3, :3] @ f.deproject(u, v, f.depth[v, u]).T
        pw = pw.T + o
        errs = []
        for p in pw:
            ray = (p - o) / np.linalg.norm(p - o)
            dist = mujoco.mj_ray(m, d, o, ray, VISIBLE_GROUPS, 1, -1, geomid)
            assert dist > 0, label
            errs.append(np.linalg.norm(o + dist * ray - p))
        assert max(errs) < tol, (label, max(errs))
    assert 0.3 < float(np.median(f.depth[seg >= 0])) < 0.45


def test_box_top_face_depth(lib: ObjectLibrary) -> None:
    """A known box face: the stand-in wrist camera 0.45 m above the table sees the top of the
    cracker box lying flat at its exact height."""
    scene = TabletopScene.build(TabletopConfig(objects=("chocolate_bar",), seed=0, with_arm=False,
                                               x_range=(0.449, 0.451), y_range=(-0.001, 0.001)),
                                lib)
    with WristCamera(scene.model, scene.data, noise=False,
                     geom_object=scene.geom_object) as cam:
        f = cam.capture()
        seg = cam.segmentation()
    top = scene.object_aabbs()[0, 1, 2]
    pts = f.points_world((seg == 0) & _interior(seg))
    assert len(pts) > 1000
    np.testing.assert_allclose(pts[:, 2], top, atol=1e-3)


def test_user_camera_views_workspace(detection_scene: TabletopScene) -> None:
    m, d = detection_scene.model, detection_scene.data
    with UserCamera(m, d, noise=False, geom_object=detection_scene.geom_object) as cam:
        f = cam.capture()
        assert f.rgb.shape == (360, 640, 3)
        seg = cam.segmentation()
    assert set(range(len(detection_scene.object_names))) <= set(np.unique(seg))
    pts = f.points_world(seg >= 0)
    assert np.all(pts[:, 2] > -0.005)
    np.testing.assert_allclose(f.T_world_camera[:3, 3], TabletopConfig().user_camera_pos)


def test_noise_is_seeded(detection_scene: TabletopScene) -> None:
    m, d = detection_scene.model, detection_scene.data
    with WristCamera(m, d, noise=True, seed=5) as cam:
        first = cam.capture().depth
        second = cam.capture().depth  # the next numbers of the sequence
        cam.reseed(5)
        again = cam.capture().depth
    np.testing.assert_array_equal(first, again)
    assert not np.array_equal(first, second)
