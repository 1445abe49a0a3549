"""Procedural shapes composed of MuJoCo primitives (fast, stable contacts) and small convex meshes.

Every function returns a list of :class:`~scenes.objects.parts.Part` in the object's body frame
with the object's base on z = 0 in its upright pose. Lengths are metres.
"""

from __future__ import annotations

import numpy as np
import trimesh

from scenes.objects.parts import (
    RGBA,
    Part,
    box,
    capsule,
    cylinder,
    ellipsoid,
    mesh,
    quat_axis_angle,
    quat_mul,
    sphere,
)

_X = (1.0, 0.0, 0.0)
_Y = (0.0, 1.0, 0.0)
_Z = (0.0, 0.0, 1.0)
METAL: RGBA = (0.62, 0.64, 0.68, 1.0)


def ring(r_bottom: float, r_top: float, z_bottom: float, z_top: float, thickness: float,
         n: int, rgba: RGBA | None = None) -> list[Part]:
    """A ring wall of ``n`` boxes from radius ``r_bottom`` at ``z_bottom`` to ``r_top`` at
    ``z_top`` (a cone frustum wall: bowl, plate rim, cup; vertical when the radii match)."""
    dr, dz = r_top - r_bottom, z_top - z_bottom
    tilt = float(np.arctan2(dr, dz))
    half_len = 0.5 * float(np.hypot(dr, dz))
    r_mid = 0.5 * (r_bottom + r_top)
    half_w = np.pi * max(r_bottom, r_top) / n * 1.1
    parts = []
    for i in range(n):
        th = 2.0 * np.pi * i / n
        q = quat_mul(quat_axis_angle(_Z, th), quat_axis_angle(_Y, tilt))
        pos = (r_mid * np.cos(th), r_mid * np.sin(th), 0.5 * (z_bottom + z_top))
        parts.append(box((0.5 * thickness, half_w, half_len), pos, q, rgba))
    return parts


def plate(diameter: float, height: float, rim_width: float) -> list[Part]:
    """A flat plate: a thin disc base and a low rim ring tilted outwards."""
    r = 0.5 * diameter
    base_t = 0.004
    parts = [cylinder(r - rim_width, 0.5 * base_t, (0, 0, 0.5 * base_t))]
    parts += ring(r - rim_width, r, 0.0, height, 0.004, 20)
    return parts


def bowl(diameter: float, height: float, base_frac: float = 0.45) -> list[Part]:
    """A bowl: a disc base and a ring of boxes tilted outwards up to the rim."""
    r = 0.5 * diameter
    rb = base_frac * r
    parts = [cylinder(rb, 0.003, (0, 0, 0.003))]
    parts += ring(rb, r, 0.0, height, 0.005, 18)
    return parts


def cup(d_bottom: float, d_top: float, height: float, handle: bool) -> list[Part]:
    """A cup or mug: base, ring wall and (optionally) a handle of three boxes on +x."""
    parts = [cylinder(0.5 * d_bottom, 0.003, (0, 0, 0.003))]
    parts += ring(0.5 * d_bottom, 0.5 * d_top, 0.0, height, 0.005, 16)
    if handle:
        r = 0.5 * max(d_bottom, d_top)
        hz = 0.5 * height
        hh = 0.3 * height
        parts.append(box((0.012, 0.006, 0.004), (r + 0.012, 0, hz + hh)))
        parts.append(box((0.012, 0.006, 0.004), (r + 0.012, 0, hz - hh)))
        parts.append(box((0.004, 0.006, hh + 0.004), (r + 0.022, 0, hz)))
    return parts


def screw(length: float, shaft_radius: float, head_radius: float, head_height: float) -> list[Part]:
    """A screw standing on its head (lay it down with a rest orientation)."""
    shaft = length - head_height
    return [cylinder(head_radius, 0.5 * head_height, (0, 0, 0.5 * head_height), rgba=METAL),
            cylinder(shaft_radius, 0.5 * shaft, (0, 0, head_height + 0.5 * shaft), rgba=METAL)]


def screwdriver(length: float, handle_radius: float, handle_frac: float,
                shaft_radius: float, handle_rgba: RGBA) -> list[Part]:
    """A screwdriver along z: a coloured handle and a metal shaft with a flat tip."""
    hl = handle_frac * length
    sl = length - hl
    return [cylinder(handle_radius, 0.5 * hl, (0, 0, 0.5 * hl), rgba=handle_rgba),
            cylinder(shaft_radius, 0.5 * (sl - 0.004), (0, 0, hl + 0.5 * (sl - 0.004)),
                     rgba=METAL),
            box((1.6 * shaft_radius, 0.4 * shaft_radius, 0.002), (0, 0, length - 0.002),
                rgba=METAL)]


