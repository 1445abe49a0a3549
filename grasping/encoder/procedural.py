"""Procedural object generators for the shape set: trimesh primitives and compositions.

Each generator takes a seeded ``numpy.random.Generator`` and returns one *instance* of its
object type as a ``trimesh.Trimesh`` in metres, upright (z up), resting on z = 0. The type's
identity is its construction; instances differ by random proportions and size, so two instances
of one type are "the same kind of object" but never the same mesh.
"""

from __future__ import annotations

from collections.abc import Callable

import numpy as np
import trimesh

from teleograsp.core.errors import MeshLoadError

Generator = Callable[[np.random.Generator], trimesh.Trimesh]


def _u(rng: np.random.Generator, lo: float, hi: float) -> float:
    return float(rng.uniform(lo, hi))


def _rest(mesh: trimesh.Trimesh) -> trimesh.Trimesh:
    """Centre the mesh in x, y and put its lowest point on z = 0."""
    lo, hi = mesh.bounds
    mesh.apply_translation([-(lo[0] + hi[0]) / 2, -(lo[1] + hi[1]) / 2, -lo[2]])
    return mesh


def _at(mesh: trimesh.Trimesh, xyz: tuple[float, float, float]) -> trimesh.Trimesh:
    mesh.apply_translation(xyz)
    return mesh


def _lying(mesh: trimesh.Trimesh) -> trimesh.Trimesh:
    """Turn a z-long part so its long axis lies along x."""
    mesh.apply_transform(trimesh.transformations.rotation_matrix(np.pi / 2, [0, 1, 0]))
    return mesh


def _cat(parts: list[trimesh.Trimesh]) -> trimesh.Trimesh:
    mesh = trimesh.util.concatenate(parts)
    if not isinstance(mesh, trimesh.Trimesh):
        raise MeshLoadError(f"concatenating {len(parts)} parts gave {type(mesh).__name__}")
    return mesh


def _concat(parts: list[trimesh.Trimesh]) -> trimesh.Trimesh:
    return _rest(_cat(parts))


def _revolve(profile_rz: np.ndarray, sections: int = 48) -> trimesh.Trimesh:
    """Surface of revolution about z from an (K, 2) [radius, z] profile."""
    return _rest(trimesh.creation.revolve(profile_rz, sections=sections))


def box(rng: np.random.Generator) -> trimesh.Trimesh:
    return _rest(trimesh.creation.box([_u(rng, .04, .12), _u(rng, .04, .12), _u(rng, .03, .1)]))


def flat_box(rng: np.random.Generator) -> trimesh.Trimesh:
    """A thin slab (book, phone, tile)."""
    return _rest(trimesh.creation.box([_u(rng, .1, .2), _u(rng, .06, .14), _u(rng, .008, .025)]))


def tall_box(rng: np.random.Generator) -> trimesh.Trimesh:
    """A carton standing up (juice box, cereal box)."""
    w = _u(rng, .04, .08)
    return _rest(trimesh.creation.box([w, w * _u(rng, .5, 1.0), _u(rng, .14, .25)]))


def cube(rng: np.random.Generator) -> trimesh.Trimesh:
    s = _u(rng, .015, .07)
    return _rest(trimesh.creation.box([s, s * _u(rng, .95, 1.05), s * _u(rng, .95, 1.05)]))


def cylinder_upright(rng: np.random.Generator) -> trimesh.Trimesh:
    """A can."""
    return _rest(trimesh.creation.cylinder(radius=_u(rng, .025, .045), height=_u(rng, .07, .16)))


def disc(rng: np.random.Generator) -> trimesh.Trimesh:
    """A flat puck or lid."""
    return _rest(trimesh.creation.cylinder(radius=_u(rng, .03, .08), height=_u(rng, .01, .025)))


def cylinder_lying(rng: np.random.Generator) -> trimesh.Trimesh:
    """A rolling pin, a marker lying down."""
    m = trimesh.creation.cylinder(radius=_u(rng, .01, .025), height=_u(rng, .1, .22))
    return _rest(_lying(m))


def sphere(rng: np.random.Generator) -> trimesh.Trimesh:
    return _rest(trimesh.creation.icosphere(subdivisions=3, radius=_u(rng, .015, .06)))


def ellipsoid(rng: np.random.Generator) -> trimesh.Trimesh:
    """An egg, a lemon, a potato."""
    m = trimesh.creation.icosphere(subdivisions=3, radius=1.0)
    m.apply_scale([_u(rng, .03, .05), _u(rng, .02, .03), _u(rng, .02, .03)])
    return _rest(m)


def capsule(rng: np.random.Generator) -> trimesh.Trimesh:
    r = _u(rng, .012, .03)
    return _rest(_lying(trimesh.creation.capsule(height=_u(rng, .04, .12), radius=r)))


