"""The paper's experiments as a benchmark suite (``tse bench``, ``tse plot``).

Layering: this package sits *above* ``baselines`` (like the command line): it builds teachers
by registry name, importing ``baselines`` lazily inside the functions that need it. Core
modules never import this package. matplotlib is imported only by :mod:`.figures`, ray only
by :mod:`.ray_executor`, torch only by student runs.

* :mod:`.spec`: experiment files (package data, ``experiments/files/*.json``), scale, runs.
* :mod:`.store`: the results directory, per-run locks, checked result files.
* :mod:`.runner`, :mod:`.kinds`, :mod:`.student_runs`: executing one run (skip, resume, redo).
* :mod:`.executors`, :mod:`.ray_executor`: inline, local process pool, Ray.
* :mod:`.bench`: the driver (:func:`run_experiment`).
* :mod:`.analysis`: loading results, curves, tables, Welch's t-tests.
* :mod:`.aggregate`: IQM, stratified bootstrap CIs, probability of improvement, performance
  profiles, two-seed CVaR, ratios to a reference teacher.
* :mod:`.figures`: the paper's figures as PNG (matplotlib).
* :mod:`.reference`: the shipped reference records (provenance, comparison, regeneration,
  the leaderboard).
* :mod:`.streams`: learning streams of student studies as plain data (for fitting and
  checking simulated students).
"""

from __future__ import annotations

from .bench import run_experiment
from .spec import BenchRun, Experiment, list_experiments, load_experiment
from .store import CorruptResult, RunDir, RunLocked

__all__ = [
    "BenchRun",
    "CorruptResult",
    "Experiment",
    "RunDir",
    "RunLocked",
    "list_experiments",
    "load_experiment",
    "run_experiment",
]
