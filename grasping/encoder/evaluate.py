"""Encoder evaluation: ``grasping eval-encoder``.

Retrieval on held-out object types: every query is a partial view of a held-out instance; the
library holds the complete sample and other partial views of every *other* instance of the
held-out types (the query's own instance is excluded, so a hit means "same kind of object", not
"same mesh"). Top-1 same-type and same-category accuracy for the encoder and, in the same run,
the two baselines that need no learning (``baselines.py``). Then the calibrated similarity
distributions per pair group with where t_r = 0.7 and t_l = 0.9 fall (numbers and a PNG), and
the encoding speed on one CPU thread.
"""

from __future__ import annotations

import json
import shlex
import sys
import time
from dataclasses import dataclass, replace
from pathlib import Path
from typing import TYPE_CHECKING, Literal

import numpy as np
import tyro
from numpy.typing import NDArray

from grasping.encoder.calibration import T_ROTATION, T_TRANSLATION, Calibration, fit_calibration
from grasping.encoder.config import DEFAULT_WEIGHTS
from grasping.encoder.shapeset import (
    DEFAULT_CACHE,
    ShapeSet,
    ShapeSetConfig,
    build_shapeset,
    config_for,
    ensure_shapeset,
)
from grasping.encoder.sources import all_types
from teleograsp.core.errors import InvalidInputError, TeleograspError

if TYPE_CHECKING:  # torch loads when an evaluation starts (a fast --help)
    from grasping.encoder.api import PointCloudEncoder

GROUPS = ("same instance", "same type", "same category", "different category")


def retrieval_sets(ss: ShapeSet, type_mask: NDArray[np.bool_], query_views: int,
                   library_views: int) -> tuple[NDArray[np.int64], NDArray[np.int64]]:
    """Cloud indices of queries (partial views) and library (complete + other partial views)."""
    q, lib = [], []
    sel = type_mask[ss.type_idx]
    for inst in np.unique(ss.instance_idx[sel]):
        idx = np.flatnonzero(ss.instance_idx == inst)
        partial = idx[ss.view_idx[idx] >= 0]
        complete = idx[ss.view_idx[idx] < 0]
        q += list(partial[:query_views])
        lib += list(complete) + list(partial[query_views:query_views + library_views])
    return np.array(q, np.int64), np.array(lib, np.int64)


def pair_groups(ss: ShapeSet, q: NDArray, lib: NDArray) -> NDArray[np.int64]:
    """(Q, L) group index into GROUPS."""
    cat = ss.category_idx
    same_inst = ss.instance_idx[q][:, None] == ss.instance_idx[lib][None]
    same_type = ss.type_idx[q][:, None] == ss.type_idx[lib][None]
    same_cat = cat[q][:, None] == cat[lib][None]
    return np.select([same_inst, same_type, same_cat], [0, 1, 2], default=3)


def top1_accuracy(sim: NDArray, ss: ShapeSet, q: NDArray, lib: NDArray) -> dict[str, float]:
    """Top-1 same-type / same-category accuracy, the query's own instance excluded."""
    s = np.where(ss.instance_idx[q][:, None] == ss.instance_idx[lib][None], -np.inf, sim)
    best = lib[np.argmax(s, axis=1)]
    cat = ss.category_idx
    return {"top1_type": float(np.mean(ss.type_idx[best] == ss.type_idx[q])),
            "top1_category": float(np.mean(cat[best] == cat[q]))}


def encoder_raw_sim(enc: PointCloudEncoder, ss: ShapeSet, q: NDArray,
                    lib: NDArray) -> NDArray[np.float64]:
    e = enc.embed(list(ss.points[np.concatenate([q, lib])]))
    return enc.raw_similarity_matrix(e[: len(q)], e[len(q):])


def train_type_top1(enc: PointCloudEncoder, ss: ShapeSet) -> float:
    """Top-1 same-type retrieval among *train* types (model selection without held-out data)."""
    q, lib = retrieval_sets(ss, ~ss.type_heldout, 1, 1)
    return top1_accuracy(encoder_raw_sim(enc, ss, q, lib), ss, q, lib)["top1_type"]


