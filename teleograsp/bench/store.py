"""A resumable results store: one JSON line per trial, keyed by (experiment, method, seed, trial).

Only the parent process writes (workers return records), so appends never interleave. A line cut
short by a crash is skipped on load (and reported); re-running the same command then runs only the
trials that are missing.
"""

from __future__ import annotations

import json
import os
from collections.abc import Iterable, Iterator
from pathlib import Path

import numpy as np

from teleograsp.bench.records import TrialRecord
from teleograsp.core.errors import InvalidInputError

Key = tuple[str, str, int, int]


def _jsonable(x: object) -> object:
    """numpy scalars and arrays as plain JSON values."""
    if isinstance(x, np.ndarray):
        return x.tolist()
    if isinstance(x, np.generic):
        return x.item()
    if isinstance(x, (set, tuple)):
        return list(x)
    raise TypeError(f"not JSON-serialisable: {type(x).__name__}")


class ResultsStore:
    """Trial records on disk (``path``: a ``.jsonl`` file), loaded into a dict by key."""

    def __init__(self, path: str | Path) -> None:
        self.path = Path(path)
        self.path.parent.mkdir(parents=True, exist_ok=True)
        self._records: dict[Key, TrialRecord] = {}
        self.skipped_lines: list[int] = []
        if self.path.exists():
            self._load()

    def _load(self) -> None:
        with self.path.open("r", encoding="utf-8") as f:
            for lineno, line in enumerate(f, start=1):
                if not line.strip():
                    continue
                try:
                    rec = TrialRecord.from_dict(json.loads(line))
                except (json.JSONDecodeError, InvalidInputError):
                    self.skipped_lines.append(lineno)
                    continue
                self._records[rec.key] = rec

    def __contains__(self, key: object) -> bool:
        return key in self._records

    def __len__(self) -> int:
        return len(self._records)

    def __iter__(self) -> Iterator[TrialRecord]:
        return iter(sorted(self._records.values(), key=lambda r: r.key))

    def get(self, key: Key) -> TrialRecord:
        if key not in self._records:
            raise InvalidInputError(f"no trial {key} in {self.path}")
        return self._records[key]

    def add(self, record: TrialRecord) -> None:
        """Append one record (durably) and index it; a repeated key replaces the old one."""
        line = json.dumps(record.to_dict(), separators=(",", ":"), default=_jsonable)
        with self.path.open("a", encoding="utf-8") as f:
            f.write(line + "\n")
            f.flush()
            os.fsync(f.fileno())
        self._records[record.key] = record

    def select(self, experiment: str | None = None, method: str | None = None,
               seed: int | None = None) -> list[TrialRecord]:
        return [r for r in self if (experiment is None or r.experiment == experiment)
                and (method is None or r.method == method) and (seed is None or r.seed == seed)]

    def missing(self, keys: Iterable[Key]) -> list[Key]:
        return [k for k in keys if k not in self._records]
