"""Student runs: a teacher and a student (SAC on a walker, or a toy student) through run.train.

Each bench run becomes a :class:`teacher_student_env.run.RunSpec` (:func:`train_spec`) built
by :func:`teacher_student_env.run.build_run`, the same builder as ``tse train`` (same seeding
rule, same env-declared teacher presets, the experiment's ``teacher_kwargs`` on top).

The run's ``train/`` directory is :func:`teacher_student_env.run.train`'s: JSON-lines logs,
checkpoints every ``budget["checkpoint_every"]`` steps, ``resume=True`` on every start. So a
run killed with SIGKILL and started again resumes from its last checkpoint and loses at most
one checkpoint interval. Before resuming, both logs are read line by line (a torn last line is
normal after a kill; a bad line elsewhere is corruption); a corrupt ``train/`` directory, or
one whose checkpoint cannot be loaded, is moved aside (``train.corrupt-<n>``) and the run is
redone from the start.

Teacher snapshots: the :class:`~teacher_student_env.run.Snapshots` callback records the
teacher's documented ``snapshot()`` after each episode count of ``spec.snapshot_episodes``
(its state is checkpointed, so the snapshots survive a resume). The ALP of the tasks drawn
after each snapshot is computed at the end from ``episodes.jsonl`` with the paper's
nearest-neighbour ALP. Progress: the :class:`~teacher_student_env.run.ProgressFile` callback
keeps ``train/progress.json`` current, which the ``tse bench`` driver reads to show runs in
flight.

Students (``config["student"]["name"]``):

* ``"sac"``: :class:`teacher_student_env.students.SACStudent` on
  ``gymnasium.make(env["id"], **env["kwargs"])`` (torch limited to one thread);
* ``"toy"``: :class:`teacher_student_env.toy.ToyStudent` (``student["kwargs"]``: ``n_dims``,
  ``cubes_per_dim``, ``irrelevant_dims``); one step per episode. Cheap: for tests and smoke
  checks of the whole student path.
"""

from __future__ import annotations

import os
import sys
from pathlib import Path
from typing import Any

import numpy as np

from ..alp import NearestNeighbourALP
from .spec import BenchRun, registry_name
from .store import RunDir

__all__ = ["PROGRESS_FILE", "SNAPSHOT_WINDOW", "run_student", "train_spec"]

#: Tasks drawn after a snapshot that are saved with it (the paper shows 250).
SNAPSHOT_WINDOW = 250
#: Metrics of target-distribution evaluations: name in the experiment -> key in evals.jsonl.
EVAL_METRICS = {"discounted_return": "mean_discounted_return", "success_rate": "success_rate"}
#: Where a student run reports its progress, relative to the run's directory.
PROGRESS_FILE = Path("train") / "progress.json"


def train_spec(spec: BenchRun):
    """The :class:`teacher_student_env.run.RunSpec` of a bench run (see the module docstring)."""
    from .. import run as tse_run

    cfg = spec.config
    student = cfg.get("student", {"name": "sac"})
    # "factory": "module:callable", a student of your own (teacher_student_env.run.build_run
    # calls it with the env factory and the seed, and "kwargs")
    name = student["factory"] if "factory" in student else student.get("name", "sac")
    env_kwargs = dict(cfg.get("env", {}).get("kwargs", {}))
    fields: dict[str, Any] = {}
    if name == "toy":
        fields["env"] = "toy"
    else:
        fields["env"] = cfg["env"]["id"]
        for key in ("walker", "backend", "task_bounds"):
            if key in env_kwargs:
                fields[key] = env_kwargs.pop(key)
        fields["env_kwargs"] = env_kwargs
    ts = cfg["test_set"]
    if ts.get("kind") == "target":  # the env's declared target distribution
        test_set = {"kind": "target", "n": int(ts.get("n_tasks", 100)), "seed": int(ts.get("seed", 0)),
                    "gamma": float(ts.get("gamma", 0.95))}
    else:
        test_set = {"kind": "uniform", "n": int(ts.get("n_tasks", 50)), "seed": int(ts.get("seed", 0)),
                    "bounds": ts.get("bounds")}
    budget = spec.budget
    return tse_run.RunSpec(
        **fields,
        total_steps=int(budget["total_steps"]),
        eval_every=int(budget["eval_every"]),
        checkpoint_every=int(budget.get("checkpoint_every", budget["eval_every"])),
        teacher=registry_name(spec.teacher),
        teacher_params=dict(spec.teacher_kwargs),
        student=name,
        student_params=dict(student.get("kwargs", {})),
        seed=spec.seed,
        test_set=test_set,
        threshold=cfg.get("mastery_threshold"),
        num_threads=1,
    )


def _quarantine(path: Path) -> Path:
    n = 0
    while path.with_name(f"{path.name}.corrupt-{n}").exists():
        n += 1
    dest = path.with_name(f"{path.name}.corrupt-{n}")
    os.replace(path, dest)
    return dest