def cone(rng: np.random.Generator) -> trimesh.Trimesh:
    return _rest(trimesh.creation.cone(radius=_u(rng, .025, .05), height=_u(rng, .05, .12)))


def torus(rng: np.random.Generator) -> trimesh.Trimesh:
    """A ring lying flat (tape roll, donut)."""
    major = _u(rng, .03, .06)
    return _rest(trimesh.creation.torus(major_radius=major, minor_radius=major * _u(rng, .2, .45)))


def plate(rng: np.random.Generator) -> trimesh.Trimesh:
    """A shallow plate: flat centre, raised rim."""
    r = _u(rng, .08, .13)
    h = _u(rng, .012, .025)
    t = .004
    prof = np.array([[0, 0], [r * .6, 0], [r, h], [r, h + t], [r - t, h + t],
                     [r * .6 - t, t], [0, t]])
    return _revolve(prof)


def bowl(rng: np.random.Generator) -> trimesh.Trimesh:
    """A deep bowl with a foot and curved walls."""
    r = _u(rng, .06, .1)
    h = r * _u(rng, .45, .8)
    t = .004
    a = np.linspace(0, np.pi / 2, 10)
    outer = np.stack([r * np.sin(a) * .95 + r * .05, h * (1 - np.cos(a))], 1)
    inner = np.stack([(r - t) * np.sin(a[::-1]) * .95, h * (1 - np.cos(a[::-1])) + t], 1)
    prof = np.concatenate([[[0, 0]], outer, inner, [[0, t]]])
    return _revolve(prof)


def cup(rng: np.random.Generator) -> trimesh.Trimesh:
    """An open tapered cup (no handle)."""
    r0, r1, h, t = _u(rng, .02, .03), _u(rng, .03, .045), _u(rng, .07, .12), .003
    prof = np.array([[0, 0], [r0, 0], [r1, h], [r1 - t, h], [r0 - t, t], [0, t]])
    return _revolve(prof)


def mug(rng: np.random.Generator) -> trimesh.Trimesh:
    """A cylindrical mug with a torus-segment handle."""
    r, h, t = _u(rng, .03, .045), _u(rng, .07, .11), .004
    body = _revolve(np.array([[0, 0], [r, 0], [r, h], [r - t, h], [r - t, t], [0, t]]))
    hr = h * _u(rng, .25, .35)
    handle = trimesh.creation.torus(major_radius=hr, minor_radius=_u(rng, .005, .009))
    handle.apply_transform(trimesh.transformations.rotation_matrix(np.pi / 2, [1, 0, 0]))
    return _concat([body, _at(handle, (r, 0, h / 2))])


def bottle(rng: np.random.Generator) -> trimesh.Trimesh:
    """A bottle: body, shoulder, neck, cap."""
    r, h = _u(rng, .025, .045), _u(rng, .12, .2)
    rn = r * _u(rng, .3, .45)
    s = h * _u(rng, .55, .7)
    prof = np.array([[0, 0], [r, 0], [r, s], [rn, s + h * .15], [rn, h], [0, h]])
    return _revolve(prof)


def squeeze_bottle(rng: np.random.Generator) -> trimesh.Trimesh:
    """A flattened squeeze bottle (mustard, ketchup) with a conical cap."""
    r, h = _u(rng, .03, .045), _u(rng, .13, .2)
    prof = np.array([[0, 0], [r, 0], [r, h * .8], [r * .45, h * .85], [r * .2, h], [0, h]])
    m = _revolve(prof)
    m.apply_scale([1.0, _u(rng, .5, .7), 1.0])
    return _rest(m)


def screwdriver(rng: np.random.Generator) -> trimesh.Trimesh:
    """Handle plus thin shaft, lying on the table."""
    lh, rh = _u(rng, .06, .1), _u(rng, .01, .016)
    ls, rs = _u(rng, .05, .12), _u(rng, .002, .004)
    handle = trimesh.creation.cylinder(radius=rh, height=lh)
    shaft = _at(trimesh.creation.cylinder(radius=rs, height=ls), (0, 0, (lh + ls) / 2))
    return _rest(_lying(_cat([handle, shaft])))


def screw(rng: np.random.Generator) -> trimesh.Trimesh:
    """A small screw or bolt: head plus threaded-looking shank, lying down."""
    lh, rh = _u(rng, .003, .006), _u(rng, .005, .009)
    ls, rs = _u(rng, .015, .04), _u(rng, .0015, .003)
    head = trimesh.creation.cylinder(radius=rh, height=lh, sections=6)
    shank = _at(trimesh.creation.cylinder(radius=rs, height=ls), (0, 0, (lh + ls) / 2))
    return _rest(_lying(_cat([head, shank])))


