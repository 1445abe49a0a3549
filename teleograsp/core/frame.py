"""RGB-D frames and pinhole intrinsics: the value types every camera produces."""

from __future__ import annotations

import time
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np
from numpy.typing import NDArray

from teleograsp.core.errors import InvalidInputError
from teleograsp.core.transforms import check_transform


def pixel_indices(mask: NDArray[np.bool_]) -> tuple[NDArray[np.intp], NDArray[np.intp]]:
    """Rows and columns (N,) of the true pixels of an (H, W) mask, in row-major order: the
    same as ``np.nonzero(mask)``, from the flat indices (numpy's 2-D nonzero is several times
    slower)."""
    m = np.asarray(mask)
    if m.ndim != 2:
        raise InvalidInputError(f"pixel_indices needs an (H, W) mask, got shape {m.shape}")
    rows, cols = np.divmod(np.flatnonzero(m), m.shape[1])
    return rows, cols

@dataclass(frozen=True)
class CameraIntrinsics:
    """Pinhole intrinsics in pixels (OpenCV convention, no distortion)."""

    width: int
    height: int
    fx: float
    fy: float
    cx: float
    cy: float

    def __post_init__(self) -> None:
        vals = (self.fx, self.fy, self.cx, self.cy)
        if not all(np.isfinite(v) for v in vals):
            raise InvalidInputError(f"intrinsics must be finite, got fx,fy,cx,cy={vals}")
        if self.fx <= 0 or self.fy <= 0:
            raise InvalidInputError(
                f"focal lengths must be positive, got fx={self.fx} fy={self.fy}")
        if self.width <= 0 or self.height <= 0:
            raise InvalidInputError(f"image size must be positive, got {self.width}x{self.height}")

    @property
    def K(self) -> NDArray[np.float64]:
        """The 3x3 camera matrix."""
        return np.array([[self.fx, 0, self.cx], [0, self.fy, self.cy], [0, 0, 1.0]])

    @classmethod
    def from_K(cls, K: NDArray, width: int, height: int) -> CameraIntrinsics:
        K = np.asarray(K, dtype=np.float64)
        if K.shape != (3, 3):
            raise InvalidInputError(f"K must be 3x3, got {K.shape}")
        return cls(int(width), int(height), float(K[0, 0]), float(K[1, 1]), float(K[0, 2]),
                   float(K[1, 2]))

    @classmethod
    def from_fovy(cls, width: int, height: int, fovy_deg: float) -> CameraIntrinsics:
        """Square pixels, principal point at the image centre, vertical field of view in degrees."""
        f = 0.5 * height / np.tan(np.deg2rad(fovy_deg) / 2.0)
        return cls(width, height, f, f, (width - 1) / 2.0, (height - 1) / 2.0)

    def project(self, points_camera: NDArray, z_min: float | None = None
                ) -> NDArray[np.float64]:
        """Camera-frame points (..., 3) -> pixels (..., 2) as (u = column, v = row).

        Args:
            points_camera: (..., 3) points in the OpenCV optical frame (z forward, m).
            z_min: depths below this are taken as ``z_min`` (keeps points behind the camera
                finite); None: the depths as given (the caller keeps z > 0).
        """
        p = np.asarray(points_camera, dtype=np.float64)
        z = p[..., 2] if z_min is None else np.maximum(p[..., 2], z_min)
        return np.stack([self.fx * p[..., 0] / z + self.cx, self.fy * p[..., 1] / z + self.cy],
                        axis=-1)

    def deproject(self, u: NDArray, v: NDArray, z: NDArray) -> NDArray[np.float64]:
        """Pixels (u = column, v = row) at depths z (m, along the optical axis) -> points
        (..., 3) in the camera frame; the inverse of :meth:`project`."""
        u = np.asarray(u, dtype=np.float64)
        v = np.asarray(v, dtype=np.float64)
        z = np.asarray(z, dtype=np.float64)
        return np.stack([(u - self.cx) * z / self.fx, (v - self.cy) * z / self.fy, z], axis=-1)

    def rays(self, u: NDArray, v: NDArray) -> NDArray[np.float64]:
        """Rays (..., 3) through pixels (u, v): ``((u - cx) / fx, (v - cy) / fy, 1)``, camera
        frame, not normalised (z = 1: a point at depth z is ``z * ray``)."""
        u = np.asarray(u, dtype=np.float64)
        v = np.asarray(v, dtype=np.float64)
        x = (u - self.cx) / self.fx
        return np.stack([x, (v - self.cy) / self.fy, np.ones_like(x)], axis=-1)

    def scaled(self, factor: float, width: int | None = None, height: int | None = None
               ) -> CameraIntrinsics:
        """The intrinsics of this image resampled by ``factor`` (0.5 = half the pixels along
        each axis), pixel centres kept: ``u' + 0.5 = factor * (u + 0.5)``, so a block of
        ``1 / factor`` pixels maps onto the new pixel that covers it.

        Args:
            factor: new size / old size (> 0).
            width, height: the new image size (default ``round(factor * size)``).
        """
        if not (np.isfinite(factor) and factor > 0):
            raise InvalidInputError(f"scale factor must be positive, got {factor}")
        w = int(round(self.width * factor)) if width is None else int(width)
        h = int(round(self.height * factor)) if height is None else int(height)
        return CameraIntrinsics(w, h, self.fx * factor, self.fy * factor,
                                (self.cx + 0.5) * factor - 0.5, (self.cy + 0.5) * factor - 0.5)

    @property
    def fovy_deg(self) -> float:
        return float(np.rad2deg(2.0 * np.arctan(0.5 * self.height / self.fy)))

    def to_dict(self) -> dict[str, float]:
        return {"width": self.width, "height": self.height, "fx": self.fx, "fy": self.fy,
                "cx": self.cx, "cy": self.cy}


