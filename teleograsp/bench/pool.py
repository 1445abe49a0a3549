"""Run trial tasks in a process pool; records come back to the parent, which stores them.

Every task carries its own seeds, so the records are the same for any ``workers``; they are
stored in completion order but keyed, and every report sorts by key.
"""

from __future__ import annotations

import multiprocessing as mp
import sys
import time
from collections.abc import Callable, Sequence
from concurrent.futures import ProcessPoolExecutor, as_completed
from dataclasses import dataclass, field

from teleograsp.bench.params import TrialParams
from teleograsp.bench.records import TrialRecord
from teleograsp.bench.store import ResultsStore


@dataclass(frozen=True)
class TrialTask:
    """One trial to run: the store key plus what the runner needs (``params``; a dict of its
    fields is turned into :class:`TrialParams`)."""

    experiment: str
    method: str
    seed: int
    trial: int
    params: TrialParams = field(default_factory=TrialParams)

    def __post_init__(self) -> None:
        if isinstance(self.params, dict):
            object.__setattr__(self, "params", TrialParams.from_dict(self.params))

    @property
    def key(self) -> tuple[str, str, int, int]:
        return (self.experiment, self.method, self.seed, self.trial)


Runner = Callable[[TrialTask], TrialRecord]


def _init_worker() -> None:
    import os

    os.environ.setdefault("OMP_NUM_THREADS", "1")
    try:
        import torch

        torch.set_num_threads(1)
    except ImportError:  # pragma: no cover - torch is a dependency
        pass


def run_tasks(tasks: Sequence[TrialTask], runner: Runner, store: ResultsStore, workers: int = 1,
              quiet: bool = False) -> list[TrialRecord]:
    """Run the tasks whose key is not in ``store`` yet (or whose record is a crash: a missing
    weight file, say, is fixed and re-run), store each record as it arrives.

    Args:
        tasks: trials to run (already-stored results are skipped: resumable).
        runner: a module-level function (picklable) turning a task into a record.
        store: where records go (only this process writes it).
        workers: processes; 1 runs in this process.
        quiet: no progress lines on stderr.

    Returns:
        The newly produced records.
    """
    todo = [t for t in tasks if t.key not in store or "error" in store.get(t.key).info]
    done: list[TrialRecord] = []
    t0 = time.perf_counter()

    def note(rec: TrialRecord) -> None:
        store.add(rec)
        done.append(rec)
        if not quiet:
            ok = sum(a.success for a in rec.attempts)
            n = sum(a.attempted for a in rec.attempts)
            print(f"[bench {len(done)}/{len(todo)} {time.perf_counter() - t0:6.1f}s] "
                  f"{rec.experiment}/{rec.method} trial {rec.trial}: {ok}/{n} picks",
                  file=sys.stderr, flush=True)

    if workers <= 1 or len(todo) <= 1:
        for task in todo:
            note(runner(task))
        return done
    ctx = mp.get_context("spawn")  # torch and MuJoCo GL contexts do not survive fork
    with ProcessPoolExecutor(max_workers=workers, mp_context=ctx,
                             initializer=_init_worker) as pool:
        futures = [pool.submit(runner, t) for t in todo]
        for fut in as_completed(futures):
            note(fut.result())
    return done
