"""``grasping`` command: one entry point, a tyro subcommand per stage (VGN-style stages on disk).

    grasping detect          RGB-D frame (or scene seed) -> grasps as JSON + overlay image
    grasping build-shapes    build the contrastive pre-training shape set (cached on disk)
    grasping train-encoder   SimCLR training of the point-cloud encoder
    grasping eval-encoder    retrieval / similarity evaluation of the encoder
    grasping demos           list, remove or export (robomimic HDF5) a demonstration library
    grasping bench           the simulated benchmark (the paper's three tables): its own
                             subcommands normal, demos, ablation, all (the default), report

Every stage's config dataclass is its subcommand (``grasping SUBCOMMAND --help``); each module
keeps its own ``main(argv)`` too (``python -m grasping.perception.cli ...``).
"""

from __future__ import annotations

import os
import sys
from typing import Annotated, Any, Union

import tyro

SUBCOMMANDS: dict[str, str] = {
    "detect": "Detect objects and propose initial 4-DoF grasps.",
    "build-shapes": "Build the pre-training shape set.",
    "train-encoder": "Train the contrastive point-cloud encoder.",
    "eval-encoder": "Evaluate the encoder (retrieval, similarity).",
    "demos": "List, remove or export a demonstration library.",
    "bench": "Run the simulated benchmark (subcommands normal, demos, ablation, all, report).",
}


def command_type() -> Any:
    """The tyro union of every subcommand's config (imported here, after the display setup:
    the stages' modules import MuJoCo)."""
    from grasping.demos.cli import Config as DemosConfig
    from grasping.encoder.evaluate import EvalArgs
    from grasping.encoder.shapeset import BuildArgs
    from grasping.encoder.train import TrainConfig
    from grasping.perception.cli import DetectArgs
    from teleograsp.bench.cli import Bench

    def sub(name: str, **kw: Any) -> Any:
        return tyro.conf.subcommand(name, description=SUBCOMMANDS[name], **kw)

    return Union[  # noqa: UP007 (built at run time from the imported configs)
        Annotated[DetectArgs, sub("detect")],
        Annotated[BuildArgs, sub("build-shapes")],
        Annotated[TrainConfig, sub("train-encoder")],
        Annotated[EvalArgs, sub("eval-encoder")],
        Annotated[DemosConfig, sub("demos")],
        Annotated[Bench, sub("bench")],
    ]


def parse(args: list[str]) -> Any:
    """Parse a ``grasping`` command line into its subcommand's config (``grasping bench ...``:
    a ``teleograsp.bench.cli.Bench`` holding the experiment's ``BenchConfig``)."""
    from teleograsp.bench.cli import bench_args

    if args and args[0] == "bench":
        args = ["bench", *bench_args(args[1:])]
    return tyro.cli(command_type(), args=args, prog="grasping",
                    description="teleograsp's stages: perception, the encoder, demonstrations, "
                    "the benchmark.")


def execute(cfg: Any, rest: list[str]) -> int:
    """Run a parsed subcommand; ``rest`` is the command line after the subcommand word (the
    benchmark and ``eval-encoder --fit-calibration`` quote it)."""
    from grasping.demos import cli as demos_cli
    from grasping.encoder import evaluate, shapeset, train
    from grasping.perception import cli as detect_cli
    from teleograsp.bench import cli as bench_cli

    if isinstance(cfg, detect_cli.DetectArgs):
        return detect_cli.execute(cfg)
    if isinstance(cfg, shapeset.BuildArgs):
        return shapeset.execute(cfg)
    if isinstance(cfg, train.TrainConfig):
        train.train(cfg)
        return 0
    if isinstance(cfg, evaluate.EvalArgs):
        return evaluate.execute(cfg, rest)
    if isinstance(cfg, demos_cli.Config):
        return demos_cli.run(cfg)
    if isinstance(cfg, bench_cli.Bench):
        return bench_cli.execute(cfg.command, rest)
    raise TypeError(f"grasping: no stage runs a {type(cfg).__name__}")


def main(argv: list[str] | None = None) -> int:
    args = sys.argv[1:] if argv is None else list(argv)
    from teleograsp.core.display import use_egl_without_display

    use_egl_without_display()
    if not args:  # a bare `grasping` prints the subcommands, as it always did
        try:
            parse(["--help"])
        except SystemExit:
            pass
        return 0
    name = args[0] if args and not args[0].startswith("-") else "grasping"
    try:
        cfg = parse(args)
        result = execute(cfg, args[1:])
    except KeyboardInterrupt:
        return 130
    except Exception as e:  # the last edge: a message, not a traceback (unless asked for)
        if os.environ.get("TELEOGRASP_TRACEBACK"):
            raise
        from teleograsp.core.text import printable

        print(f"grasping {printable(name, 40)}: error: {printable(type(e).__name__)}: "
              f"{printable(e, 600)} (set TELEOGRASP_TRACEBACK=1 for the traceback)",
              file=sys.stderr)
        return 1
    return int(result or 0)


if __name__ == "__main__":
    raise SystemExit(main())