# RealSense D435i colour stream at 640x480, as the design gives it.
D435I_640x480 = CameraIntrinsics(640, 480, 615.0, 615.0, 320.0, 240.0)


@dataclass(frozen=True)
class RGBDFrame:
    """One aligned colour + depth capture.

    Attributes:
        rgb: (H, W, 3) uint8.
        depth: (H, W) float32 metres along the optical axis; 0 = no return. NaN/inf/negative
            values given at construction are treated as missing and stored as 0.
        intrinsics: pinhole intrinsics matching (W, H).
        T_world_camera: (4, 4) pose of the OpenCV optical frame in the world (robot base) frame.
        stamp: capture time in seconds.
    """

    rgb: NDArray[np.uint8]
    depth: NDArray[np.float32]
    intrinsics: CameraIntrinsics
    T_world_camera: NDArray[np.float64]
    stamp: float = field(default_factory=time.time)

    def __post_init__(self) -> None:
        rgb = np.asarray(self.rgb)
        depth = np.asarray(self.depth)
        if rgb.ndim != 3 or rgb.shape[2] != 3:
            raise InvalidInputError(f"rgb must be (H, W, 3), got shape {rgb.shape}")
        if rgb.dtype != np.uint8:
            raise InvalidInputError(f"rgb must be uint8, got {rgb.dtype}")
        if depth.ndim != 2:
            raise InvalidInputError(f"depth must be (H, W), got shape {depth.shape}")
        if depth.shape != rgb.shape[:2]:
            raise InvalidInputError(
                f"depth {depth.shape} and rgb {rgb.shape[:2]} sizes differ (not aligned?)")
        if not np.issubdtype(depth.dtype, np.floating):
            raise InvalidInputError(
                f"depth must be float metres, got {depth.dtype} (convert raw units first)")
        h, w = depth.shape
        if (self.intrinsics.width, self.intrinsics.height) != (w, h):
            raise InvalidInputError(
                f"intrinsics are for {self.intrinsics.width}x{self.intrinsics.height} but the "
                f"image is {w}x{h}")
        d = depth.astype(np.float32, copy=True)
        d[~np.isfinite(d) | (d < 0)] = 0.0
        T = check_transform(self.T_world_camera, "T_world_camera")
        object.__setattr__(self, "rgb", np.ascontiguousarray(rgb))
        object.__setattr__(self, "depth", d)
        object.__setattr__(self, "T_world_camera", T)

    @property
    def shape(self) -> tuple[int, int]:
        return self.depth.shape[0], self.depth.shape[1]

    @property
    def valid(self) -> NDArray[np.bool_]:
        """(H, W) mask of pixels with a depth return."""
        return self.depth > 0

    def deproject(self, u: NDArray, v: NDArray, z: NDArray) -> NDArray[np.float64]:
        """Pixels (u = column, v = row) at depths z (m) -> points (N, 3) in the camera frame."""
        return self.intrinsics.deproject(u, v, z)

    def points_camera(self, mask: NDArray[np.bool_] | None = None) -> NDArray[np.float64]:
        """Valid pixels (optionally within ``mask``) as points (N, 3) in the camera frame."""
        sel = self.valid if mask is None else (self.valid & mask)
        v, u = pixel_indices(sel)
        return self.deproject(u, v, self.depth[v, u])

    def points_world(self, mask: NDArray[np.bool_] | None = None) -> NDArray[np.float64]:
        """Valid pixels (optionally within ``mask``) as points (N, 3) in the world frame."""
        p = self.points_camera(mask)
        T = self.T_world_camera
        return p @ T[:3, :3].T + T[:3, 3]

    # --- persistence -------------------------------------------------------------------
    def save_npz(self, path: str | Path) -> None:
        """Save as one ``.npz`` (rgb, depth, K, size, T_world_camera, stamp)."""
        k = self.intrinsics
        np.savez_compressed(
            path, rgb=self.rgb, depth=self.depth, K=k.K, size=np.array([k.width, k.height]),
            T_world_camera=self.T_world_camera, stamp=np.array(self.stamp))

    @classmethod
    def load_npz(cls, path: str | Path) -> RGBDFrame:
        """Load a frame saved by :meth:`save_npz`.

        Raises:
            InvalidInputError: the file is missing a field or its contents are invalid.
        """
        try:
            with np.load(path, allow_pickle=False) as z:
                if not hasattr(z, "files"):
                    raise InvalidInputError(f"{path}: a single array, not an RGB-D frame .npz")
                missing = {"rgb", "depth", "K", "T_world_camera"} - set(z.files)
                if missing:
                    raise InvalidInputError(f"{path}: missing fields {sorted(missing)}")
                rgb, depth = z["rgb"], z["depth"]
                size = z["size"] if "size" in z.files else np.array(depth.shape[::-1])
                size = np.asarray(size)
                if size.shape != (2,) or not np.issubdtype(size.dtype, np.number) \
                        or not np.all(np.isfinite(size)) or not np.all((size > 0) & (size < 1e5)):
                    raise InvalidInputError(f"{path}: field 'size' must be (width, height), two "
                                            f"positive numbers; got shape {size.shape}")
                K = CameraIntrinsics.from_K(z["K"], int(size[0]), int(size[1]))
                stamp = 0.0
                if "stamp" in z.files:
                    st = np.asarray(z["stamp"])
                    if st.size != 1 or not np.issubdtype(st.dtype, np.number):
                        raise InvalidInputError(f"{path}: field 'stamp' must be one number")
                    stamp = float(st.reshape(-1)[0])
                return cls(rgb, depth, K, z["T_world_camera"], stamp)
        except InvalidInputError as e:
            if str(path) in str(e):
                raise
            raise InvalidInputError(f"{path}: {e}") from None
        except Exception as e:  # noqa: BLE001 - zip, zlib and the npy header parser
            # (literal_eval) fail in many ways on hostile bytes; all are "not a frame"
            what = "an empty file" if isinstance(e, EOFError) else f"{type(e).__name__}: {e}"
            raise InvalidInputError(f"{path}: not a readable RGB-D frame ({what})") from None