def hex_nut(across_flats: float, thickness: float, hole: float) -> list[Part]:
    """A hex nut: six boxes around a hole."""
    parts = []
    apothem = 0.5 * across_flats
    side = across_flats / np.sqrt(3.0)
    wall = apothem - 0.5 * hole
    for i in range(6):
        th = np.pi / 3.0 * i
        r = apothem - 0.5 * wall
        parts.append(box((0.5 * wall, 0.5 * side, 0.5 * thickness),
                         (r * np.cos(th), r * np.sin(th), 0.5 * thickness),
                         quat_axis_angle(_Z, th), METAL))
    return parts


def bolt(length: float, shaft_radius: float, head_af: float, head_h: float) -> list[Part]:
    """A bolt standing on its (round, flanged) head: two cylinders."""
    shaft = length - head_h
    return [cylinder(0.5 * head_af, 0.5 * head_h, (0, 0, 0.5 * head_h), rgba=METAL),
            cylinder(shaft_radius, 0.5 * shaft, (0, 0, head_h + 0.5 * shaft), rgba=METAL)]


def wrench(length: float, width: float, thickness: float) -> list[Part]:
    """A flat open-end wrench lying on the table: handle and two jaw blocks at one end."""
    t = 0.5 * thickness
    return [box((0.5 * length, 0.35 * width, t), (0, 0, t), rgba=METAL),
            box((0.12 * width, 0.6 * width, t), (0.5 * length - 0.12 * width, 0, t), rgba=METAL),
            box((0.5 * width, 0.12 * width, t), (0.5 * length + 0.3 * width, 0.48 * width, t),
                rgba=METAL),
            box((0.5 * width, 0.12 * width, t), (0.5 * length + 0.3 * width, -0.48 * width, t),
                rgba=METAL)]


def hex_key(long_len: float, short_len: float, radius: float) -> list[Part]:
    """An L-shaped hex key lying flat: two capsules."""
    along_x, along_y = quat_axis_angle(_Y, np.pi / 2), quat_axis_angle(_X, np.pi / 2)
    return [capsule(radius, 0.5 * long_len, (0.5 * long_len, 0, radius), along_x),
            capsule(radius, 0.5 * short_len, (0, 0.5 * short_len, radius), along_y)]


def battery(length: float, radius: float) -> list[Part]:
    """A cylindrical cell standing on its base, with a small terminal nub."""
    body = length - 0.0015
    return [cylinder(radius, 0.5 * body, (0, 0, 0.5 * body)),
            cylinder(0.35 * radius, 0.00075, (0, 0, body + 0.00075), rgba=METAL)]


def lego_brick(nx: int, ny: int, rgba: RGBA) -> list[Part]:
    """A LEGO-like brick (8 mm pitch, 9.6 mm tall) with cylinder studs on top."""
    pitch, h = 0.008, 0.0096
    parts = [box((0.5 * nx * pitch, 0.5 * ny * pitch, 0.5 * h), (0, 0, 0.5 * h), rgba=rgba)]
    for i in range(nx):
        for j in range(ny):
            x = (i - 0.5 * (nx - 1)) * pitch
            y = (j - 0.5 * (ny - 1)) * pitch
            parts.append(cylinder(0.0024, 0.0009, (x, y, h + 0.0009), rgba=rgba))
    return parts


def toy_car(length: float, width: float, height: float, body_rgba: RGBA) -> list[Part]:
    """A toy car: chassis, cabin and four wheels (cylinders about y)."""
    wr = 0.22 * height
    wheel_q = quat_axis_angle(_X, np.pi / 2)
    dark: RGBA = (0.08, 0.08, 0.08, 1.0)
    parts = [box((0.5 * length, 0.5 * width * 0.9, 0.2 * height), (0, 0, wr + 0.1 * height),
                 rgba=body_rgba),
             box((0.25 * length, 0.4 * width, 0.18 * height),
                 (-0.05 * length, 0, wr + 0.48 * height), rgba=(0.55, 0.8, 0.95, 1.0))]
    for sx in (-1, 1):
        for sy in (-1, 1):
            parts.append(cylinder(wr, 0.06 * width, (sx * 0.32 * length, sy * 0.45 * width, wr),
                                  wheel_q, dark))
    return parts


