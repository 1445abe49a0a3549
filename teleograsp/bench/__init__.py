"""The simulated benchmark (``grasping bench``): the paper's three tables on the MuJoCo twin.

Stages: trials (:mod:`.trial`) -> records (:mod:`.records`) in a resumable JSONL store
(:mod:`.store`) -> metrics (:mod:`.metrics`) -> Markdown tables (:mod:`.tables`) and PNG plots
(:mod:`.plots`). ``python -m teleograsp.bench.cli --help`` or ``grasping bench --help``.
"""

from teleograsp.bench.config import BenchConfig as BenchConfig
from teleograsp.bench.records import AttemptRecord as AttemptRecord
from teleograsp.bench.records import TrialRecord as TrialRecord
from teleograsp.bench.store import ResultsStore as ResultsStore
