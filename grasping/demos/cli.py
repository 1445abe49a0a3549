"""``grasping demos``: look after a demonstration library folder.

    grasping demos list ~/demos                 one line per demonstration, problems reported
    grasping demos remove ~/demos DEMO_ID
    grasping demos export ~/demos demos.hdf5    robomimic-layout HDF5 (needs h5py)
    grasping demos export ~/demos out_dir --format lerobot [--fps 10]   LeRobot v2.1 folder
"""

from __future__ import annotations

import sys
from dataclasses import dataclass
from pathlib import Path
from typing import Annotated, Literal

import tyro

from grasping.demos.library import DemoLibrary
from teleograsp.core.errors import TeleograspError
from teleograsp.core.text import printable


@dataclass(frozen=True)
class Config:
    """Demonstration library maintenance."""

    action: Annotated[Literal["list", "remove", "export"], tyro.conf.Positional]
    """list the demonstrations, remove one, or export them all."""
    library: Annotated[Path, tyro.conf.Positional]
    """the library folder."""
    target: Annotated[str | None, tyro.conf.Positional] = None
    """demo id (remove) or output file / folder (export)."""
    format: Literal["robomimic", "lerobot"] = "robomimic"
    """export: robomimic HDF5 (h5py) or a LeRobot dataset folder (pyarrow)."""
    fps: float = 10.0
    """export --format lerobot: nominal frames per second (one frame per waypoint)."""


def run(cfg: Config) -> int:
    """Run one action; every failure is a one-line message (file and problem) and exit 1.
    ``list`` and ``export`` open the library read-only: they never write into it."""
    lib: DemoLibrary | None = None
    try:
        if not cfg.library.is_dir():
            raise TeleograspError(f"{printable(cfg.library)}: no such library folder")
        lib = DemoLibrary(cfg.library, read_only=cfg.action != "remove")
        if cfg.action == "list":
            for d in lib:
                print(f"{d.demo_id}  {printable(d.label, 40):<24} {d.num_waypoints:2d} "
                      f"waypoints  {printable(d.operator, 60)}  "
                      f"frame={'yes' if d.frame is not None else 'no'}")
            print(f"{plural(len(lib), 'demonstration')}, labels "
                  f"[{', '.join(printable(x, 40) for x in lib.labels())}]")
        elif cfg.action == "remove":
            if not cfg.target:
                raise TeleograspError("remove needs a demo id")
            lib.remove(cfg.target)
            print(f"removed {printable(cfg.target)}")
        else:
            from grasping.demos.export import export_lerobot, export_robomimic

            if not cfg.target:
                raise TeleograspError("export needs an output file (or folder, for lerobot)")
            if cfg.format == "lerobot":
                print(f"wrote {printable(export_lerobot(lib, cfg.target, fps=cfg.fps))}")
            else:
                print(f"wrote {printable(export_robomimic(lib, cfg.target))}")
        return 0
    except (TeleograspError, OSError) as e:
        print(f"grasping demos: {printable(e, 400)}", file=sys.stderr)
        return 1
    finally:
        for path, msg in lib.problems if lib is not None else []:
            print(f"skipped {printable(path)}: {printable(msg, 400)}", file=sys.stderr)


def plural(n: int, noun: str) -> str:
    """'1 demonstration', '2 demonstrations'."""
    return f"{n} {noun}{'' if n == 1 else 's'}"


def main(argv: list[str] | None = None) -> int:
    return run(tyro.cli(Config, args=argv, prog="grasping demos"))


if __name__ == "__main__":
    raise SystemExit(main())
