"""Robot arms behind one small interface: the MuJoCo twin and the real xArm6."""

from robots.arm import Arm as Arm
from robots.arm import ArmState as ArmState
from robots.arm import GripperState as GripperState

__all__ = ["Arm", "ArmState", "GripperState"]
