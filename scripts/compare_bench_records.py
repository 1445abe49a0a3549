"""Compare the per-trial records of two benchmark runs (``results.jsonl``), timing aside.

A refactor changes no behaviour: two runs at the same seed and size give the same records but
for wall-clock figures. This drops those at any depth (``timings``, ``wall_time``, the per-capture
stage times ``captures``, every ``*_time_ms``) and the run's own names (``folder`` holds the
output folder; ``demo_id``, also quoted inside messages, holds the clock), keeps only the last
line of a failed trial's traceback (its message: file paths move with the code), then compares
trial by trial, keyed by (experiment, method, trial).

    python scripts/compare_bench_records.py /tmp/run-before /tmp/run-after

Prints the number of records compared and each difference (key, path, before, after); exits 1
when any record differs or is missing on one side.
"""

from __future__ import annotations

import argparse
import json
import re
import sys
from pathlib import Path
from typing import Any

TIMING_KEYS = frozenset({"timings", "wall_time", "captures"})
"""Wall-clock fields (and ``*_time_ms``): they differ between any two runs."""
RUN_KEYS = frozenset({"folder", "demo_id"})
"""Fields that name the run (output folder, a clock-stamped demonstration id)."""
TRACEBACK_KEYS = frozenset({"traceback"})
"""A failed trial's traceback names source files and modules (a move renames them): only its
last line's message is compared, without the exception's module path."""
DEMO_ID = re.compile(r"\b\d{8}T\d{6}-[0-9a-f]{8}\b")


def _last_error(tb: Any) -> Any:
    if not isinstance(tb, str) or not tb.strip():
        return tb
    last = tb.strip().splitlines()[-1]
    name, sep, message = last.partition(": ")
    return f"{name.rsplit('.', 1)[-1]}{sep}{message}"


def _strip(value: Any) -> Any:
    if isinstance(value, dict):
        return {k: (_last_error(v) if k in TRACEBACK_KEYS else _strip(v))
                for k, v in value.items()
                if k not in TIMING_KEYS and k not in RUN_KEYS and not k.endswith("_time_ms")}
    if isinstance(value, list):
        return [_strip(v) for v in value]
    if isinstance(value, str):
        return DEMO_ID.sub("<demo_id>", value)
    return value


def load_records(folder: Path) -> dict[tuple[str, str, int], Any]:
    """The records of ``folder/results.jsonl`` keyed by (experiment, method, trial)."""
    path = folder / "results.jsonl"
    out: dict[tuple[str, str, int], Any] = {}
    for n, line in enumerate(path.read_text().splitlines(), 1):
        if not line.strip():
            continue
        try:
            rec = json.loads(line)
            key = (str(rec["experiment"]), str(rec["method"]), int(rec["trial"]))
        except (json.JSONDecodeError, KeyError, TypeError, ValueError) as e:
            raise SystemExit(f"{path}:{n}: not a trial record ({e})") from None
        out[key] = _strip(rec)
    return out


def diff(a: Any, b: Any, path: str = "") -> list[tuple[str, Any, Any]]:
    """Every place where ``a`` and ``b`` differ, as (path, a's value, b's value)."""
    if isinstance(a, dict) and isinstance(b, dict):
        out: list[tuple[str, Any, Any]] = []
        for k in sorted(set(a) | set(b)):
            out += diff(a.get(k, "<missing>"), b.get(k, "<missing>"), f"{path}.{k}")
        return out
    if isinstance(a, list) and isinstance(b, list) and len(a) == len(b):
        out = []
        for i, (x, y) in enumerate(zip(a, b)):
            out += diff(x, y, f"{path}[{i}]")
        return out
    return [] if a == b else [(path, a, b)]


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("before", type=Path)
    ap.add_argument("after", type=Path)
    args = ap.parse_args(argv)
    a, b = load_records(args.before), load_records(args.after)
    problems = 0
    for key in sorted(set(a) | set(b)):
        if key not in a or key not in b:
            print(f"{key}: only in {'after' if key not in a else 'before'}")
            problems += 1
            continue
        for path, x, y in diff(a[key], b[key]):
            print(f"{key} {path}: {x!r} != {y!r}")
            problems += 1
    same = len(set(a) & set(b))
    print(f"{same} records in both, {problems} differences (timings and run names ignored)")
    return 1 if problems else 0


if __name__ == "__main__":
    sys.exit(main())
