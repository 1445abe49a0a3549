"""Grasp pose control (the paper's first module): RGB-D frame -> instance masks -> five key
points per mask -> initial 4-DoF grasp (x, y, z, yaw) per object, with no grasp labels anywhere.

The default :class:`GeometricSegmenter` needs no weights; :class:`FastSAMSegmenter` (the paper's
choice) runs when pointed at FastSAM weights on disk.
"""

from grasping.perception.candidates import CandidateConfig as CandidateConfig
from grasping.perception.detect import Detection as Detection
from grasping.perception.detect import DetectionConfig as DetectionConfig
from grasping.perception.detect import DetectionResult as DetectionResult
from grasping.perception.detect import detect as detect
from grasping.perception.fastsam import FastSAMConfig as FastSAMConfig
from grasping.perception.fastsam import FastSAMSegmenter as FastSAMSegmenter
from grasping.perception.geometric import GeometricSegmenter as GeometricSegmenter
from grasping.perception.geometric import GeometricSegmenterConfig as GeometricSegmenterConfig
from grasping.perception.initial_grasp import InitialGraspConfig as InitialGraspConfig
from grasping.perception.keypoints import KeyPoints as KeyPoints
from grasping.perception.keypoints import compute_keypoints as compute_keypoints
from grasping.perception.keypoints import keypoint_confidences as keypoint_confidences
from grasping.perception.plane import Plane as Plane
from grasping.perception.plane import fit_table_plane as fit_table_plane
from grasping.perception.quality import QualityConfig as QualityConfig
from grasping.perception.quality import grasp_quality as grasp_quality
from grasping.perception.segmentation import Segmentation as Segmentation
from grasping.perception.segmentation import Segmenter as Segmenter

__all__ = [
    "CandidateConfig", "Detection", "DetectionConfig", "DetectionResult", "FastSAMConfig",
    "FastSAMSegmenter", "GeometricSegmenter", "GeometricSegmenterConfig", "InitialGraspConfig",
    "KeyPoints", "Plane", "QualityConfig", "Segmentation", "Segmenter", "compute_keypoints",
    "detect", "fit_table_plane", "grasp_quality", "keypoint_confidences",
]
