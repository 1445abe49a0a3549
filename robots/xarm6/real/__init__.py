"""The real xArm6 over UFACTORY's xArm Python SDK (optional extra ``teleograsp[xarm]``)."""

from robots.xarm6.real.codes import XArmError as XArmError
from robots.xarm6.real.config_real import XArm6RealConfig as XArm6RealConfig
from robots.xarm6.real.driver import XArm6Real as XArm6Real

__all__ = ["XArm6Real", "XArm6RealConfig", "XArmError"]
