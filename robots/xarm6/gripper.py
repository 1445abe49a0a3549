"""The xArm Gripper's collision geometry in the TCP frame, read from the robot's MJCF.

The one description of the gripper's shape: the table clearance of the planners
(:mod:`grasping.planning.clearance`) and the candidate check
(:mod:`grasping.perception.quality`) both use it. Where the pads, fingers, knuckles and palm are
for a given opening is read from ``robots/xarm6/xarm6.xml``: the collision capsules and boxes of
the gripper's bodies, the palm's collision mesh (its bounding box, from the STL in
pybullet_data) and the wrist camera's housing, with the linkage posed by the drive angle (all
six gripper joints follow the drive joint one to one, as the MJCF's equality constraints say).
Each part becomes an axis-aligned box in the TCP frame (z = approach, x = closing axis),
tabulated over the drive angle and interpolated by opening width. The pad dimensions that
configs use as numbers (:data:`robots.xarm6.constants.PAD_LENGTH` and its neighbours) are
tested against it.

The XML is parsed with the standard library (no MuJoCo compile, which loads every arm mesh):
the first call costs a few milliseconds and the result is cached.
"""

from __future__ import annotations

import xml.etree.ElementTree as ET
from dataclasses import dataclass
from functools import lru_cache
from pathlib import Path

import numpy as np
from numpy.typing import NDArray

from robots.xarm6 import constants as C
from teleograsp.core.errors import InvalidInputError
from teleograsp.core.transforms import inv_T, make_T, rot_x

MJCF_PATH = Path(C.HERE) / "xarm6.xml"
GRIPPER_ROOT = "xarm_gripper_base_link"
PAD_GEOMS = ("left_pad", "right_pad")
# For each of a box's 8 corners, which of ``[lo, hi]`` gives its x, y and z.
_CORNER_PICK = np.array([[i, j, k] for i in (0, 1) for j in (0, 1) for k in (0, 1)])


@dataclass(frozen=True)
class GripperGeometry:
    """The gripper's parts as boxes in the TCP frame, tabulated over the opening.

    Attributes:
        widths: (Q,) the gap between the pads' inner faces (m) at each tabulated drive angle,
            decreasing (open first).
        boxes: (Q, B, 2, 3) per drive angle, each part's ``[lo, hi]`` corners (TCP frame, m).
        names: (B,) the parts (``left_pad``, ``right_pad``, then the others).
        pad_size: (3,) the full size of one pad in the TCP frame (x = thickness along the
            closing axis, y = width across it, z = length along the approach).
        pad_friction: the pads' sliding friction coefficient (their geoms have the highest
            priority, so theirs is the contact's).
    """

    widths: NDArray[np.float64]
    boxes: NDArray[np.float64]
    names: tuple[str, ...]
    pad_size: NDArray[np.float64]
    pad_friction: float

    @property
    def max_width(self) -> float:
        """The widest gap between the pads (fully open)."""
        return float(self.widths[0])

    @property
    def reach_beyond_tcp(self) -> float:
        """How far (m) past the TCP along the approach the gripper reaches at any opening (the
        pads swing through it on their arc: 3 mm at 20 mm, 2.5 mm closed)."""
        return float(self.boxes[:, :, 1, 2].max())

    def corners_at(self, width: float) -> NDArray[np.float64]:
        """(8 B, 3) the corners of every part's box with the pads ``width`` apart (TCP frame)."""
        return self.boxes_at(width)[:, _CORNER_PICK, np.arange(3)].reshape(-1, 3)

    def corners_at_each(self, widths: NDArray[np.float64]) -> NDArray[np.float64]:
        """(C, 8 B, 3) :meth:`corners_at` for each opening of ``widths`` (C,), all at once (the
        same interpolation between the tabulated drive angles)."""
        w = np.clip(np.asarray(widths, np.float64).reshape(-1), self.widths[-1], self.widths[0])
        i = np.clip(np.searchsorted(-self.widths, -w), 1, self.widths.size - 1)
        w0, w1 = self.widths[i - 1], self.widths[i]
        same = w0 == w1
        t = np.where(same, 0.0, (w0 - w) / np.where(same, 1.0, w0 - w1))
        boxes = ((1.0 - t)[:, None, None, None] * self.boxes[i - 1]
                 + t[:, None, None, None] * self.boxes[i])  # (C, B, 2, 3)
        return boxes[:, :, _CORNER_PICK, np.arange(3)].reshape(w.size, -1, 3)

    def boxes_at(self, width: float) -> NDArray[np.float64]:
        """(B, 2, 3) the parts' boxes with the pads ``width`` apart (clipped to the stroke)."""
        w = float(np.clip(width, self.widths[-1], self.widths[0]))
        i = int(np.clip(np.searchsorted(-self.widths, -w), 1, self.widths.size - 1))
        w0, w1 = self.widths[i - 1], self.widths[i]
        t = 0.0 if w0 == w1 else (w0 - w) / (w0 - w1)
        return (1.0 - t) * self.boxes[i - 1] + t * self.boxes[i]


def _vec(s: str | None, n: int = 3) -> NDArray[np.float64]:
    if s is None:
        return np.zeros(n)
    v = np.array([float(x) for x in s.split()])
    if v.size != n:
        raise InvalidInputError(f"{MJCF_PATH}: expected {n} numbers, got {s!r}")
    return v


def _stl_bounds(path: Path) -> NDArray[np.float64]:
    """(2, 3) bounds of a binary STL (the palm's collision mesh)."""
    data = path.read_bytes()
    n = int(np.frombuffer(data, np.uint32, 1, 80)[0])
    if len(data) < 84 + 50 * n:
        raise InvalidInputError(f"{path}: not a binary STL")
    tri = np.frombuffer(data, np.dtype([("n", "<f4", 3), ("v", "<f4", (3, 3)),
                                        ("a", "<u2")]), n, 84)
    v = tri["v"].reshape(-1, 3).astype(np.float64)
    return np.stack([v.min(axis=0), v.max(axis=0)])


