"""Demonstration learning: demonstrations as prompts, the paper's 6-DoF adjustment rules and the
grasp engine that puts perception, the encoder and the library together."""

from grasping.demos.demonstration import Demonstration as Demonstration
from grasping.demos.engine import EngineResult as EngineResult
from grasping.demos.engine import GraspEngine as GraspEngine
from grasping.demos.library import DemoLibrary as DemoLibrary

__all__ = ["DemoLibrary", "Demonstration", "EngineResult", "GraspEngine"]