def fit_on_train_types(enc: PointCloudEncoder, ss: ShapeSet, query_views: int = 2,
                       library_views: int = 2, fpr_l: float = 0.01,
                       fpr_r: float = 0.05) -> Calibration:
    """Fit the calibration on pairs of train-type clouds (never the held-out types)."""
    q, lib = retrieval_sets(ss, ~ss.type_heldout, query_views, library_views)
    sim = encoder_raw_sim(enc, ss, q, lib)
    g = pair_groups(ss, q, lib)
    keep = g != 0
    return fit_calibration(sim[keep], (g <= 1)[keep], (g <= 2)[keep], fpr_l, fpr_r)


def distribution_numbers(sim_cal: NDArray, groups: NDArray) -> dict[str, dict[str, float]]:
    out = {}
    for gi, name in enumerate(GROUPS):
        s = sim_cal[groups == gi]
        if len(s) == 0:
            continue
        out[name] = {"pairs": int(len(s)), "mean": float(s.mean()),
                     "p10": float(np.quantile(s, .1)), "median": float(np.median(s)),
                     "p90": float(np.quantile(s, .9)),
                     "above_t_r": float(np.mean(s > T_ROTATION)),
                     "above_t_l": float(np.mean(s > T_TRANSLATION))}
    above_l, above_r = sim_cal > T_TRANSLATION, sim_cal > T_ROTATION
    out["precision"] = {
        "same_type_given_above_t_l": float(np.mean(groups[above_l] <= 1)) if above_l.any()
        else float("nan"),
        "same_category_given_above_t_r": float(np.mean(groups[above_r] <= 2)) if above_r.any()
        else float("nan")}
    return out


def plot_distributions(sim_cal: NDArray, groups: NDArray, path: Path, title: str) -> None:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, ax = plt.subplots(figsize=(7, 4))
    bins = np.linspace(-1, 1, 81).tolist()
    for gi, name in enumerate(GROUPS):
        s = sim_cal[groups == gi]
        if len(s):
            ax.hist(s, bins=bins, density=True, histtype="step", lw=1.5, label=f"{name} ({len(s)})")
    for t, lab in ((T_ROTATION, "t_r"), (T_TRANSLATION, "t_l")):
        ax.axvline(t, color="k", ls="--", lw=1)
        ax.text(t, ax.get_ylim()[1] * 0.95, f" {lab}={t}", fontsize=8)
    ax.set_xlabel("calibrated similarity index")
    ax.set_ylabel("density")
    ax.set_title(title, fontsize=9)
    ax.legend(fontsize=8, loc="upper left")
    fig.tight_layout()
    path.parent.mkdir(parents=True, exist_ok=True)
    fig.savefig(path, dpi=110)
    plt.close(fig)


def encoding_speed(enc: PointCloudEncoder, clouds: NDArray, repeats: int = 3) -> float:
    """Objects per second on one CPU thread (normalise + resample + forward), best of repeats."""
    import torch

    prev = torch.get_num_threads()
    torch.set_num_threads(1)
    try:
        enc.embed(list(clouds[:8]))
        best = np.inf
        for _ in range(repeats):
            t0 = time.perf_counter()
            enc.embed(list(clouds), batch_size=64)
            best = min(best, time.perf_counter() - t0)
    finally:
        torch.set_num_threads(prev)
    return len(clouds) / best


