"""Student runs: a teacher and a student (SAC on a walker, or a toy student) through run.train.

The run's ``train/`` directory is :func:`teacher_student_env.run.train`'s: JSON-lines logs,
checkpoints every ``budget["checkpoint_every"]`` steps, ``resume=True`` on every start. So a
run killed with SIGKILL and started again resumes from its last checkpoint and loses at most
one checkpoint interval. Before resuming, both logs are read line by line (a torn last line is
normal after a kill; a bad line elsewhere is corruption); a corrupt ``train/`` directory, or
one whose checkpoint cannot be loaded, is moved aside (``train.corrupt-<n>``) and the run is
redone from the start.

Teacher snapshots: run.train has no callback, so the teacher is wrapped in
:class:`SnapshotTeacher`, a proxy that calls the teacher's documented ``snapshot()`` just
before the first task of each chosen episode count and keeps the snapshots in its own
``state_dict()`` (so they survive a resume). The ALP of the tasks drawn after each snapshot is
computed at the end from ``episodes.jsonl`` with the paper's nearest-neighbour ALP.

Students (``config["student"]["name"]``):

* ``"sac"``: :class:`teacher_student_env.students.SACStudent` on
  ``gymnasium.make(env["id"], **env["kwargs"])`` (torch limited to one thread);
* ``"toy"``: :class:`teacher_student_env.toy.ToyStudent` (``student["kwargs"]``: ``n_dims``,
  ``cubes_per_dim``, ``irrelevant_dims``); one step per episode. Cheap: for tests and smoke
  checks of the whole student path.
"""

from __future__ import annotations

import functools
import os
import sys
from pathlib import Path
from typing import Any

import numpy as np

from ..alp import NearestNeighbourALP
from ..serialization import to_plain
from .kinds import SNAPSHOT_WINDOW, make_teacher
from .spec import RunSpec
from .store import RunDir

__all__ = ["SnapshotTeacher", "make_student", "make_test_set", "run_student"]


class SnapshotTeacher:
    """A teacher proxy that records ``snapshot()`` at chosen episode counts.

    ``snapshots`` is a list of ``{"episode": e, "snapshot": plain data}`` where the snapshot
    was taken after ``e`` episodes, before the next task was sampled. Every other attribute
    is the wrapped teacher's.
    """

    def __init__(self, teacher: Any, episodes: tuple[int, ...]) -> None:
        self.teacher = teacher
        self.episodes = tuple(sorted(int(e) for e in episodes))
        self.n_sampled = 0
        self.snapshots: list[dict[str, Any]] = []

    @property
    def name(self) -> str:
        return self.teacher.name

    def get_params(self) -> dict[str, Any]:
        return self.teacher.get_params()

    def sample_task(self) -> np.ndarray:
        if self.n_sampled in self.episodes and not any(
            s["episode"] == self.n_sampled for s in self.snapshots
        ):
            self.snapshots.append(
                {"episode": self.n_sampled, "snapshot": to_plain(self.teacher.snapshot())}
            )
        self.n_sampled += 1
        return self.teacher.sample_task()

    def update(self, task: Any, episodic_return: float) -> None:
        self.teacher.update(task, episodic_return)

    def state_dict(self) -> dict[str, Any]:
        return {
            "teacher": self.teacher.state_dict(),
            "n_sampled": int(self.n_sampled),
            "snapshots": list(self.snapshots),
        }

    def load_state_dict(self, state: dict[str, Any]) -> None:
        try:
            inner, n, snaps = state["teacher"], int(state["n_sampled"]), list(state["snapshots"])
        except (KeyError, TypeError) as exc:
            raise ValueError(f"not a SnapshotTeacher state: {exc}") from None
        self.teacher.load_state_dict(inner)
        self.n_sampled = n
        self.snapshots = to_plain(snaps)  # run.train's loader turns tagged arrays into numpy

    def __getattr__(self, name: str) -> Any:
        if name == "teacher":  # not set yet (copy, unpickling)
            raise AttributeError(name)
        return getattr(self.teacher, name)


