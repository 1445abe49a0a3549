"""``grasping`` command: one entry point, a subcommand per stage (VGN-style stages on disk).

    grasping detect          RGB-D frame (or scene seed) -> grasps as JSON + overlay image
    grasping build-shapes    build the contrastive pre-training shape set (cached on disk)
    grasping train-encoder   SimCLR training of the point-cloud encoder
    grasping eval-encoder    retrieval / similarity evaluation of the encoder
    grasping demos           list, remove or export (robomimic HDF5) a demonstration library
    grasping bench           the simulated benchmark (the paper's three tables)

Each subcommand is a tyro CLI of its own: ``grasping SUBCOMMAND --help``.
"""

from __future__ import annotations

import importlib
import os
import sys

SUBCOMMANDS: dict[str, tuple[str, str]] = {
    "detect": ("grasping.perception.cli", "Detect objects and propose initial 4-DoF grasps."),
    "build-shapes": ("grasping.encoder.shapeset", "Build the pre-training shape set."),
    "train-encoder": ("grasping.encoder.train", "Train the contrastive point-cloud encoder."),
    "eval-encoder": ("grasping.encoder.evaluate", "Evaluate the encoder (retrieval, similarity)."),
    "demos": ("grasping.demos.cli", "List, remove or export a demonstration library."),
    "bench": ("teleograsp.bench.cli", "Run the simulated benchmark."),
}


def _usage() -> str:
    lines = ["usage: grasping SUBCOMMAND [options]", "", "subcommands:"]
    lines += [f"  {name:<15} {doc}" for name, (_, doc) in SUBCOMMANDS.items()]
    return "\n".join(lines)


def main(argv: list[str] | None = None) -> int:
    args = sys.argv[1:] if argv is None else list(argv)
    if not args or args[0] in ("-h", "--help"):
        print(_usage())
        return 0
    name, rest = args[0], args[1:]
    if name not in SUBCOMMANDS:
        print(f"grasping: unknown subcommand {name!r}\n\n{_usage()}", file=sys.stderr)
        return 2
    from teleograsp.core.display import use_egl_without_display

    use_egl_without_display()
    module = importlib.import_module(SUBCOMMANDS[name][0])
    try:
        result = module.main(rest)
    except KeyboardInterrupt:
        return 130
    except Exception as e:  # the last edge: a message, not a traceback (unless asked for)
        if os.environ.get("TELEOGRASP_TRACEBACK"):
            raise
        from teleograsp.core.text import printable

        print(f"grasping {name}: error: {printable(type(e).__name__)}: {printable(e, 600)} "
              "(set TELEOGRASP_TRACEBACK=1 for the traceback)", file=sys.stderr)
        return 1
    return int(result or 0)


if __name__ == "__main__":
    raise SystemExit(main())
