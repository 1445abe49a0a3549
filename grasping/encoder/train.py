"""SimCLR training of the point-cloud encoder: ``grasping train-encoder``.

Each step draws ``batch_size`` distinct train-type instances; each gives two clouds (the same
cloud twice with probability ``p_same_cloud``, as the paper's SimCLR, else two different views of
the instance, which teaches partial views to match), each augmented independently
(``augment.py``). NT-Xent over the 2N projections, temperature 0.1. Checkpoints every epoch
(``last.pt`` in ``out_dir``, with optimiser and RNG state); ``--resume`` continues from it. At the
end: the calibration fitted on train types, the held-out evaluation, and ``encoder.pt`` +
``encoder.json`` (model config, calibration, this exact command and config, metrics) in
``out_dir``, ready to copy to ``grasping/encoder/weights/``.
"""

from __future__ import annotations

import json
import math
import shlex
import sys
import time
from dataclasses import asdict, dataclass, field
from pathlib import Path
from typing import TYPE_CHECKING, Literal

import numpy as np
import tyro
from tqdm import tqdm

from grasping.encoder.augment import AugmentConfig, augment
from grasping.encoder.config import ModelConfig
from grasping.encoder.shapeset import DEFAULT_CACHE, ShapeSet, config_for, ensure_shapeset
from teleograsp.core.errors import InvalidInputError, ModelWeightsError

if TYPE_CHECKING:  # torch loads when training starts (a fast --help)
    import torch

    from grasping.encoder.api import PointCloudEncoder
    from grasping.encoder.model import ContrastiveModel


@dataclass
class TrainConfig:
    """SimCLR training of the contrastive point-cloud encoder."""

    seed: int = 0  # seeds the model, the augmentations and the batches
    epochs: int = 10  # passes over the train clouds
    batch_size: int = 64  # clouds per batch (2x as many augmented views in the loss)
    lr: float = 1e-3  # peak learning rate of the one-cycle schedule (AdamW)
    weight_decay: float = 1e-6  # AdamW weight decay
    temperature: float = 0.1  # NT-Xent temperature (the paper: 0.1)
    points: int = 512  # points per cloud fed to the encoder
    threads: int = 1  # measured: 1 thread is 4x faster than 2 on this shared 2-core machine
    p_same_cloud: float = 0.25  # chance both views of a pair come from one cloud (else two views)
    steps_per_epoch: int | None = None  # default: train clouds / batch size
    max_minutes: float | None = None  # stop early (still evaluating) after this long
    stop_after: int | None = None  # end this invocation after N epochs (resume continues)
    embed_from: Literal["h", "z", "auto"] = "auto"  # auto: the better on train-type retrieval
    canonical: bool = True  # principal-axes input frame (augment.canonicalize)
    shapes: Literal["full", "smoke"] = "full"  # which cached shape set (build-shapes --size)
    shapes_path: Path | None = None  # a shape-set .npz instead of the cached one for --shapes
    out_dir: Path = DEFAULT_CACHE.parent / "encoder_run"  # checkpoints, weights, metadata
    resume: bool = False  # continue from the checkpoint in --out-dir
    evaluate: bool = True  # evaluate held-out retrieval after training
    progress: bool = True  # show a progress bar
    model: ModelConfig = field(default_factory=ModelConfig)
    augment: AugmentConfig = field(default_factory=AugmentConfig)


class PairSampler:
    """Draws positive pairs of augmented clouds from the train types of a shape set."""

    def __init__(self, ss: ShapeSet, cfg: TrainConfig) -> None:
        train = ~ss.heldout
        self.ss = ss.subset(train)
        self.cfg = cfg
        self.instances = np.unique(self.ss.instance_idx)
        self.by_instance = {int(i): np.flatnonzero(self.ss.instance_idx == i)
                            for i in self.instances}
        if len(self.instances) < 2:
            raise InvalidInputError(f"need >= 2 train instances, got {len(self.instances)}")

    def batch(self, rng: np.random.Generator) -> tuple[torch.Tensor, torch.Tensor]:
        import torch

        n = min(self.cfg.batch_size, len(self.instances))
        inst = rng.choice(self.instances, n, replace=False)
        a, b = [], []
        for i in inst:
            clouds = self.by_instance[int(i)]
            if rng.random() < self.cfg.p_same_cloud or len(clouds) < 2:
                ia = ib = rng.choice(clouds)
            else:
                ia, ib = rng.choice(clouds, 2, replace=False)
            for out, j in ((a, ia), (b, ib)):
                out.append(augment(self.ss.points[j], self.cfg.points, rng, self.cfg.augment,
                                   self.cfg.canonical))
        return torch.from_numpy(np.stack(a)), torch.from_numpy(np.stack(b))


def _save_checkpoint(path: Path, model: ContrastiveModel, opt: torch.optim.Optimizer,
                     sched: torch.optim.lr_scheduler.LRScheduler, epoch: int,
                     rng: np.random.Generator, history: list[dict]) -> None:
    import torch

    tmp = path.with_suffix(".tmp")
    torch.save({"model": model.state_dict(), "opt": opt.state_dict(),
                "sched": sched.state_dict(), "epoch": epoch,
                "rng": json.dumps(rng.bit_generator.state), "torch_rng": torch.get_rng_state(),
                "history": json.dumps(history)}, tmp)
    tmp.replace(path)


def command_line() -> str:
    if Path(sys.argv[0]).name in ("grasping", "cli.py"):
        return shlex.join(["grasping", "train-encoder", *sys.argv[2:]])
    if Path(sys.argv[0]).name == "train.py":
        return shlex.join(["python", "-m", "grasping.encoder.train", *sys.argv[1:]])
    return shlex.join(sys.argv)


