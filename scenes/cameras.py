"""Simulated RGB-D cameras over a live MuJoCo scene.

- :class:`WristCamera`: the eye-in-hand RealSense D435i (640 x 480, ``D435I_640x480``
  intrinsics) rendered from the model's ``wrist_camera`` on link6.
- :class:`UserCamera`: the fixed ZED-like camera viewing the workspace (``user_camera``,
  640 x 360 by default) for the operator's point cloud.
- :class:`SnapshotCamera`: either of them as several threads use it while physics runs (the
  app's cameras, the robot server's twin cameras), rendered on a :class:`RenderThread`.

Each ``.capture()`` returns a :class:`teleograsp.core.frame.RGBDFrame` (RGB, float32 depth in metres
with the noise model of :mod:`scenes.depth_noise`, intrinsics, ``T_world_camera``); ``noise=False``
gives exact depth. ``.segmentation()`` renders ground-truth per-pixel object ids: it is for
scoring only and kept out of the frame on purpose. One ``mujoco.Renderer`` is kept per camera.

MuJoCo cameras look along their -z with y up; the OpenCV optical frame (x right, y down,
z forward) is that frame turned 180 degrees about x: ``R_world_cv = R_world_mj diag(1, -1, -1)``.
"""

from __future__ import annotations

import threading
from collections.abc import Callable
from concurrent.futures import ThreadPoolExecutor
from typing import Any, TypeVar

import mujoco
import numpy as np
from numpy.typing import NDArray

from robots.camera import RenderedCamera
from scenes.depth_noise import D435I_NOISE, ZED2_NOISE, DepthNoiseConfig, apply_depth_noise
from teleograsp.core.errors import InvalidInputError
from teleograsp.core.frame import CameraIntrinsics, D435I_640x480, RGBDFrame
from teleograsp.core.transforms import R_MJCAM_CV, make_T

T = TypeVar("T")


class SimCamera(RenderedCamera):
    """A named MuJoCo camera rendered to RGB-D frames.

    Args:
        model, data: the live scene.
        camera: camera name in the model.
        intrinsics: wanted pinhole intrinsics; the model camera's projection is set to them
            (focal length and principal point, MuJoCo's ``intrinsic``/``sensorsize`` fields).
        noise: True = the default noise for this camera, False = exact depth, or a config.
        seed: seeds the noise (each capture draws the next numbers).
        geom_object: (ngeom,) object index per geom (``TabletopScene.geom_object``) for
            segmentation; None = segment by body id.
    """

    default_noise: DepthNoiseConfig = D435I_NOISE

    def __init__(self, model: mujoco.MjModel, data: mujoco.MjData, camera: str,
                 intrinsics: CameraIntrinsics, noise: bool | DepthNoiseConfig = True,
                 seed: int = 0, geom_object: NDArray[np.int64] | None = None) -> None:
        cid = mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_CAMERA, camera)
        if cid < 0:
            raise InvalidInputError(f"the model has no camera named {camera!r}")
        vis = model.vis.global_
        if intrinsics.width > vis.offwidth or intrinsics.height > vis.offheight:
            raise InvalidInputError(
                f"camera {camera!r}: {intrinsics.width}x{intrinsics.height} exceeds the model's "
                f"offscreen buffer {vis.offwidth}x{vis.offheight}")
        self.model, self.data, self.name, self.camera_id = model, data, camera, int(cid)
        self.intrinsics = intrinsics
        _set_camera_intrinsics(model, self.camera_id, intrinsics)
        if noise is True:
            self.noise: DepthNoiseConfig | None = self.default_noise
        elif noise is False:
            self.noise = None
        else:
            self.noise = noise
        self._rng = np.random.default_rng(seed)
        self._geom_object = geom_object
        self._renderer = mujoco.Renderer(model, intrinsics.height, intrinsics.width)

    def reseed(self, seed: int) -> None:
        """Restart the noise's random sequence from ``seed``."""
        self._rng = np.random.default_rng(seed)

    # --- pose --------------------------------------------------------------------------
    @property
    def T_world_camera(self) -> NDArray[np.float64]:
        """(4, 4) pose of the OpenCV optical frame in the world, at the current state."""
        d, i = self.data, self.camera_id
        R = d.cam_xmat[i].reshape(3, 3) @ R_MJCAM_CV
        return make_T(R, d.cam_xpos[i])

    # --- rendering -----------------------------------------------------------------------
    def render_rgb(self) -> NDArray[np.uint8]:
        """(H, W, 3) uint8 colour image at the current state."""
        r = self._renderer
        r.update_scene(self.data, camera=self.camera_id)
        return r.render().copy()

    def render_depth(self) -> NDArray[np.float32]:
        """(H, W) float32 exact depth (m) along the optical axis, 0 where nothing is hit."""
        r = self._renderer
        r.enable_depth_rendering()
        try:
            r.update_scene(self.data, camera=self.camera_id)
            z = r.render().astype(np.float32)
        finally:
            r.disable_depth_rendering()
        far = 0.99 * self.model.vis.map.zfar * self.model.stat.extent
        z[(z >= far) | ~np.isfinite(z)] = 0.0
        return z

    def capture(self) -> RGBDFrame:
        """An RGB-D frame at the current state (``stamp`` = simulation time)."""
        rgb = self.render_rgb()
        depth = self.render_depth()
        if self.noise is not None:
            depth = apply_depth_noise(depth, rgb, self.intrinsics, self.noise, self._rng)
        return RGBDFrame(rgb, depth, self.intrinsics, self.T_world_camera, float(self.data.time))

    def segmentation(self) -> NDArray[np.int32]:
        """Ground-truth (H, W) int32 object index per pixel (-1 = table, robot, background).

        With ``geom_object`` (from the scene) the index is the scene's object index; otherwise
        it is the body id of the geom seen. For scoring only: perception must not use it.
        """
        r = self._renderer
        r.enable_segmentation_rendering()
        try:
            r.update_scene(self.data, camera=self.camera_id)
            seg = r.render()
        finally:
            r.disable_segmentation_rendering()
        ids, types = seg[..., 0], seg[..., 1]
        is_geom = (types == int(mujoco.mjtObj.mjOBJ_GEOM)) & (ids >= 0)
        out = np.full(ids.shape, -1, dtype=np.int32)
        g = ids[is_geom]
        if self._geom_object is not None:
            out[is_geom] = self._geom_object[g]
        else:
            out[is_geom] = self.model.geom_bodyid[g]
        return out

    def _release(self) -> None:
        self._renderer.close()

    def __enter__(self) -> SimCamera:
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()


