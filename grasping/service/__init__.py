"""The remote grasp service (Zenoh): the service and its client."""

from grasping.service.client import GraspReply as GraspReply
from grasping.service.client import RemoteGraspService as RemoteGraspService
from grasping.service.handlers import normalize_result as normalize_result
from grasping.service.service import GraspService as GraspService
from grasping.service.service import GraspServiceConfig as GraspServiceConfig

__all__ = ["GraspReply", "GraspService", "GraspServiceConfig", "RemoteGraspService",
           "normalize_result"]
