"""Whether a demonstration can teach an object: size and proportion consistency.

Size consistency (our addition to the paper's demonstration analysis,
:mod:`grasping.demos.analysis`; its thresholds t_r = 0.7, t_l = 0.9 and its rules stay as written).
The encoder compares *normalised* clouds, so its similarity is scale-free: a 1.5 cm screw and a
7 cm can, or a 9 cm orange and a 16 cm bowl, can look alike, and with the index a maximum over
every demonstration (15 in the benchmark's library) an ordinary object clears t_r far more often
than the per-pair calibration suggests. The rules then scale the demonstrated grasp by the size
ratio, which turns a rim grasp of a bowl into a grasp beside a small ball. A person would not take
a lesson about a screw for a can, so a demonstration only takes part in the similarity index of
an object whose size is plausibly that of the demonstrated one: the radius ratio (detected /
demonstrated, :class:`~grasping.demos.geometry.ObjectShape`) and the height ratio both within
``[1 / max_size_ratio, max_size_ratio]`` (2 by default: the benchmark's legitimate transfers, a
small plate from a large one, an M3 screw from an M4 one, lie within 0.55..1.95), and the object
must be roughly a *scaled copy* of the demonstrated one, since the rules scale the grasp's
horizontal offset by the radius ratio and its height by the height ratio: the quotient height
ratio / radius ratio within ``[1 / max_proportion_change, max_proportion_change]`` (2, the same
bound as on the sizes: the benchmark's legitimate transfers stay within 1.3 and a tray taught by
a plate demonstration reaches 1.7, while an orange or a plush ball "as a small bowl" is about 2.3
and a donut "as a small plate" 2.6). Demonstrations left out are listed in
``Grasp.info["size_gate"]`` (label -> why) while ``info["similarity_per_label"]`` keeps every
label's raw index; when no demonstration is size-consistent the object gets its initial grasp
(rule "initial"). We chose this over
recalibrating the similarity for the max-over-library use because the false matches measured in
the benchmark (orange, plush ball, candy, egg against the bowl demos; cans against the plate and
mustard demos) were mostly objects of a similar *shape* at another size, which a similarity on
normalised clouds cannot tell apart however it is calibrated; the measurement that separates them
(the size ratio) is the one the rules already use.

Evidence (``grasping bench normal --size full``, seed 0, 15 demonstrations in 5 labels): without
the gate 80 of ``ours+demos``' 126 attempts took a learned grasp and ordinary objects fell from
60.6% (``ours``) to 46.8%; the orange (bowl, radius ratio 0.42-0.56), plush ball (0.43-0.57),
candy, egg and cans were the main losses.
"""

from __future__ import annotations

from grasping.demos.demonstration import Demonstration
from grasping.demos.geometry import ObjectShape
from teleograsp.core.errors import InvalidInputError


def size_mismatch(demo: Demonstration, shape: ObjectShape, max_ratio: float | None,
                  max_proportion: float | None = None) -> str | None:
    """Why ``demo`` cannot teach an object of ``shape`` (None when its size is consistent).

    Both the radius ratio and the height ratio (detected / demonstrated) must lie within
    ``[1 / max_ratio, max_ratio]``, and their quotient (how much the object's proportions differ
    from the demonstrated one's) within ``[1 / max_proportion, max_proportion]``; None accepts
    every value.
    """
    old = demo.planar.shape
    r, h = shape.radius / old.radius, shape.height / old.height
    tests = []
    if max_ratio is not None:
        tests += [("radius ratio", r, max_ratio), ("height ratio", h, max_ratio)]
    if max_proportion is not None:
        tests.append(("height ratio / radius ratio", h / r, max_proportion))
    for what, value, limit in tests:
        if not limit >= 1.0:
            raise InvalidInputError(f"the limit on the {what} must be >= 1 or None, got {limit}")
        if not 1.0 / limit <= value <= limit:
            return f"{what} {value:.2f} outside [{1.0 / limit:.2f}, {limit:.2f}]"
    return None