def _check_train_dir(train_dir: Path) -> int:
    """Validate the logs and checkpoint pointer of an existing run; return the step of the
    checkpoint a resume will start from (0 without one). ValueError when corrupt."""
    from ..run import latest_checkpoint, read_jsonl

    for name in ("episodes.jsonl", "evals.jsonl"):
        read_jsonl(train_dir / name)  # raises on a bad line that is not the last
    ckpt = latest_checkpoint(train_dir)
    if ckpt is None:
        return 0
    return int(ckpt.name.split("-")[-1])


def run_student(spec: BenchRun, rd: RunDir) -> tuple[dict[str, Any], int]:
    """Train (or resume) the run in ``rd/train`` and build its payload (see :mod:`.store`)."""
    from .. import run as tse_run

    tspec = train_spec(spec)
    resumed_from = 0
    if rd.train_dir.exists():
        try:
            resumed_from = _check_train_dir(rd.train_dir)
        except ValueError as exc:
            moved = _quarantine(rd.train_dir)
            print(f"[tse bench] {spec.run_id}: corrupt run directory ({exc}); moved to {moved}, "
                  "redoing the run", file=sys.stderr)
    rd.record_attempt(resumed_from=resumed_from)

    def attempt() -> tuple[Any, Any, tse_run.Snapshots]:
        run = tse_run.build_run(tspec)
        snaps = tse_run.Snapshots(spec.snapshot_episodes)
        result = tse_run.train(run, rd.train_dir, resume=True, progress=False,
                               callbacks=[snaps, tse_run.ProgressFile()])
        return run, result, snaps

    try:
        run, result, snaps = attempt()
    except ValueError as exc:  # an unreadable checkpoint or a run of another spec
        if not rd.train_dir.exists():
            raise
        moved = _quarantine(rd.train_dir)
        print(f"[tse bench] {spec.run_id}: cannot resume ({exc}); moved to {moved}, redoing",
              file=sys.stderr)
        resumed_from = 0
        run, result, snaps = attempt()

    evals = tse_run.read_jsonl(rd.train_dir / "evals.jsonl")
    if not evals:
        raise ValueError(f"{rd.train_dir}: no evaluations were logged")
    x = [int(e["step"]) for e in evals]
    curves = {"percent_mastered": [float(e["percent_mastered"]) for e in evals]}
    for name, key in EVAL_METRICS.items():  # target-distribution evaluations
        if all(key in e for e in evals):
            curves[name] = [float(e[key]) for e in evals]
    metric = spec.metric if spec.metric in curves else "percent_mastered"
    y = curves[metric]
    payload: dict[str, Any] = {
        "x_name": "env_steps",
        "x": x,
        "y": y,
        "final": y[-1],
        "metric": metric,
        "curves": curves,
        "episodes": int(result.episodes),
        "env_steps": int(result.steps),
        "mean_return": [float(e.get("mean_return", float("nan"))) for e in evals],
        "test_map": {
            "tasks": run.test_set.tasks.tolist(),
            "returns": [float(r) for r in evals[-1]["returns"]],
            "threshold": float(run.threshold),
            "bounds": spec.config["test_set"].get("bounds"),
            # per-task success where the env reports it (the point mass): what the map shows
            **({"successes": evals[-1]["successes"]} if "successes" in evals[-1] else {}),
        },
        # the task space (low, high), for the figures' axes
        "task_bounds": [np.asarray(run.student.task_space.low, dtype=np.float64).tolist(),
                        np.asarray(run.student.task_space.high, dtype=np.float64).tolist()],
        "snapshots": _snapshot_windows(snaps.snapshots, rd.train_dir / "episodes.jsonl"),
    }
    return payload, resumed_from


def _snapshot_windows(snapshots: list[dict[str, Any]], episodes_log: Path) -> list[dict[str, Any]]:
    """Add to each snapshot the next :data:`SNAPSHOT_WINDOW` tasks and their ALP."""
    from ..run import read_jsonl

    if not snapshots:
        return []
    records = read_jsonl(episodes_log)
    horizon = min(len(records), max(s["episode"] for s in snapshots) + SNAPSHOT_WINDOW)
    if horizon == 0:
        return [{**s, "tasks": [], "alp": []} for s in snapshots]
    tasks = np.asarray([r["task"] for r in records[:horizon]], dtype=np.float64)
    returns = np.asarray([r["return"] for r in records[:horizon]], dtype=np.float64)
    alp = NearestNeighbourALP(tasks.shape[1]).add_many(tasks, returns)
    out = []
    for s in sorted(snapshots, key=lambda s: s["episode"]):
        lo, hi = s["episode"], min(s["episode"] + SNAPSHOT_WINDOW, horizon)
        out.append({**s, "tasks": tasks[lo:hi].tolist(), "alp": alp[lo:hi].tolist()})
    return out