def star_prism(outer: float, inner: float, thickness: float) -> list[Part]:
    """A five-pointed star tile, split into convex prisms (a pentagon and five triangles)."""
    ang = np.pi / 2 + np.arange(10) * np.pi / 5
    rad = np.where(np.arange(10) % 2 == 0, outer, inner)
    pts = np.stack([rad * np.cos(ang), rad * np.sin(ang)], axis=1)
    pieces = [pts[1::2]]  # inner pentagon
    for k in range(5):
        pieces.append(np.stack([pts[2 * k - 1], pts[2 * k], pts[(2 * k + 1) % 10]]))
    return [mesh(_prism(p, thickness)) for p in pieces]


def wedge(length: float, width: float, height: float) -> list[Part]:
    """A triangular prism block (a toy ramp): one convex mesh."""
    tri = np.array([[-0.5 * length, 0.0], [0.5 * length, 0.0], [0.5 * length, height]])
    m = _prism(tri, width)  # triangle in (x, y) extruded along z
    m.apply_transform(trimesh.transformations.rotation_matrix(np.pi / 2, _X))
    m.apply_translation((0, 0.5 * width, 0))
    return [mesh(m)]


def bottle_body(width: float, depth: float, height: float, shoulder: float,
                n: int = 20) -> trimesh.Trimesh:
    """A convex squeeze-bottle body: a rounded-rectangle section tapering at the shoulder."""
    t = np.linspace(0, 2 * np.pi, n, endpoint=False)
    c, s = np.cos(t), np.sin(t)
    ex = 0.4  # superellipse exponent < 1 = squarer section
    sx = np.sign(c) * np.abs(c) ** ex * 0.5 * width
    sy = np.sign(s) * np.abs(s) ** ex * 0.5 * depth
    loops = []
    for z, k in ((0.0, 0.94), (0.01, 1.0), (height - shoulder, 1.0),
                 (height - 0.4 * shoulder, 0.62), (height, 0.3)):
        loops.append(np.stack([k * sx, k * sy, np.full(n, z)], axis=1))
    return trimesh.convex.convex_hull(np.concatenate(loops))


def mustard_bottle() -> list[Part]:
    """YCB-like mustard bottle (about 9.6 x 5.8 x 19 cm): convex body, cap and nozzle."""
    h_body = 0.16
    parts = [mesh(bottle_body(0.096, 0.058, h_body, 0.035))]
    parts.append(cylinder(0.014, 0.009, (0, 0, h_body + 0.009), rgba=(0.85, 0.1, 0.1, 1.0)))
    parts.append(cylinder(0.005, 0.006, (0, 0, h_body + 0.024), rgba=(0.85, 0.1, 0.1, 1.0)))
    return parts


def water_bottle(radius: float, height: float) -> list[Part]:
    body = 0.75 * height
    return [cylinder(radius, 0.5 * body, (0, 0, 0.5 * body)),
            cylinder(0.55 * radius, 0.1 * height, (0, 0, body + 0.1 * height)),
            cylinder(0.4 * radius, 0.05 * height, (0, 0, 0.95 * height),
                     rgba=(0.1, 0.3, 0.9, 1.0))]


def banana(length: float, radius: float, n: int = 5) -> list[Part]:
    """A banana lying on its side: capsules along a circular arc in the xy plane."""
    arc = 1.1  # rad of curvature along the length
    R = length / arc
    parts = []
    seg = length / n
    for i in range(n):
        a = -arc / 2 + (i + 0.5) * arc / n
        r = radius * (0.7 + 0.3 * np.sin(np.pi * (i + 0.5) / n))
        pos = (R * np.sin(a), R * (1 - np.cos(a)) - 0.1 * R, r)
        q = quat_mul(quat_axis_angle(_Z, a), quat_axis_angle(_Y, np.pi / 2))
        parts.append(capsule(r, 0.5 * seg, pos, q))
    return parts


def fruit(radius: float, stem: bool) -> list[Part]:
    """A round fruit (a sphere: analytic, stable contacts), optionally with a stem."""
    parts = [sphere(radius, (0, 0, radius))]
    if stem:
        parts.append(capsule(0.0025, 0.006, (0, 0, 2 * radius + 0.004),
                             rgba=(0.35, 0.22, 0.1, 1.0)))
    return parts


