"""Per-stage latency of the grasp pose control stage (segmentation, key points, pose).

640x480 wrist-camera frames of tabletop scenes with 5 and 10 objects, median and p95 over the
frames, single-threaded (OpenCV, BLAS and torch limited to one thread), printed as a table.
Frames come from the MuJoCo twin (``scenes.TabletopScene``, arm at the detection pose, D435i
noise; several noise draws per scene) or, with ``--source synthetic``, from the primitive
synthetic tabletop. Frames are captured first; only ``detect`` is timed.

    python scripts/bench_perception.py --size smoke      # 10 frames per count
    python scripts/bench_perception.py                   # 100 frames per count
    python scripts/bench_perception.py --mode grasp      # initial grasps executed on the twin
    python scripts/bench_perception.py --mode segmentation   # mask IoU / recall vs ground truth

``--mode segmentation`` scores the default segmenter's masks against the rendered ground truth
on tabletop scenes with 1 to 8 objects (objects at least 50% visible; 8 scenes with
``--size smoke``, 40 in full): recall (best IoU > 0.5), the share of objects split into two or
more masks and the share of masks covering two objects (``--no-fragments``: the segmenter
without its object-level fragment merge, for the figures before it).

``--mode grasp`` executes the best initial grasp on one object at a time (each category, real
contact physics) and prints the attempt-centric success per category (lifted >= 10 cm and
still held after 2 s; 2 trials per category with ``--size smoke``, 10 in full).
"""

from __future__ import annotations

import os

for _var in ("OMP_NUM_THREADS", "OPENBLAS_NUM_THREADS", "MKL_NUM_THREADS"):
    os.environ[_var] = "1"
os.environ.setdefault("MUJOCO_GL", "egl")

import sys  # noqa: E402
import time  # noqa: E402
from dataclasses import dataclass, replace  # noqa: E402
from pathlib import Path  # noqa: E402
from typing import Literal  # noqa: E402

import cv2  # noqa: E402
import numpy as np  # noqa: E402
import tyro  # noqa: E402

sys.path.insert(0, str(Path(__file__).resolve().parent.parent))

from grasping.perception import (  # noqa: E402
    DetectionConfig,
    GeometricSegmenterConfig,
    detect,
)
from robots.xarm6 import constants as C  # noqa: E402
from teleograsp.core.errors import InvalidInputError  # noqa: E402
from teleograsp.core.frame import RGBDFrame  # noqa: E402

STAGES = ("segmentation", "keypoints", "pose", "total")


@dataclass
class BenchArgs:
    """Perception latency benchmark."""

    mode: Literal["latency", "segmentation", "grasp"] = "latency"
    """latency: per-stage timings; segmentation: IoU/recall; grasp: execute on the twin."""
    size: Literal["smoke", "full"] = "full"
    """smoke: 10 frames per object count; full: 100."""
    source: Literal["scene", "synthetic"] = "scene"
    """Frames from the MuJoCo twin's tabletop scenes or the primitive synthetic scene."""
    counts: tuple[int, ...] = (5, 10)
    """Object counts to measure."""
    captures_per_scene: int = 10
    """Noise draws per built scene (scene building is slow; the noise changes every frame)."""
    seed: int = 0
    clutter: int = 0
    """With --mode grasp: also clear cluttered scenes of this many objects (0 = skip): grasp
    the best object, drop it off the table's view, re-detect from the detection pose."""
    wall_slope: float = 0.0
    """GeometricSegmenterConfig.wall_slope (0 = the default: colour cuts everywhere)."""
    no_fragments: bool = False
    """With --mode segmentation: the segmenter without its object-level fragment merge."""
    candidates: tuple[Literal["search", "paper"], ...] = ("search",)
    """With --mode latency: DetectionConfig.candidates to time, each on the same frames
    (``--candidates search paper``: the candidate search beside the paper's grasp alone)."""


def _frames(args: BenchArgs, n_objects: int, n_frames: int) -> list[RGBDFrame]:
    frames: list[RGBDFrame] = []
    k = max(1, args.captures_per_scene)
    scene_i = 0
    while len(frames) < n_frames:
        seed = args.seed + 1000 * n_objects + scene_i
        scene_i += 1
        if args.source == "synthetic":
            from scenes.synthetic import make_scene

            frames.append(make_scene(seed, n_objects, noise_std=0.002).frame)
            continue
        from grasping.perception.scene_capture import capture_at_detection_pose

        try:
            cap = capture_at_detection_pose(seed, n_objects, graspable_only=True,
                                            x_range=(0.24, 0.56), y_range=(-0.21, 0.21))
        except InvalidInputError:  # this seed's objects do not fit in view: take the next
            continue
        try:
            frames.append(cap.frame)
            for _ in range(min(k, n_frames - len(frames))):
                frames.append(cap.camera.capture())  # type: ignore[attr-defined]
        finally:
            cap.close()
    return frames[:n_frames]