def evaluate(enc: PointCloudEncoder, ss: ShapeSet, query_views: int = 3, library_views: int = 2,
             baselines: bool = True, plot_path: Path | None = None) -> dict:
    """All figures of the evaluation as a dict (see the module docstring)."""
    q, lib = retrieval_sets(ss, ss.type_heldout, query_views, library_views)
    if len(q) == 0 or len(lib) == 0:
        raise InvalidInputError(
            f"the shape set gives {len(q)} queries and {len(lib)} library clouds for its "
            f"{int(ss.type_heldout.sum())} held-out types with --query-views {query_views} "
            f"--library-views {library_views}: nothing to retrieve")
    res: dict = {"queries": int(len(q)), "library": int(len(lib)),
                 "seen_in_training": bool(ss.meta.get("seen_in_training", False)),
                 "heldout_types": [n for n, h in zip(ss.type_names, ss.type_heldout) if h],
                 "chance_type": float(1.0 / max(ss.type_heldout.sum(), 1))}
    t0 = time.perf_counter()
    raw = encoder_raw_sim(enc, ss, q, lib)
    res["encoder"] = {**top1_accuracy(raw, ss, q, lib), "seconds": time.perf_counter() - t0}
    if baselines:
        from grasping.encoder.baselines import (
            chamfer_similarity,
            descriptor_similarity,
            prepared_batch,
        )

        pq = prepared_batch(ss.points[q], enc.points)
        pl = prepared_batch(ss.points[lib], enc.points)
        for name, fn in (("descriptor", descriptor_similarity), ("chamfer", chamfer_similarity)):
            t0 = time.perf_counter()
            s = fn(pq, pl)
            res[name] = {**top1_accuracy(s, ss, q, lib), "seconds": time.perf_counter() - t0}
    groups = pair_groups(ss, q, lib)
    cal = enc.calibration.apply(raw)
    res["calibration"] = enc.calibration.to_dict()
    res["distribution_calibrated"] = distribution_numbers(cal, groups)
    res["distribution_raw"] = distribution_numbers(raw, groups)
    if plot_path is not None:
        plot_distributions(cal, groups, plot_path, f"held-out types: {len(q)} partial-view "
                           f"queries x {len(lib)} library clouds")
        res["plot"] = str(plot_path)
    res["objects_per_s_1thread"] = encoding_speed(enc, ss.points[q[:256]])
    return res


def drop_trained_types(ss: ShapeSet, enc: PointCloudEncoder) -> ShapeSet:
    """Never score a held-out type the encoder trained on (a shape set rebuilt after the object
    library changed can split differently): such types are moved to the train side.

    When that leaves no held-out type at all (e.g. ``build-shapes --size smoke`` against the
    shipped weights, trained on the full set), the set's own split is kept and marked
    ``meta["seen_in_training"]``: the report then says its figures are not held-out ones."""
    trained = set(enc.meta.get("train_types", []))
    leaked = [n for n, h in zip(ss.type_names, ss.type_heldout) if h and n in trained]
    if leaked:
        held = ss.type_heldout & ~np.isin(np.array(ss.type_names), list(trained))
        if not held.any():
            print(f"note: every held-out type of this shape set ({len(leaked)}) was in the "
                  "encoder's training set: scoring them anyway, NOT a held-out figure")
            return replace(ss, meta={**ss.meta, "seen_in_training": True})
        print(f"note: {len(leaked)} held-out types were trained on, not scored: {leaked}")
        ss = replace(ss, type_heldout=held)
    return ss


def smoke_heldout_set(enc: PointCloudEncoder, n_types: int = 10) -> ShapeSet:
    """A small fresh build (3 instances x 3 views) of types the encoder never trained on."""
    trained = set(enc.meta.get("train_types", []))
    cfg = ShapeSetConfig.smoke()
    types = [t for t in all_types(ShapeSetConfig().n_random, cfg.seed) if t.name not in trained]
    types = types[:n_types]
    if len(types) < 2:
        raise InvalidInputError(f"only {len(types)} object types are not in the encoder's "
                                f"training set; nothing to evaluate")
    return build_shapeset(cfg, progress=False, types=types, heldout=np.ones(len(types), bool))


def format_report(res: dict) -> str:
    seen = (" (types the encoder trained on: NOT a held-out figure)"
            if res.get("seen_in_training") else "")
    lines = [f"retrieval on {len(res['heldout_types'])} held-out types{seen}: {res['queries']} "
             f"partial views vs {res['library']} library clouds (own instance excluded), chance "
             f"{res['chance_type']:.3f}",
             f"  {'method':<12} {'top1 type':>10} {'top1 cat':>10} {'seconds':>8}"]
    for m in ("encoder", "descriptor", "chamfer"):
        if m in res:
            r = res[m]
            lines.append(f"  {m:<12} {r['top1_type']:>10.3f} {r['top1_category']:>10.3f} "
                         f"{r['seconds']:>8.2f}")
    c = res["calibration"]
    lines.append(f"calibration: raw cosine {c['raw_r']:.3f} -> 0.7, {c['raw_l']:.3f} -> 0.9")
    lines.append(f"  {'pairs (calibrated)':<20} {'n':>7} {'mean':>6} {'p10':>6} {'med':>6} "
                 f"{'p90':>6} {'>t_r':>6} {'>t_l':>6}")
    for g in GROUPS:
        d = res["distribution_calibrated"].get(g)
        if d:
            lines.append(f"  {g:<20} {d['pairs']:>7} {d['mean']:>6.3f} {d['p10']:>6.3f} "
                         f"{d['median']:>6.3f} {d['p90']:>6.3f} {d['above_t_r']:>6.3f} "
                         f"{d['above_t_l']:>6.3f}")
    p = res["distribution_calibrated"]["precision"]
    lines.append(f"  P(same type | s > t_l) = {p['same_type_given_above_t_l']:.3f}   "
                 f"P(same category | s > t_r) = {p['same_category_given_above_t_r']:.3f}")
    lines.append(f"encoding speed: {res['objects_per_s_1thread']:.0f} objects/s on 1 CPU thread")
    if "plot" in res:
        lines.append(f"plot: {res['plot']}")
    return "\n".join(lines)