class WristCamera(SimCamera):
    """The wrist D435i (``wrist_camera`` on link6): 640 x 480, ``D435I_640x480`` intrinsics."""

    default_noise = D435I_NOISE

    def __init__(self, model: mujoco.MjModel, data: mujoco.MjData,
                 noise: bool | DepthNoiseConfig = True, seed: int = 0,
                 geom_object: NDArray[np.int64] | None = None,
                 intrinsics: CameraIntrinsics = D435I_640x480,
                 camera: str = "wrist_camera") -> None:
        super().__init__(model, data, camera, intrinsics, noise, seed, geom_object)


class UserCamera(SimCamera):
    """The fixed ZED-like user camera (``user_camera``), square pixels, principal point at
    the image centre, the model camera's vertical field of view."""

    default_noise = ZED2_NOISE

    def __init__(self, model: mujoco.MjModel, data: mujoco.MjData, width: int = 640,
                 height: int = 360, noise: bool | DepthNoiseConfig = True, seed: int = 1,
                 geom_object: NDArray[np.int64] | None = None,
                 camera: str = "user_camera") -> None:
        cid = mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_CAMERA, camera)
        if cid < 0:
            raise InvalidInputError(f"the model has no camera named {camera!r}")
        K = CameraIntrinsics.from_fovy(width, height, float(model.cam_fovy[cid]))
        super().__init__(model, data, camera, K, noise, seed, geom_object)


def _set_camera_intrinsics(model: mujoco.MjModel, cid: int, K: CameraIntrinsics) -> None:
    """Make the model camera project exactly with ``K`` (OpenCV: pixel centres at integers).

    MuJoCo's sensor model: sensor size and focal length in the same (here: pixel) units,
    principal point as an offset from the sensor centre, in continuous image coordinates
    (pixel centres at +0.5).
    """
    model.cam_resolution[cid] = (K.width, K.height)
    model.cam_sensorsize[cid] = (K.width, K.height)
    # MuJoCo's principal offset moves the image centre the other way (checked by rendering
    # markers at known points: tests/test_scenes_cameras.py).
    model.cam_intrinsic[cid] = (K.fx, K.fy, 0.5 * K.width - 0.5 - K.cx,
                                0.5 * K.height - 0.5 - K.cy)
    model.cam_fovy[cid] = K.fovy_deg


class RenderThread:
    """The one thread that owns every offscreen GL context of the app."""

    def __init__(self) -> None:
        self._ex = ThreadPoolExecutor(max_workers=1, thread_name_prefix="webteleop-render")
        self._closed = False

    def call(self, fn: Callable[..., T], *args: Any) -> T:
        """Run ``fn(*args)`` on the render thread and return its result."""
        return self._ex.submit(fn, *args).result()

    def close(self) -> None:
        if not self._closed:
            self._closed = True
            self._ex.shutdown(wait=True)


class SnapshotCamera(RenderedCamera):
    """A twin camera that other threads may capture from while physics runs.

    An EGL context may be current in one thread only, so the camera is created, used and closed
    on one render thread; a software render takes a few hundred milliseconds, so it must not
    hold the physics lock: each capture copies the live ``MjData`` into a private snapshot under
    the twin's lock (about a millisecond) and renders the snapshot with physics running on.
    The app's cameras and the robot server's twin cameras are these.

    Args:
        factory: ``factory(model, snapshot_data) -> camera`` (e.g. ``lambda m, d:
            WristCamera(m, d)``), called on the render thread.
        model, live: the twin's model and live data.
        lock: the twin's physics lock (held only while copying the state).
        render: the render thread (shared by several cameras; their owner closes it); None =
            the camera starts its own and closes it with itself.
    """

    def __init__(self, factory: Callable[[mujoco.MjModel, mujoco.MjData], Any],
                 model: mujoco.MjModel, live: mujoco.MjData, lock: Any,
                 render: RenderThread | None = None) -> None:
        self._own_render = render is None
        render = RenderThread() if render is None else render
        self._render = render
        self.model, self.live = model, live
        self._lock = lock if lock is not None else threading.RLock()
        self.snapshot = mujoco.MjData(model)
        self.camera = render.call(factory, model, self.snapshot)

    def _capture(self) -> RGBDFrame:
        with self._lock:
            mujoco.mj_copyData(self.snapshot, self.model, self.live)
        return self.camera.capture()

    def capture(self) -> RGBDFrame:
        """An RGB-D frame of the scene as it is now."""
        return self._render.call(self._capture)

    def _release(self) -> None:
        # on the render thread, which owns the camera's GL context
        self._render.call(self.camera.close)
        if self._own_render:
            self._render.close()