CATEGORIES = ("hardware", "ragdoll", "toy", "food", "household")


def grasp_trials(args: BenchArgs) -> int:
    """Attempt-centric success of the initial grasps per category, one object at a time."""
    from grasping.perception.scene_capture import capture_at_detection_pose, execute_topdown
    from teleograsp.core.errors import TeleograspError

    n = 2 if args.size == "smoke" else 10
    print(f"\ninitial grasps on the twin, one object at a time, {n} trials per category")
    print(f"{'category':>10} {'success':>8} {'attempts':>8}  objects (rise m)")
    total_ok = total = 0
    for ci, cat in enumerate(CATEGORIES):
        ok, names = 0, []
        for t in range(n):
            seed = args.seed + 100 * ci + t
            cap = capture_at_detection_pose(seed, 1, categories=(cat,), graspable_only=True,
                                            x_range=(0.3, 0.5), y_range=(-0.12, 0.12))
            try:
                result = detect(cap.frame, config=_config(args))
                name = cap.scene.object_names[0].split("_", 1)[1]  # type: ignore[attr-defined]
                if not result.grasps:
                    names.append(f"{name}(no grasp)")
                    continue
                try:
                    rise = execute_topdown(cap, result.grasps[0], object_index=0)
                except TeleograspError as e:
                    names.append(f"{name}(refused: {type(e).__name__})")
                    continue
                ok += rise > 0.10
                names.append(f"{name}({rise:.2f})")
            finally:
                cap.close()
        total_ok += ok
        total += n
        print(f"{cat:>10} {ok / n:8.2f} {n:8d}  {', '.join(names)}")
    print(f"{'all':>10} {total_ok / total:8.2f} {total:8d}")
    if args.clutter > 0:
        clutter_trials(args, 2 if args.size == "smoke" else 5)
    return 0


def clutter_trials(args: BenchArgs, n_scenes: int) -> None:
    """Clear cluttered scenes: detect, grasp the best object, lift, drop it off to the side,
    back to the detection pose, detect again; at most 2 attempts per object."""
    from grasping.perception.scene_capture import capture_at_detection_pose, execute_topdown
    from robots.xarm6.twin import detection_pose_joints
    from teleograsp.core.errors import TeleograspError
    from teleograsp.core.transforms import make_T, topdown_R

    attempts = successes = objects = cleared = 0
    for k in range(n_scenes):
        cap = capture_at_detection_pose(args.seed + 900 + k, args.clutter, graspable_only=True)
        arm, scene, camera = cap.arm, cap.scene, cap.camera
        try:
            n_obj = len(scene.object_names)  # type: ignore[attr-defined]
            objects += n_obj
            q_detect = detection_pose_joints(arm.kin)  # type: ignore[attr-defined]
            drop = make_T(topdown_R(0.0), [0.25, 0.45, 0.15])
            frame = cap.frame
            for _ in range(2 * n_obj):
                result = detect(frame, config=_config(args))
                if not result.grasps:
                    break
                attempts += 1
                try:
                    rise = execute_topdown(cap, result.grasps[0])
                except TeleograspError:
                    rise = 0.0
                successes += rise > 0.10
                try:  # the pick ends back at the detection pose holding the object
                    arm.move_cartesian([drop])  # type: ignore[attr-defined]
                    arm.set_gripper(C.GRIPPER_STROKE)  # type: ignore[attr-defined]
                    arm.move_to_joints(q_detect)  # type: ignore[attr-defined]
                except TeleograspError:
                    break
                frame = camera.capture()  # type: ignore[attr-defined]
            y = scene.object_positions()[:, 1]  # type: ignore[attr-defined]
            cleared += int(np.sum(y > 0.3))  # carried to the drop-off, out of view
        finally:
            cap.close()
    print(f"\ncluttered scenes: {n_scenes} x {args.clutter} objects: attempt-centric success "
          f"{successes / max(1, attempts):.2f} ({successes}/{attempts}); object-centric (carried "
          f"to the drop-off within 2 attempts per object) {cleared / max(1, objects):.2f} "
          f"({cleared}/{objects})")


def _config(args: BenchArgs, candidates: Literal["search", "paper"] = "search"
            ) -> DetectionConfig:
    return DetectionConfig(segmenter=GeometricSegmenterConfig(wall_slope=args.wall_slope),
                           candidates=candidates)