@dataclass
class EvalArgs:
    """Evaluate the contrastive encoder on held-out object types."""

    size: Literal["full", "smoke"] = "full"  # smoke: a small fresh set of unseen types
    weights: Path = DEFAULT_WEIGHTS  # encoder weights (.pt beside its .json)
    shapes: Path | None = None  # a shape-set .npz; default: the cached set for --size
    out_dir: Path = DEFAULT_CACHE.parent / "eval"  # report JSON and similarity plot
    query_views: int = 3  # partial views per instance used as queries
    library_views: int = 2  # further partial views per instance in the library
    baselines: bool = True  # also score the descriptor and Chamfer baselines
    threads: int = 1  # torch CPU threads
    fit_calibration: bool = False  # refit on train types and write it into the weights' JSON
    fpr_l: float = 0.01  # different-type pairs allowed above t_l = 0.9 when refitting
    fpr_r: float = 0.05  # different-category pairs allowed above t_r = 0.7 when refitting


def main(argv: list[str] | None = None) -> int:
    argv = sys.argv[1:] if argv is None else list(argv)
    return execute(tyro.cli(EvalArgs, args=argv, prog="grasping eval-encoder"), argv)


def execute(args: EvalArgs, argv: list[str]) -> int:
    """Run ``grasping eval-encoder`` on parsed arguments; ``argv`` (its own arguments, after
    the subcommand word) is what ``--fit-calibration`` records as the calibration command."""
    try:
        return _run(args, argv)
    except TeleograspError as e:
        print(f"grasping eval-encoder: error: {e}", file=sys.stderr)
        return 2


def _run(args: EvalArgs, argv: list[str]) -> int:
    import torch

    from grasping.encoder.api import load_encoder
    from grasping.encoder.weights import meta_path as weights_meta_path
    from grasping.encoder.weights import read_meta
    from teleograsp.core.files import write_atomic

    torch.set_num_threads(args.threads)
    enc = load_encoder(args.weights)
    if args.shapes:
        ss = ShapeSet.load(args.shapes)
    elif args.size == "smoke":
        ss = smoke_heldout_set(enc)
        args.query_views, args.library_views = 2, 1
    else:
        ss = ensure_shapeset(config_for(args.size))[0]
    ss = drop_trained_types(ss, enc)
    if args.fit_calibration and ss.type_heldout.all():
        raise InvalidInputError("--fit-calibration needs train types in the shape set (use "
                                "--size full or a full --shapes file)")
    if args.fit_calibration:
        enc.calibration = fit_on_train_types(enc, ss, fpr_l=args.fpr_l, fpr_r=args.fpr_r)
        meta_path = weights_meta_path(args.weights)
        meta = read_meta(args.weights, "encoder weights")
        meta.setdefault("evaluation_at_training", meta.get("evaluation"))
        meta["calibration"] = enc.calibration.to_dict()
        meta["calibration_command"] = shlex.join(["grasping", "eval-encoder", *(argv or [])])
    res = evaluate(enc, ss, args.query_views, args.library_views, args.baselines,
                   args.out_dir / f"similarity_{args.size}.png")
    print(format_report(res))
    if args.fit_calibration:
        meta["evaluation"] = res
        write_atomic(meta_path, json.dumps(meta, indent=1, default=str).encode())
        print(f"calibration written to {meta_path}")
    args.out_dir.mkdir(parents=True, exist_ok=True)
    (args.out_dir / f"eval_{args.size}.json").write_text(json.dumps(res, indent=1))
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
