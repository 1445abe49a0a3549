"""The searchers behind the Search button (:mod:`grasping.search`, shared with the grasp
service and the benchmark)."""

from grasping.search import detect_searcher, engine_searcher

__all__ = ["detect_searcher", "engine_searcher"]