def segmentation_scores(args: BenchArgs) -> int:
    """Object-level scores of the default segmenter on tabletop scenes (1 to 8 objects): recall,
    mean IoU, the share of objects split into several masks and of masks covering two objects
    (ground truth read here only, :mod:`grasping.perception.scoring`)."""
    from grasping.perception.regions import FragmentParams
    from grasping.perception.scene_capture import capture_at_detection_pose
    from grasping.perception.scoring import InstanceScore, score_instances

    n_scenes = 8 if args.size == "smoke" else 40
    rng = np.random.default_rng(args.seed)
    scores: list[InstanceScore] = []
    t_seg: list[float] = []
    for k in range(n_scenes):
        n = 1 + k % 8
        cap = capture_at_detection_pose(args.seed + 500 + k, n, graspable_only=n > 4)
        try:
            cfg = _config(args)
            frag = None if args.no_fragments else FragmentParams()  # opt-in: measured here
            cfg = replace(cfg, segmenter=replace(cfg.segmenter, fragments=frag))
            result = detect(cap.frame, config=cfg)
            t_seg.append(result.timings["segmentation"])
            scores.append(score_instances(cap, [d.mask for d in result.detections], rng))
        finally:
            cap.close()
    sc = InstanceScore.concat(scores)
    names = [x.split("_", 1)[1] for x in sc.names]
    print(f"\nsegmentation vs ground truth, {n_scenes} scenes, {sc.ious.size} objects "
          f">= 50% visible, {sc.merged.size} masks")
    print(f"  recall (IoU > 0.5) {sc.recall:.3f}   mean IoU of found "
          f"{float(sc.ious[sc.ious > 0.5].mean()) if (sc.ious > 0.5).any() else 0.0:.3f}")
    print(f"  objects split into >= 2 masks {sc.split_fraction:.3f} "
          f"({int((sc.parts >= 2).sum())}/{sc.parts.size})   masks covering two objects "
          f"{sc.merged_fraction:.3f} ({int(sc.merged.sum())}/{sc.merged.size})   masks on no "
          f"object {int(sc.stray.sum())}/{sc.stray.size}")
    print(f"  segmentation median {1000 * float(np.median(t_seg)):.1f} ms")
    missed = sorted({nm for nm, v in zip(names, sc.ious) if v <= 0.5})
    split = sorted({f"{nm}({p})" for nm, p in zip(names, sc.parts) if p >= 2})
    print(f"  missed: {', '.join(missed) if missed else 'none'}")
    print(f"  split: {', '.join(split) if split else 'none'}")
    return 0


def main(argv: list[str] | None = None) -> int:
    args = tyro.cli(BenchArgs, args=argv)
    cv2.setNumThreads(1)
    if args.mode == "grasp":
        return grasp_trials(args)
    if args.mode == "segmentation":
        return segmentation_scores(args)
    try:
        import torch

        torch.set_num_threads(1)
    except ImportError:
        pass
    n_frames = 10 if args.size == "smoke" else 100
    rows = []
    for n in args.counts:
        t0 = time.perf_counter()
        frames = _frames(args, n, n_frames)
        t_capture = time.perf_counter() - t0
        for mode in args.candidates:
            cfg = _config(args, mode)
            detect(frames[0], config=cfg)  # warm caches (ray tables) outside the timing
            times = {s: [] for s in STAGES}
            cpu, dets, grasps = [], [], []
            for f in frames:
                c0 = time.thread_time()
                r = detect(f, config=cfg)
                cpu.append(time.thread_time() - c0)
                for s in STAGES:
                    times[s].append(r.timings[s])
                dets.append(len(r.detections))
                grasps.append(len(r.grasps))
            rows.append((n, mode, times, cpu, float(np.mean(dets)), float(np.mean(grasps)),
                         t_capture))
    print(f"\nperception latency, 640x480, {n_frames} frames per count, source={args.source}, "
          f"1 thread (ms)")
    print(f"{'objects':>7} {'candidates':>10} {'stage':>13} {'median':>8} {'p95':>8}")
    for n, mode, times, cpu, d, g, _ in rows:
        for s in STAGES:
            a = 1000.0 * np.asarray(times[s])
            print(f"{n:>7} {mode:>10} {s:>13} {np.median(a):8.2f} {np.percentile(a, 95):8.2f}")
        c = 1000.0 * np.asarray(cpu)
        print(f"{n:>7} {mode:>10} {'total (cpu)':>13} {np.median(c):8.2f} "
              f"{np.percentile(c, 95):8.2f}   detections/frame {d:.1f}, grasps/frame {g:.1f}")
    print("\n'total (cpu)' is this thread's CPU time: on a busy machine it is the figure to "
          "compare with the one-core budget (wall time also counts waiting for the core).")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
