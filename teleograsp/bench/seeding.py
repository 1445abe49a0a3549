"""Deterministic seeds: a trial's seed depends on (base seed, experiment, trial, stream) only,
never on the method, the worker that runs it, or the order trials finish."""

from __future__ import annotations

import zlib

import numpy as np


def stable_hash(text: str) -> int:
    """A 32-bit hash of ``text`` that is the same in every process (unlike ``hash``)."""
    return zlib.crc32(text.encode("utf-8"))


def trial_seed(seed: int, experiment: str, trial: int, stream: str = "scene") -> int:
    """The seed of one trial's random stream (scene layout, placement noise, ...)."""
    ss = np.random.SeedSequence([int(seed) & 0xFFFFFFFF, stable_hash(experiment), int(trial),
                                 stable_hash(stream)])
    return int(ss.generate_state(1, dtype=np.uint32)[0])


def trial_rng(seed: int, experiment: str, trial: int, stream: str = "scene") -> np.random.Generator:
    return np.random.default_rng(trial_seed(seed, experiment, trial, stream))
