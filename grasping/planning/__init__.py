"""Planning: waypoints -> a timed joint trajectory for the xArm6 (mink IK, joint limits, table
clearance, time parameterisation within the joint speed limits)."""

from grasping.planning.clearance import clears_table as clears_table
from grasping.planning.clearance import gripper_points_world as gripper_points_world

__all__ = ["clears_table", "gripper_points_world"]
