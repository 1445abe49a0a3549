"""The library's per-demonstration numbers as arrays: the similarity index and the size gate of
every detected object without a Python loop over the demonstrations.

:func:`~grasping.demos.analysis.similarity_index` and
:func:`~grasping.demos.analysis.size_consistent_matches` walk the library once per object
(a tuple per demonstration, a :func:`~grasping.demos.transfer.size_mismatch` call per
demonstration), which grows with the library. :class:`DemoIndex` is built once per library
(the engine keeps it with the library's embeddings) and computes the same results with the
same float64 arithmetic (one division, one comparison per bound), so the chosen
demonstrations, similarities and gate reasons are those of the plain functions
(``tests/test_demos_index.py``).

    index = DemoIndex(library.list())
    raw, kept, gated = index.matches(similarities_row, object_shape(points_world), 2.0, 2.0)
"""

from __future__ import annotations

from collections.abc import Sequence

import numpy as np
from numpy.typing import NDArray

from grasping.demos.analysis import LabelMatch
from grasping.demos.demonstration import Demonstration
from grasping.demos.geometry import ObjectShape
from grasping.demos.transfer import size_mismatch
from teleograsp.core.errors import InvalidInputError


class DemoIndex:
    """Labels, radii and heights of L demonstrations (library order), grouped by label.

    Args:
        demos: the L demonstrations, in the order of the similarity rows given to
            :meth:`matches`.
    """

    def __init__(self, demos: Sequence[Demonstration]) -> None:
        self.demos = list(demos)
        groups: dict[str, list[int]] = {}
        for i, d in enumerate(self.demos):
            groups.setdefault(d.label, []).append(i)  # first appearance: similarity_index order
        self.groups = {lab: np.asarray(ix, dtype=np.intp) for lab, ix in groups.items()}
        self._group_lists = groups
        shapes = [d.planar.shape for d in self.demos]
        self.radius = np.array([s.radius for s in shapes], dtype=np.float64)  # (L,)
        self.height = np.array([s.height for s in shapes], dtype=np.float64)  # (L,)

    def __len__(self) -> int:
        return len(self.demos)

    def matches(self, similarities: NDArray, shape: ObjectShape, max_ratio: float | None,
                max_proportion: float | None = None
                ) -> tuple[dict[str, LabelMatch], dict[str, LabelMatch], dict[str, str]]:
        """The similarity index of one object, before and after the size gate.

        Args:
            similarities: (L,) the object's similarity to each demonstration.
            shape: the object's :func:`~grasping.demos.geometry.object_shape`.
            max_ratio, max_proportion: the gate's bounds (None: no bound), as in
                :func:`~grasping.demos.transfer.size_mismatch`.

        Returns:
            ``(raw, kept, gated)``: ``raw`` per label the best demonstration of all (as
            :func:`~grasping.demos.analysis.similarity_index`), ``kept`` and ``gated`` as
            :func:`~grasping.demos.analysis.size_consistent_matches` gives them for ``raw``
            (the matches carry no ``candidates`` list: nothing downstream reads it).
        """
        s = np.asarray(similarities, dtype=np.float64).reshape(-1)
        if s.shape[0] != len(self.demos):
            raise InvalidInputError(f"{s.shape[0]} similarities for {len(self.demos)} "
                                    "demonstrations")
        if not np.all(np.isfinite(s)):
            raise InvalidInputError("similarities contain NaN or inf")
        ok = self._consistent(shape, max_ratio, max_proportion).tolist()
        sims = s.tolist()  # Python floats: the same values and comparisons, no per-label numpy
        raw: dict[str, LabelMatch] = {}
        kept: dict[str, LabelMatch] = {}
        gated: dict[str, str] = {}
        for label, ix in self._group_lists.items():
            b = g = -1
            for i in ix:  # the first maximum (np.argmax's, the plain loop's ">"), all and kept
                if b < 0 or sims[i] > sims[b]:
                    b = i
                if ok[i] and (g < 0 or sims[i] > sims[g]):
                    g = i
            raw[label] = m = LabelMatch(label, sims[b], self.demos[b])
            if not ok[b]:
                why = size_mismatch(m.demo, shape, max_ratio, max_proportion)
                gated[label] = f"demo {m.demo.demo_id} (similarity {m.similarity:.3f}): {why}"
            if g >= 0:
                kept[label] = LabelMatch(label, sims[g], self.demos[g])
        return raw, kept, gated

    def _consistent(self, shape: ObjectShape, max_ratio: float | None,
                    max_proportion: float | None) -> NDArray[np.bool_]:
        """(L,) whether each demonstration passes :func:`size_mismatch` for ``shape``."""
        r = shape.radius / self.radius
        h = shape.height / self.height
        tests: list[tuple[str, NDArray, float]] = []
        if max_ratio is not None:
            tests += [("radius ratio", r, max_ratio), ("height ratio", h, max_ratio)]
        if max_proportion is not None:
            tests.append(("height ratio / radius ratio", h / r, max_proportion))
        ok = np.ones(len(self.demos), dtype=bool)
        for what, value, limit in tests:
            if not limit >= 1.0:
                raise InvalidInputError(f"the limit on the {what} must be >= 1 or None, got "
                                        f"{limit}")
            ok &= (1.0 / limit <= value) & (value <= limit)
        return ok
