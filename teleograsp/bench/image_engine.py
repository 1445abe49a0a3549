"""Table III's ``rgb`` and ``rgbd`` rows: the grasp engine's analysis (the paper's rules, the
same thresholds, pseudo grasps and reachability checks) with the similarity index from an image
encoder over crops instead of the point-cloud encoder."""

from __future__ import annotations

import time
from pathlib import Path

import numpy as np
from numpy.typing import NDArray

from grasping.demos.analysis import Adjustment, AnalysisConfig, ObjectView, adjust, similarity_index
from grasping.demos.engine import LEARNED_RULES, start_pose_from_frame
from grasping.demos.geometry import MIN_POINTS
from grasping.demos.library import DemoLibrary
from grasping.perception.detect import DetectionConfig, detect
from grasping.search import SearchResult
from teleograsp.bench.ablation import box_of_points, crop_from, encoder_path, load_image_encoder
from teleograsp.bench.methods import Proposals, from_search
from teleograsp.bench.world import World
from teleograsp.core.errors import DemoFormatError
from teleograsp.core.frame import RGBDFrame
from teleograsp.core.transforms import transform_points


class ImageEngineProposer:
    """``ablation-rgb`` / ``ablation-rgbd`` over the demonstrations of ``library``."""

    def __init__(self, library: DemoLibrary, name: str, weights_dir: Path | None = None,
                 config: AnalysisConfig | None = None,
                 detection: DetectionConfig | None = None) -> None:
        self.encoder = load_image_encoder(encoder_path(name, weights_dir))
        self.demos = library.list()
        crops = []
        for d in self.demos:
            if d.frame is None:
                raise DemoFormatError(f"demonstration {d.demo_id}: no RGB-D frame kept; the "
                                      "image ablation needs it")
            crops.append(crop_from(d.frame, box_of_points(d.frame, d.points_camera),
                                   self.encoder.channels))
        self.lib_emb = self.encoder.embed(np.stack(crops)) if crops else np.zeros((0, 128))
        self.config = config or AnalysisConfig()
        self.detection = detection

    def __call__(self, world: World, frame: RGBDFrame) -> Proposals:
        t0 = time.perf_counter()
        det = detect(frame, None, self.detection)
        t1 = time.perf_counter()
        usable = [d for d in det.detections if len(d.points_camera) >= MIN_POINTS]
        sims = np.zeros((len(usable), 0))
        if usable and len(self.demos):
            crops = np.stack([crop_from(frame, d.box, self.encoder.channels) for d in usable])
            sims = self.encoder.similarity_matrix(self.encoder.embed(crops), self.lib_emb)
        t2 = time.perf_counter()
        kin = world.arm.kin
        q0 = world.q_detection

        def reach(T: NDArray) -> bool:
            return kin.reach_error(T) is None and bool(kin.ik(T, q0).converged)

        T_start = start_pose_from_frame(frame)
        by_id = {d.object_id: i for i, d in enumerate(usable)}
        grasps = []
        for k, d in enumerate(det.detections):
            i = by_id.get(d.object_id)
            if i is None or not len(self.demos):
                adj = Adjustment(d.object_id, d.initial_grasp, None,
                                 "initial" if d.initial_grasp is not None else "none", None, None)
            else:
                matches = similarity_index(sims[i], self.demos)
                view = ObjectView(d.object_id, transform_points(frame.T_world_camera,
                                                                d.points_camera),
                                  T_start, d.initial_grasp, d.mask, frame)
                adj = adjust(view, matches, self.config, reach)
            if adj.grasp is not None:  # as grasping.search.engine_searcher lists them
                g = adj.grasp.with_(object_id=k, info={**adj.grasp.info, "rule": adj.rule,
                                                       "label": adj.label,
                                                       "similarity": adj.similarity})
                if adj.rule in LEARNED_RULES and adj.waypoints is not None:
                    g = g.with_(waypoints=adj.waypoints)
                grasps.append(g)
            if d.initial_grasp is not None and (adj.grasp is None
                                                or adj.grasp.provenance != "initial"):
                grasps.append(d.initial_grasp.with_(object_id=k))
        t3 = time.perf_counter()
        tt = det.timings
        return from_search(SearchResult(list(det.detections), grasps, det.reason),
                           {"segmentation": tt.get("segmentation", 0.0),
                            "grasp": (t1 - t0) - tt.get("segmentation", 0.0) + (t3 - t2),
                            "encoder": t2 - t1})