def lying_capsule(half_len: float, radius: float) -> list[Part]:
    """An egg- or candy-like capsule lying along x (total length ``2 half_len``)."""
    return [capsule(radius, half_len - radius, (0, 0, radius), quat_axis_angle(_Y, np.pi / 2))]


def donut(outer: float, tube: float, n: int = 12) -> list[Part]:
    """A torus as a ring of capsules."""
    R = 0.5 * outer - tube
    parts = []
    half = np.pi * R / n * 1.05
    for i in range(n):
        th = 2 * np.pi * i / n
        q = quat_mul(quat_axis_angle(_Z, th), quat_axis_angle(_X, np.pi / 2))
        parts.append(capsule(tube, half, (R * np.cos(th), R * np.sin(th), tube), q))
    return parts


def rag_doll(height: float, rgba_body: RGBA, rgba_skin: RGBA) -> list[Part]:
    """A soft rag doll lying on its back: torso, head, arms and legs (capsules, sphere)."""
    h = height
    r = 0.07 * h
    lay = quat_axis_angle(_Y, np.pi / 2)  # capsules along x
    side = quat_axis_angle(_X, np.pi / 2)  # capsules along y
    return [capsule(1.6 * r, 0.12 * h, (0, 0, 1.6 * r), lay, rgba_body),
            sphere(0.11 * h, (0.30 * h, 0, 0.11 * h), rgba_skin),
            capsule(r, 0.12 * h, (0.05 * h, 0.2 * h, r), side, rgba_body),
            capsule(r, 0.12 * h, (0.05 * h, -0.2 * h, r), side, rgba_body),
            capsule(1.1 * r, 0.14 * h, (-0.32 * h, 0.07 * h, 1.1 * r), lay, rgba_skin),
            capsule(1.1 * r, 0.14 * h, (-0.32 * h, -0.07 * h, 1.1 * r), lay, rgba_skin)]


def octopus(size: float) -> list[Part]:
    """A plush octopus: an ellipsoid head and eight tentacles lying outwards."""
    rh = 0.3 * size
    parts = [ellipsoid((rh, rh, 0.8 * rh), (0, 0, 0.8 * rh + 0.01))]
    for i in range(8):
        th = 2 * np.pi * i / 8
        q = quat_mul(quat_axis_angle(_Z, th), quat_axis_angle(_Y, np.pi / 2))
        rr = 0.33 * size
        parts.append(capsule(0.012, 0.14 * size, (rr * np.cos(th), rr * np.sin(th), 0.012), q))
    return parts


def caterpillar(length: float, radius: float, n: int, rgbas: list[RGBA]) -> list[Part]:
    """A plush caterpillar: a row of spheres along x."""
    step = (length - 2 * radius) / (n - 1)
    return [sphere(radius, (-0.5 * length + radius + i * step, 0, radius), rgbas[i % len(rgbas)])
            for i in range(n)]


def tray_walls(width: float) -> list[Part]:
    """Collision geometry of pybullet's ``traybox.urdf`` scaled to ``width`` (base + 4 tilted
    walls); the tray's visual mesh comes from ``tray/tray_textured.obj``."""
    k = width / 0.6
    parts = [box((0.3 * k, 0.3 * k, 0.01 * k), (0, 0, 0.01 * k), role="collision")]
    tilt = 0.575469961
    for sx, sy in ((1, 0), (-1, 0), (0, 1), (0, -1)):
        if sx:
            q = quat_axis_angle(_Y, sx * tilt)
            half = (0.01 * k, 0.3 * k, 0.075 * k)
        else:
            q = quat_axis_angle(_X, -sy * tilt)
            half = (0.3 * k, 0.01 * k, 0.075 * k)
        parts.append(box(half, (0.25 * k * sx, 0.25 * k * sy, 0.059 * k + 0.005 * k), q,
                         role="collision"))
    return parts


def _prism(poly: np.ndarray, thickness: float) -> trimesh.Trimesh:
    """Convex prism of a convex 2-D polygon (P, 2), extruded from z = 0 to ``thickness``."""
    n = len(poly)
    pts = np.concatenate([np.c_[poly, np.zeros(n)], np.c_[poly, np.full(n, thickness)]])
    return trimesh.convex.convex_hull(pts)
