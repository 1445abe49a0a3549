"""The one kinematics interface: what the planner, the Cartesian path solver, the grasp engine
and the operator session need of an arm's FK and IK.

:class:`robots.xarm6.kinematics.XArm6Kinematics` (mink over the MJCF) implements it; so does
the session's :class:`webteleop.locked_kinematics.LockedKinematics` around it. Poses are
``T_world_tcp`` (4, 4), world = robot base; joints ``q`` (6,) in radians.
"""

from __future__ import annotations

from typing import Protocol, runtime_checkable

import numpy as np
from numpy.typing import ArrayLike, NDArray


@runtime_checkable
class IKResultLike(Protocol):
    """What :meth:`Kinematics.ik` returns (``robots.xarm6.kinematics.IKResult``)."""

    @property
    def q(self) -> NDArray[np.float64]: ...
    @property
    def converged(self) -> bool: ...
    @property
    def pos_err(self) -> float: ...
    @property
    def rot_err(self) -> float: ...


class Kinematics(Protocol):
    """Forward and inverse kinematics of an arm."""

    def fk(self, q: ArrayLike) -> NDArray[np.float64]:
        """``T_world_tcp`` (4, 4) at joint configuration ``q`` (6,)."""
        ...

    def ik(self, T_world_tcp_target: ArrayLike, q_init: ArrayLike | None = None,
           position_only: bool = False, max_iters: int | None = None) -> IKResultLike:
        """Joints reaching ``T_world_tcp_target`` (4, 4), warm-started at ``q_init`` (6,;
        None: the home pose), within the joint limits; never raises for an unreachable target
        (``converged`` says). ``max_iters`` caps the solver (None: its default)."""
        ...

    def reach_error(self, T_world_tcp: NDArray) -> str | None:
        """Why ``T_world_tcp`` is geometrically out of reach (a cheap test before IK), or None."""
        ...

    def solve_or_raise(self, T_world_tcp_target: ArrayLike, q_init: ArrayLike | None = None,
                       position_only: bool = False, what: str = "target"
                       ) -> NDArray[np.float64]:
        """Joints (6,) for the target, or :class:`~teleograsp.core.errors.UnreachableError`
        naming ``what``."""
        ...
