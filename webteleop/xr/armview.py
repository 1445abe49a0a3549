"""The xArm6 as the WebXR page draws it: the visual meshes of the MuJoCo model (the pybullet_data
STL files, as MuJoCo compiled them) sent once as one binary blob, then only the world poses of
those meshes for a joint configuration (exact forward kinematics of the same model).

Mesh blob layout (little-endian), ``MESH_MAGIC`` then ``uint32 G`` then per mesh
``uint32 V, uint32 F, float32[V*3] vertices (geom frame, m), uint32[F*3] faces``.
"""

from __future__ import annotations

import struct
import threading

import mujoco
import numpy as np
from numpy.typing import NDArray

from robots.xarm6 import constants as C
from teleograsp.core.errors import InvalidInputError

MESH_MAGIC = b"XRM1"
VISUAL_GROUP = 2
GRIPPER_JOINTS = ("drive_joint", "left_finger_joint", "left_inner_knuckle_joint",
                  "right_outer_knuckle_joint", "right_finger_joint", "right_inner_knuckle_joint")


def cluster_decimate(verts: NDArray[np.float32], faces: NDArray[np.int32], cell: float
                     ) -> tuple[NDArray[np.float32], NDArray[np.uint32]]:
    """Vertex-clustering decimation: vertices in one ``cell`` (m) grid cell merge into their
    mean; faces that collapse are dropped. ``verts`` (V, 3), ``faces`` (F, 3) -> smaller pair."""
    if cell <= 0:
        return verts.astype(np.float32), faces.astype(np.uint32)
    keys = np.floor(verts / cell).astype(np.int64)
    _, inverse, counts = np.unique(keys, axis=0, return_inverse=True, return_counts=True)
    inverse = inverse.reshape(-1)
    merged = np.zeros((len(counts), 3))
    np.add.at(merged, inverse, verts)
    merged /= counts[:, None]
    f = inverse[faces]
    keep = (f[:, 0] != f[:, 1]) & (f[:, 1] != f[:, 2]) & (f[:, 0] != f[:, 2])
    f = np.unique(np.sort(f[keep], axis=1), axis=0, return_index=True)[1]
    return merged.astype(np.float32), inverse[faces][keep][np.sort(f)].astype(np.uint32)


class ArmGeometry:
    """Visual meshes and forward kinematics of the bare arm model (thread-safe).

    Args:
        cell: decimation grid (m) for the meshes sent to the page (0 = the full meshes; a
            headset renders two arms of the full 100k triangles each, software GL does not).

    Attributes:
        names: (G,) the mesh names, in blob order.
    """

    def __init__(self, cell: float = 0.004) -> None:
        self.cell = float(cell)
        from robots.xarm6.model import arm_qpos_indices, load_scene_model

        self.model = m = load_scene_model()
        self.data = mujoco.MjData(m)
        self._lock = threading.Lock()
        self._geoms = [g for g in range(m.ngeom)
                       if m.geom_type[g] == mujoco.mjtGeom.mjGEOM_MESH
                       and m.geom_group[g] == VISUAL_GROUP]
        self.names = [m.mesh(int(m.geom_dataid[g])).name for g in self._geoms]
        self._arm_qpos = arm_qpos_indices(m)
        self._grip_qpos = np.array([m.jnt_qposadr[m.joint(n).id] for n in GRIPPER_JOINTS])
        self._blob: bytes | None = None

    def mesh_blob(self) -> bytes:
        """All visual meshes, geom frame, in the layout of the module docstring."""
        if self._blob is not None:
            return self._blob
        m = self.model
        parts = [MESH_MAGIC, struct.pack("<I", len(self._geoms))]
        for g in self._geoms:
            mid = int(m.geom_dataid[g])
            v0, nv = int(m.mesh_vertadr[mid]), int(m.mesh_vertnum[mid])
            f0, nf = int(m.mesh_faceadr[mid]), int(m.mesh_facenum[mid])
            v, f = cluster_decimate(m.mesh_vert[v0:v0 + nv], m.mesh_face[f0:f0 + nf], self.cell)
            verts = np.ascontiguousarray(v, dtype="<f4")
            faces = np.ascontiguousarray(f, dtype="<u4")
            parts += [struct.pack("<II", len(verts), len(faces)), verts.tobytes(),
                      faces.tobytes()]
        self._blob = b"".join(parts)
        return self._blob

    def poses(self, q: NDArray[np.float64], gripper_closed: bool) -> NDArray[np.float64]:
        """World poses (G, 7) ``[x, y, z, qw, qx, qy, qz]`` of the visual meshes at arm joints
        ``q`` (6,) rad with the gripper open or closed.

        Raises:
            InvalidInputError: ``q`` is not 6 finite numbers.
        """
        q = np.asarray(q, dtype=np.float64).reshape(-1)
        if q.shape != (6,) or not np.all(np.isfinite(q)):
            raise InvalidInputError(f"arm joints must be 6 finite numbers, got {q.tolist()}")
        drive = C.GRIPPER_DRIVE_CLOSED if gripper_closed else C.GRIPPER_DRIVE_OPEN
        return self._poses(q, float(drive))

    def poses_at_drive(self, q: NDArray[np.float64], drive: float) -> NDArray[np.float64]:
        """Like :meth:`poses` with the gripper drive angle ``drive`` (rad) itself."""
        q = np.asarray(q, dtype=np.float64).reshape(-1)
        if q.shape != (6,) or not np.all(np.isfinite(q)) or not np.isfinite(drive):
            raise InvalidInputError(f"arm joints must be 6 finite numbers, got {q.tolist()}")
        return self._poses(q, float(np.clip(drive, C.GRIPPER_DRIVE_OPEN,
                                            C.GRIPPER_DRIVE_CLOSED)))

    def _poses(self, q: NDArray[np.float64], drive: float) -> NDArray[np.float64]:
        m = self.model
        with self._lock:
            d = self.data
            d.qpos[self._arm_qpos] = q
            d.qpos[self._grip_qpos] = drive  # the couplings are 1:1 (the model's equalities)
            mujoco.mj_kinematics(m, d)
            out = np.empty((len(self._geoms), 7))
            for i, g in enumerate(self._geoms):
                out[i, :3] = d.geom_xpos[g]
                mujoco.mju_mat2Quat(out[i, 3:], d.geom_xmat[g])
        return out