def make_student(spec: RunSpec) -> Any:
    """The run's student (see the module docstring); seeded with the run's seed."""
    cfg = spec.config.get("student", {"name": "sac"})
    name = cfg.get("name", "sac")
    kwargs = dict(cfg.get("kwargs", {}))
    if name == "toy":
        from ..toy import ToyStudent

        return ToyStudent(seed=spec.seed, **kwargs)
    if name == "sac":
        import gymnasium

        import teacher_student_env  # noqa: F401 - registers the env ids

        try:
            import torch
        except ImportError:  # pragma: no cover - depends on the installation
            raise ImportError(
                "SAC students need torch: pip install 'teacher-student-env[torchrl]'"
            ) from None
        torch.set_num_threads(1)
        import logging

        logging.getLogger("torchrl").setLevel(logging.WARNING)  # no INFO line per replay buffer
        from ..students import SACStudent

        env = spec.config["env"]
        factory = functools.partial(gymnasium.make, env["id"], **env.get("kwargs", {}))
        return SACStudent(factory, seed=spec.seed, **kwargs)
    raise ValueError(f"unknown student {name!r}; known: 'sac', 'toy'")


def make_test_set(spec: RunSpec):
    """The fixed test set: ``n_tasks`` uniform tasks in ``bounds`` from ``seed`` (the same
    for every run and config of an experiment, as the paper's)."""
    from ..evaluation import TestSet
    from ..spaces import make_task_space

    ts = spec.config["test_set"]
    b = np.asarray(ts["bounds"], dtype=np.float64)
    return TestSet.uniform(make_task_space(b[:, 0], b[:, 1]), n=int(ts.get("n_tasks", 50)),
                           seed=int(ts.get("seed", 0)))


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


def run_student(spec: RunSpec, rd: RunDir) -> tuple[dict[str, Any], int]:
    """Train (or resume) the run in ``rd/train`` and build its payload (see :mod:`.store`)."""
    from ..run import read_jsonl, train

    budget = spec.budget
    test_set = make_test_set(spec)
    threshold = float(spec.config.get("mastery_threshold", 230.0))

    def build() -> tuple[SnapshotTeacher, Any]:
        student = make_student(spec)
        teacher = make_teacher(spec, student.task_space)
        return SnapshotTeacher(teacher, spec.snapshot_episodes), student

    resumed_from = 0
    if rd.train_dir.exists():
        try:
            resumed_from = _check_train_dir(rd.train_dir)
        except ValueError as exc:
            moved = _quarantine(rd.train_dir)
            print(f"[tse bench] {spec.run_id}: corrupt run directory ({exc}); moved to {moved}, "
                  "redoing the run", file=sys.stderr)
    rd.record_attempt(resumed_from=resumed_from)
    kwargs = {
        "total_steps": int(budget["total_steps"]),
        "eval_every": int(budget["eval_every"]),
        "test_set": test_set,
        "seed": spec.seed,
        "out_dir": rd.train_dir,
        "checkpoint_every": int(budget.get("checkpoint_every", budget["eval_every"])),
        "resume": True,
        "progress": False,
        "threshold": threshold,
        "config": {"run_id": spec.run_id, "fingerprint": spec.fingerprint()},
    }
    teacher, student = build()
    try:
        result = train(teacher, student, **kwargs)
    except ValueError as exc:  # an unreadable checkpoint or a run of another spec
        if not rd.train_dir.exists():
            raise
        moved = _quarantine(rd.train_dir)
        print(f"[tse bench] {spec.run_id}: cannot resume ({exc}); moved to {moved}, redoing",
              file=sys.stderr)
        resumed_from = 0
        teacher, student = build()
        result = train(teacher, student, **kwargs)

    evals = read_jsonl(rd.train_dir / "evals.jsonl")
    if not evals:
        raise ValueError(f"{rd.train_dir}: no evaluations were logged")
    x = [int(e["step"]) for e in evals]
    y = [float(e["percent_mastered"]) for e in evals]
    payload: dict[str, Any] = {
        "x_name": "env_steps",
        "x": x,
        "y": y,
        "final": y[-1],
        "metric": "percent_mastered",
        "episodes": int(result.episodes),
        "env_steps": int(result.steps),
        "mean_return": [float(e.get("mean_return", float("nan"))) for e in evals],
        "test_map": {
            "tasks": test_set.tasks.tolist(),
            "returns": [float(r) for r in evals[-1]["returns"]],
            "threshold": threshold,
            "bounds": spec.config["test_set"]["bounds"],
        },
        "snapshots": _snapshot_windows(teacher.snapshots, rd.train_dir / "episodes.jsonl"),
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
