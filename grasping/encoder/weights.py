"""The one loader (and saver) of the project's network weights: a ``.pt`` state dict beside a
``.json`` sidecar that says how to build the network (its config, calibration, provenance).

    enc = load_weights(path, build, what="encoder weights", remedy="train them with ...")

``build(meta)`` makes the (untrained) encoder from the sidecar, anything with a ``model``
(``torch.nn.Module``); the state dict is then loaded into ``enc.model``. Every way a file can be
wrong (missing, not JSON, a field missing or malformed, not a weights file, weights of another
network) raises :class:`~teleograsp.core.errors.ModelWeightsError` naming the file. Users: the
shipped point-cloud encoder (:func:`grasping.encoder.api.load_encoder`), its training run's
checkpoint (:func:`read_state`), Table III's image encoders
(:func:`teleograsp.bench.ablation.load_image_encoder`).
"""

from __future__ import annotations

import io
import json
from collections.abc import Callable
from pathlib import Path
from typing import Any, Protocol, TypeVar

import torch
from torch import nn

from teleograsp.core.errors import InvalidInputError, ModelWeightsError
from teleograsp.core.files import write_atomic


class HasModel(Protocol):
    """An encoder around one network."""

    @property
    def model(self) -> nn.Module: ...


E = TypeVar("E", bound=HasModel)


def meta_path(path: Path) -> Path:
    """The sidecar of weights ``path``: the same name with ``.json``."""
    return Path(path).with_suffix(".json")


def read_meta(path: Path, what: str = "weights", remedy: str = "") -> dict[str, Any]:
    """The sidecar ``.json`` of weights ``path`` (a JSON object).

    Raises:
        ModelWeightsError: the weights or the sidecar are missing, or the sidecar is no JSON
            object (naming the file; ``remedy`` says how to make them).
    """
    path = Path(path)
    side = meta_path(path)
    for p in (path, side):
        if not p.is_file():
            hint = f"; {remedy}" if remedy else ""
            raise ModelWeightsError(f"{what} {p} missing{hint}")
    try:
        meta = json.loads(side.read_text())
    except (OSError, UnicodeDecodeError, json.JSONDecodeError) as e:
        raise ModelWeightsError(f"{what} {side} is not a readable JSON sidecar: {e}") from e
    if not isinstance(meta, dict):
        raise ModelWeightsError(f"{what} {side} must hold a JSON object, got "
                                f"{type(meta).__name__}")
    return meta


def read_state(path: Path, what: str = "weights") -> Any:
    """``torch.load`` of ``path`` on the CPU, tensors and plain containers only
    (``weights_only``): a state dict or a training checkpoint.

    Raises:
        ModelWeightsError: the file is missing or no torch weights file (naming it).
    """
    path = Path(path)
    if not path.is_file():
        raise ModelWeightsError(f"{what} {path} missing")
    try:
        return torch.load(path, map_location="cpu", weights_only=True)
    except Exception as e:  # a truncated or foreign file fails in many ways inside unpickling
        raise ModelWeightsError(f"{what} {path} is not a readable weights file: {e}") from e


def load_weights(path: Path, build: Callable[[dict[str, Any]], E], *, what: str = "weights",
                 remedy: str = "") -> E:
    """Build an encoder from the sidecar of ``path`` and load the weights into its model.

    Args:
        path: the ``.pt`` state dict (its ``.json`` sidecar beside it).
        build: ``meta -> encoder`` (its ``model`` untrained); a missing or malformed field
            (KeyError, TypeError, ValueError, InvalidInputError) is reported against the sidecar.
        what: what the file is, for messages ("encoder weights").
        remedy: how to make missing files ("train them with `grasping train-encoder`").

    Raises:
        ModelWeightsError: naming the file, whatever is wrong with it.
    """
    path = Path(path)
    meta = read_meta(path, what, remedy)
    try:
        enc = build(meta)
    except KeyError as e:
        raise ModelWeightsError(f"{what} {meta_path(path)}: field {e} missing") from e
    except (TypeError, ValueError, InvalidInputError) as e:
        raise ModelWeightsError(f"{what} {meta_path(path)}: malformed: {e}") from e
    state = read_state(path, what)
    if not isinstance(state, dict):
        raise ModelWeightsError(f"{what} {path} holds no state dict ({type(state).__name__})")
    try:
        enc.model.load_state_dict(state)
    except RuntimeError as e:
        raise ModelWeightsError(f"{what} {path} do not match the network: {e}") from e
    return enc


def save_weights(model: nn.Module, path: Path, meta: dict[str, Any]) -> None:
    """Write ``model``'s state dict to ``path`` and ``meta`` to its sidecar, each atomically
    (a reader never sees half a file), the folder made if needed."""
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    buf = io.BytesIO()
    torch.save(model.state_dict(), buf)
    write_atomic(path, buf.getvalue())
    write_atomic(meta_path(path), json.dumps(meta, indent=1, default=str).encode())