def hammer(rng: np.random.Generator) -> trimesh.Trimesh:
    """T-shaped tool: long handle and a box head, lying down."""
    lh = _u(rng, .15, .25)
    handle = trimesh.creation.box([lh, _u(rng, .015, .025), _u(rng, .015, .025)])
    head = trimesh.creation.box([_u(rng, .02, .035), _u(rng, .07, .11), _u(rng, .02, .03)])
    return _concat([handle, _at(head, (lh / 2, 0, 0))])


def wrench(rng: np.random.Generator) -> trimesh.Trimesh:
    """Flat bar with a ring at one end and a hole-less jaw at the other."""
    length = _u(rng, .1, .2)
    bar = trimesh.creation.box([length, _u(rng, .012, .02), .006])
    ring = trimesh.creation.annulus(r_min=.008, r_max=_u(rng, .013, .018), height=.007)
    jaw = trimesh.creation.box([.02, _u(rng, .025, .035), .007])
    return _concat([bar, _at(ring, (length / 2, 0, 0)), _at(jaw, (-length / 2, 0, 0))])


def spatula(rng: np.random.Generator) -> trimesh.Trimesh:
    """A handle with a flat blade."""
    lh = _u(rng, .12, .2)
    handle = trimesh.creation.cylinder(radius=_u(rng, .006, .01), height=lh)
    blade = trimesh.creation.box([.004, _u(rng, .05, .08), _u(rng, .06, .09)])
    blade = _at(blade, (0, 0, lh / 2 + .04))
    return _rest(_lying(_cat([handle, blade])))


def l_bracket(rng: np.random.Generator) -> trimesh.Trimesh:
    """An L-shaped angle bracket (hardware)."""
    a, b, w, t = _u(rng, .03, .07), _u(rng, .03, .07), _u(rng, .015, .04), .004
    p1 = trimesh.creation.box([a, w, t])
    p2 = _at(trimesh.creation.box([t, w, b]), (a / 2, 0, b / 2))
    return _concat([p1, p2])


def dumbbell(rng: np.random.Generator) -> trimesh.Trimesh:
    """Two spheres on a bar (a toy barbell / bone)."""
    length, r = _u(rng, .06, .14), _u(rng, .015, .03)
    bar = trimesh.creation.cylinder(radius=r * _u(rng, .3, .5), height=length)
    ends = [_at(trimesh.creation.icosphere(2, r), (0, 0, s * length / 2)) for s in (-1, 1)]
    return _rest(_lying(_cat([bar, *ends])))


def table_chair(rng: np.random.Generator) -> trimesh.Trimesh:
    """A toy stool: a top on four legs."""
    w, h, t = _u(rng, .04, .08), _u(rng, .03, .07), .006
    top = _at(trimesh.creation.box([w, w * _u(rng, .7, 1), t]), (0, 0, h))
    legs = [_at(trimesh.creation.box([t, t, h]), (sx * (w / 2 - t), sy * (w * .35 - t), h / 2))
            for sx in (-1, 1) for sy in (-1, 1)]
    return _concat([top, *legs])


def banana(rng: np.random.Generator) -> trimesh.Trimesh:
    """A curved elongated fruit: a swept ellipse along an arc."""
    r, length = _u(rng, .012, .02), _u(rng, .12, .2)
    bend = _u(rng, .4, 1.0)
    parts = []
    for t in np.linspace(-.5, .5, 9):
        a = t * bend
        c = (length / bend) * np.array([np.sin(a), 0, 1 - np.cos(a)])
        s = r * (1 - 0.6 * abs(t) * 2 * 0.8)
        parts.append(_at(trimesh.creation.icosphere(2, s), tuple(c)))
    return _concat(parts)


GENERATORS: dict[str, tuple[str, Generator]] = {
    # name: (category, generator). Categories group by shape family, see sources.py.
    "box": ("box", box),
    "flat_box": ("box", flat_box),
    "tall_box": ("box", tall_box),
    "cube": ("box", cube),
    "l_bracket": ("box", l_bracket),
    "table_chair": ("box", table_chair),
    "can": ("cylinder", cylinder_upright),
    "disc": ("cylinder", disc),
    "cylinder_lying": ("cylinder", cylinder_lying),
    "cone": ("cylinder", cone),
    "sphere": ("round", sphere),
    "ellipsoid": ("round", ellipsoid),
    "capsule": ("round", capsule),
    "torus": ("round", torus),
    "dumbbell": ("round", dumbbell),
    "plate": ("container", plate),
    "bowl": ("container", bowl),
    "cup": ("container", cup),
    "mug": ("container", mug),
    "bottle": ("bottle", bottle),
    "squeeze_bottle": ("bottle", squeeze_bottle),
    "screwdriver": ("elongated", screwdriver),
    "screw": ("elongated", screw),
    "hammer": ("elongated", hammer),
    "wrench": ("elongated", wrench),
    "spatula": ("elongated", spatula),
    "banana": ("elongated", banana),
}
