"""``grasping detect``: one RGB-D frame -> initial grasps as JSON, plus an overlay PNG.

Examples::

    grasping detect --frame capture.npz
    grasping detect --frame rgb.png --depth depth.png --camera camera.json --overlay out.png
    grasping detect --scene-seed 3 --num-objects 6          # the MuJoCo twin's wrist camera
    grasping detect --synthetic-seed 3 --num-objects 6      # primitive test scene, no robot
"""

from __future__ import annotations

import json
import os
import sys
import tempfile
from dataclasses import dataclass
from pathlib import Path

import numpy as np
import tyro

from grasping.perception.detect import DetectionConfig, detect
from grasping.perception.frame_io import load_frame
from grasping.perception.overlay import check_image_path, save_overlay
from grasping.perception.segmentation import Segmenter
from teleograsp.core.errors import InvalidInputError, TeleograspError
from teleograsp.core.frame import RGBDFrame
from teleograsp.core.text import printable

MAX_DEPTH_M = 10.0
"""A median valid depth beyond this (m) is taken for millimetres (a tabletop camera sees
less than a metre; a D435i reaches 10 m at most)."""
MAX_OBJECTS = 50


@dataclass
class DetectArgs:
    """Detect objects in one RGB-D frame and propose initial 4-DoF grasps.

    Give exactly one source: ``--frame`` (an .npz, or a colour PNG with ``--depth`` and
    ``--camera``), ``--scene-seed`` or ``--synthetic-seed``.
    """

    frame: Path | None = None
    """A frame file: .npz (RGBDFrame.save_npz) or a colour PNG."""
    depth: Path | None = None
    """16-bit depth PNG in millimetres (with a PNG --frame)."""
    camera: Path | None = None
    """Camera JSON: intrinsics, T_world_camera, depth_scale (with a PNG --frame)."""
    scene_seed: int | None = None
    """Build a TabletopScene with this seed, move the arm to the detection pose, capture."""
    synthetic_seed: int | None = None
    """Render the primitive synthetic tabletop with this seed (no robot)."""
    num_objects: int = 5
    """Objects in a generated scene."""
    noise: bool = True
    """Depth noise in a generated scene."""
    overlay: Path | None = None
    """Overlay PNG to write (default: beside --frame, or in the temp folder)."""
    output: Path | None = None
    """Write the JSON here instead of printing it."""
    save_frame: Path | None = None
    """Also save the frame used as .npz (handy with generated scenes)."""
    fastsam_weights: Path | None = None
    """Use FastSAM with these weights (needs the 'fastsam' extra) instead of the geometric
    segmenter."""


def _check_args(args: DetectArgs) -> None:
    """Everything about the arguments that can be checked before any work."""
    sources = [args.frame is not None, args.scene_seed is not None,
               args.synthetic_seed is not None]
    if sum(sources) != 1:
        raise TeleograspError("give exactly one of --frame, --scene-seed, --synthetic-seed")
    for name in ("scene_seed", "synthetic_seed"):
        v = getattr(args, name)
        if v is not None and not 0 <= v < 2**63:
            raise InvalidInputError(f"--{name.replace('_', '-')} must be a non-negative "
                                    f"integer, got {v}")
    if not 1 <= args.num_objects <= MAX_OBJECTS:
        raise InvalidInputError(f"--num-objects must be 1..{MAX_OBJECTS}, got {args.num_objects}")
    if args.overlay is not None:
        check_image_path(args.overlay)
    for flag, path, suffix in (("--output", args.output, None),
                               ("--save-frame", args.save_frame, ".npz")):
        if path is None:
            continue
        if path.is_dir():
            raise InvalidInputError(f"{flag} {path}: is a folder; give a file name")
        if not path.parent.is_dir():
            raise InvalidInputError(f"{flag} {path}: the folder {path.parent} does not exist "
                                    "(it is not created)")
        if not os.access(path.parent, os.W_OK):
            raise InvalidInputError(f"{flag} {path}: the folder {path.parent} is not writable")
        if suffix is not None and path.suffix.lower() != suffix:
            raise InvalidInputError(f"{flag} {path}: give a file name ending in {suffix}")


def check_depth_units(frame: RGBDFrame, source: str) -> None:
    """Refuse depth that looks like millimetres (frames carry metres).

    Raises:
        InvalidInputError: the median valid depth is beyond :data:`MAX_DEPTH_M`.
    """
    d = frame.depth[np.isfinite(frame.depth) & (frame.depth > 0)]
    if d.size and float(np.median(d)) > MAX_DEPTH_M:
        raise InvalidInputError(
            f"{source}: the depth looks like millimetres (median {float(np.median(d)):.1f}); "
            "frames carry metres: divide by 1000, or give a 16-bit PNG with --depth and the "
            "camera JSON's depth_scale")


def _frame_from(args: DetectArgs) -> tuple[RGBDFrame, str]:
    _check_args(args)
    if args.frame is not None:
        frame = load_frame(args.frame, args.depth, args.camera)
        check_depth_units(frame, str(args.depth or args.frame))
        return frame, args.frame.stem
    if args.scene_seed is not None:
        from grasping.perception.scene_capture import capture_detection_frame

        frame = capture_detection_frame(args.scene_seed, args.num_objects, noise=args.noise)
        return frame, f"scene{args.scene_seed}"
    from scenes.synthetic import make_scene

    assert args.synthetic_seed is not None
    scene = make_scene(args.synthetic_seed, args.num_objects,
                       noise_std=0.002 if args.noise else 0.0)
    return scene.frame, f"synthetic{args.synthetic_seed}"


def run(args: DetectArgs) -> dict:
    """Run detection as the CLI does; returns the JSON-ready result."""
    frame, name = _frame_from(args)
    if args.save_frame is not None:
        frame.save_npz(args.save_frame)
    segmenter: Segmenter | None = None
    if args.fastsam_weights is not None:
        from grasping.perception.fastsam import FastSAMConfig, FastSAMSegmenter

        segmenter = FastSAMSegmenter(FastSAMConfig(args.fastsam_weights))
    result = detect(frame, segmenter, DetectionConfig())
    overlay = args.overlay
    if overlay is None:
        folder = args.frame.parent if args.frame is not None else Path(tempfile.gettempdir())
        if not os.access(folder, os.W_OK):
            folder = Path(tempfile.gettempdir())
        overlay = folder / f"{name}_detect_overlay.png"
    save_overlay(overlay, frame, result)
    out = result.to_dict()
    out["grasps"] = [g.to_dict() for g in result.grasps]
    out["overlay"] = str(overlay)
    return out


def main(argv: list[str] | None = None) -> int:
    return execute(tyro.cli(DetectArgs, args=argv, prog="grasping detect"))


def execute(args: DetectArgs) -> int:
    """Run ``grasping detect`` on parsed arguments: the JSON on stdout (or ``--output``);
    bad input is a one-line message and exit 2."""
    try:
        out = run(args)
        text = json.dumps(out, indent=1)
        if args.output is not None:
            try:
                args.output.write_text(text)
            except OSError as e:
                raise InvalidInputError(f"--output {args.output}: cannot write it "
                                        f"({e.strerror})") from None
        else:
            print(text)
    except TeleograspError as e:
        print(f"grasping detect: error: {printable(e, 600)}", file=sys.stderr)
        return 2
    except OSError as e:  # a file vanished or a disk filled up meanwhile
        print(f"grasping detect: error: {printable(e, 600)}", file=sys.stderr)
        return 2
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