def train(cfg: TrainConfig) -> tuple[PointCloudEncoder, dict]:
    """Train (or resume) and return the encoder and the run's metadata."""
    import torch

    from grasping.encoder.api import PointCloudEncoder
    from grasping.encoder.loss import nt_xent
    from grasping.encoder.model import ContrastiveModel, count_parameters
    from grasping.encoder.weights import read_state, save_weights

    torch.set_num_threads(cfg.threads)
    torch.manual_seed(cfg.seed)
    ss, ss_path = (ShapeSet.load(cfg.shapes_path), cfg.shapes_path) if cfg.shapes_path \
        else ensure_shapeset(config_for(cfg.shapes), progress=cfg.progress)
    sampler = PairSampler(ss, cfg)
    model = ContrastiveModel(cfg.model)
    opt = torch.optim.AdamW(model.parameters(), lr=cfg.lr, weight_decay=cfg.weight_decay)
    steps = cfg.steps_per_epoch or max(1, math.ceil(len(sampler.ss.points) / cfg.batch_size))
    sched = torch.optim.lr_scheduler.OneCycleLR(opt, max_lr=cfg.lr, total_steps=steps *
                                                cfg.epochs, pct_start=0.05)
    rng = np.random.default_rng(cfg.seed)
    cfg.out_dir.mkdir(parents=True, exist_ok=True)
    ckpt = cfg.out_dir / "last.pt"
    start, history = 0, []
    if cfg.resume and ckpt.exists():
        state = read_state(ckpt, "training checkpoint")
        try:
            total = int(state["sched"]["total_steps"])
        except (KeyError, TypeError, ValueError) as exc:
            raise ModelWeightsError(f"training checkpoint {ckpt}: no schedule ({exc})") from exc
        if total != steps * cfg.epochs:
            raise InvalidInputError(f"--resume needs the run's schedule: {ckpt} was made for "
                                    f"{total} steps, this config has "
                                    f"{steps * cfg.epochs} (epochs x steps per epoch)")
        try:
            model.load_state_dict(state["model"])
            opt.load_state_dict(state["opt"])
            sched.load_state_dict(state["sched"])
            rng.bit_generator.state = json.loads(state["rng"])
            torch.set_rng_state(state["torch_rng"])
            start, history = int(state["epoch"]), json.loads(state["history"])
        except (KeyError, TypeError, ValueError, RuntimeError) as exc:
            raise ModelWeightsError(f"training checkpoint {ckpt} does not match this run: "
                                    f"{exc}") from exc
    t_start = time.perf_counter() - sum(h["seconds"] for h in history)
    stopped_early = False
    for epoch in range(start, cfg.epochs):
        model.train()
        t0, losses = time.perf_counter(), []
        bar = tqdm(range(steps), desc=f"epoch {epoch + 1}/{cfg.epochs}", disable=not cfg.progress,
                   leave=False)
        for _ in bar:
            xa, xb = sampler.batch(rng)
            _, z = model(torch.cat([xa, xb]))
            loss = nt_xent(z[: len(xa)], z[len(xa):], cfg.temperature)
            opt.zero_grad()
            loss.backward()
            opt.step()
            sched.step()
            losses.append(loss.item())
            bar.set_postfix(loss=f"{losses[-1]:.3f}")
        history.append({"epoch": epoch + 1, "loss": float(np.mean(losses)),
                        "seconds": time.perf_counter() - t0})
        if cfg.progress:
            print(f"epoch {epoch + 1}: loss {history[-1]['loss']:.4f} "
                  f"({history[-1]['seconds']:.1f} s)", flush=True)
        _save_checkpoint(ckpt, model, opt, sched, epoch + 1, rng, history)
        if cfg.stop_after and epoch + 1 - start >= cfg.stop_after:
            break
        if cfg.max_minutes and time.perf_counter() - t_start > 60 * cfg.max_minutes:
            stopped_early = True
            break
    train_types = [n for n, h in zip(ss.type_names, ss.type_heldout) if not h]
    meta = {"model": asdict(cfg.model), "points": cfg.points, "canonical": cfg.canonical,
            "train_config": json.loads(json.dumps(asdict(cfg), default=str)),
            "command": command_line(), "shapeset": {"path": str(ss_path), **ss.meta},
            "train_types": train_types, "parameters": count_parameters(model),
            "train_seconds": round(time.perf_counter() - t_start, 1),
            "epochs_done": history[-1]["epoch"] if history else 0,
            "stopped_early": stopped_early, "history": history}
    enc = PointCloudEncoder(model, cfg.points, "h", meta=meta, canonical=cfg.canonical)
    if cfg.embed_from == "auto":
        from grasping.encoder.evaluate import train_type_top1

        scores = {}
        for ef in ("h", "z"):
            enc.embed_from = ef
            scores[ef] = train_type_top1(enc, ss)
        enc.embed_from = max(scores, key=lambda k: scores[k])
        meta["embed_from_scores_train_types"] = scores
    else:
        enc.embed_from = cfg.embed_from
    meta["embed_from"] = enc.embed_from
    if cfg.evaluate:
        from grasping.encoder.evaluate import evaluate, fit_on_train_types, format_report

        enc.calibration = fit_on_train_types(enc, ss)
        meta["calibration"] = enc.calibration.to_dict()
        res = evaluate(enc, ss, plot_path=cfg.out_dir / "similarity.png")
        meta["evaluation"] = res
        print(format_report(res))
    save_weights(model, cfg.out_dir / "encoder.pt", meta)
    return enc, meta


def main(argv: list[str] | None = None) -> int:
    cfg = tyro.cli(TrainConfig, args=argv, prog="grasping train-encoder")
    train(cfg)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