def _geom_corners(g: ET.Element, meshes: dict[str, Path],
                  defaults: dict[str, dict[str, str]]) -> NDArray[np.float64] | None:
    """(K, 3) points whose bounding box encloses a collision geom, in its body's frame."""
    kind = g.get("type") or defaults.get(g.get("class", ""), {}).get("type") or (
        "mesh" if g.get("mesh") else "sphere")
    pos = _vec(g.get("pos"))
    if kind == "box":
        half = _vec(g.get("size"))
        sgn = np.array([[x, y, z] for x in (-1, 1) for y in (-1, 1) for z in (-1, 1)], float)
        return pos + sgn * half
    if kind == "capsule" and g.get("fromto"):
        ft = _vec(g.get("fromto"), 6)
        r = float(g.get("size", "0").split()[0])
        ends = ft.reshape(2, 3)
        sgn = np.array([[x, y, z] for x in (-1, 1) for y in (-1, 1) for z in (-1, 1)], float)
        return (ends[:, None, :] + r * sgn[None]).reshape(-1, 3)
    if kind == "mesh":
        b = _stl_bounds(meshes[g.get("mesh", "")])
        return np.array([[b[i, 0], b[j, 1], b[k, 2]] for i in (0, 1) for j in (0, 1)
                         for k in (0, 1)]) + pos
    return None


@lru_cache(maxsize=1)
def gripper_geometry(num_angles: int = 24) -> GripperGeometry:
    """The xArm Gripper's parts from ``robots/xarm6/xarm6.xml`` (cached).

    Raises:
        InvalidInputError: the MJCF lacks the gripper's bodies or pads.
    """
    root = ET.parse(MJCF_PATH).getroot()
    meshes = {m.get("name", ""): C.xarm_mesh_dir() / m.get("file", "")
              for m in root.iter("mesh")}
    defaults = {d.get("class", ""): dict(d.find("geom").attrib)  # type: ignore[union-attr]
                for d in root.iter("default") if d.find("geom") is not None}
    base = next((b for b in root.iter("body") if b.get("name") == GRIPPER_ROOT), None)
    link6 = next((b for b in root.iter("body") if b.get("name") == "link6"), None)
    if base is None or link6 is None:
        raise InvalidInputError(f"{MJCF_PATH}: no body {GRIPPER_ROOT!r} under 'link6'")
    T_tcp_link6 = inv_T(C.T_LINK6_TCP)

    def collision(g: ET.Element) -> bool:
        return g.get("class") in ("collision", "pad")

    q_open, q_closed = C.GRIPPER_DRIVE_OPEN, C.GRIPPER_DRIVE_CLOSED
    angles = np.linspace(q_open, q_closed, num_angles)
    all_boxes, widths = [], []
    names: list[str] = []
    for q in angles:
        parts: dict[str, NDArray[np.float64]] = {}

        def walk(body: ET.Element, T_link6_body: NDArray, q: float = q,
                 parts: dict[str, NDArray[np.float64]] = parts) -> None:
            for g in body.findall("geom"):
                if not collision(g):
                    continue
                pts = _geom_corners(g, meshes, defaults)
                if pts is None:
                    continue
                p = pts @ T_link6_body[:3, :3].T + T_link6_body[:3, 3]
                p = p @ T_tcp_link6[:3, :3].T + T_tcp_link6[:3, 3]
                name = g.get("name") or f"{body.get('name')}_{len(parts)}"
                parts[name] = np.stack([p.min(axis=0), p.max(axis=0)])
            for child in body.findall("body"):
                T = make_T(np.eye(3), _vec(child.get("pos")))
                j = child.find("joint")
                if j is not None:
                    ax = _vec(j.get("axis", "0 0 1"))
                    if abs(abs(ax[0]) - 1.0) > 1e-9:
                        raise InvalidInputError(f"{MJCF_PATH}: gripper joint "
                                                f"{j.get('name')!r} is not about x")
                    T = T @ make_T(rot_x(float(np.sign(ax[0])) * q), np.zeros(3))
                walk(child, T_link6_body @ T)

        # The camera housing on link6 (a collision box) and everything from the gripper base.
        for g in link6.findall("geom"):
            if collision(g) and g.get("type") == "box":  # the camera housing
                pts = _geom_corners(g, meshes, defaults)
                assert pts is not None
                p = pts @ T_tcp_link6[:3, :3].T + T_tcp_link6[:3, 3]
                parts["camera_housing"] = np.stack([p.min(axis=0), p.max(axis=0)])
        walk(base, make_T(np.eye(3), _vec(base.get("pos"))))
        if not all(n in parts for n in PAD_GEOMS):
            raise InvalidInputError(f"{MJCF_PATH}: gripper pads {PAD_GEOMS} not found")
        order = [*PAD_GEOMS, *sorted(n for n in parts if n not in PAD_GEOMS)]
        if not names:
            names = order
        all_boxes.append(np.stack([parts[n] for n in names]))
        left, right = parts["left_pad"], parts["right_pad"]
        # The pad nearer +x and the one nearer -x: the gap between their inner faces.
        lo_pad, hi_pad = (right, left) if right[0, 0] < left[0, 0] else (left, right)
        widths.append(float(hi_pad[0, 0] - lo_pad[1, 0]))
    boxes = np.asarray(all_boxes)
    pad = boxes[0, 0]
    friction = defaults.get("pad", {}).get("friction", "1.0").split()[0]
    return GripperGeometry(np.asarray(widths), boxes, tuple(names), pad[1] - pad[0],
                           float(friction))
