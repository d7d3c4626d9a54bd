"""``load_run(run_dir)``: a finished (or interrupted) run, read back.

>>> run = load_run("runs/x")                                   # doctest: +SKIP
>>> run.spec.teacher, run.curves["step"], run.curves["percent_mastered"]   # doctest: +SKIP
>>> run.student.evaluate(run.test_set.tasks)                   # doctest: +SKIP

``spec``, ``config``, the logs and the curves are read at once; ``teacher`` and ``student``
are built from the spec (:func:`~teacher_student_env.run.build_run`) and restored from the
last checkpoint on first access (so reading curves needs no torch). Runs of your own objects
(``Run.from_objects``) have no buildable spec: pass ``teacher=`` and ``student=`` objects
built as for the run and they are restored into.
"""

from __future__ import annotations

import os
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

from ..evaluation import TestSet
from .builder import build_run
from .driver import read_config
from .files import latest_checkpoint, read_jsonl, restore_checkpoint
from .spec import RunSpec

__all__ = ["LoadedRun", "load_run"]


@dataclass
class LoadedRun:
    """A run directory read back (see the module docstring).

    ``curves``: ``{"step": [...], "episode": [...], "percent_mastered": [...],
    "mean_return": [...]}``, one entry per evaluation. ``checkpoint``: the last complete
    checkpoint's directory (None before the first). ``teacher`` / ``student``: restored from
    it (built fresh when there is none yet); when a training process pruned that checkpoint
    since :func:`load_run` read it, from the newer one (and ``checkpoint`` names it).
    """

    out_dir: Path
    spec: RunSpec
    config: dict[str, Any]
    test_set: TestSet | None
    episodes: list[dict[str, Any]]
    evals: list[dict[str, Any]]
    checkpoint: Path | None
    _objects: dict[str, Any] = field(default_factory=dict, repr=False)

    @property
    def curves(self) -> dict[str, list[float]]:
        keys = ("step", "episode", "percent_mastered", "mean_return")
        return {k: [e[k] for e in self.evals] for k in keys}

    @property
    def steps(self) -> int:
        """Steps logged (the last episode's counter; 0 without episodes)."""
        return int(self.episodes[-1]["step"]) if self.episodes else 0

    def _load_objects(self) -> None:
        if self._objects.get("loaded"):
            return
        teacher, student = self._objects.get("teacher"), self._objects.get("student")
        if teacher is None or student is None:
            if self.spec.env is None:
                raise ValueError(f"{self.out_dir} is a run of your own objects: pass teacher= and "
                                 "student= to load_run")
            built = build_run(self.spec)
            teacher = teacher if teacher is not None else built.teacher
            student = student if student is not None else built.student
        while self.checkpoint is not None:
            try:
                restore_checkpoint(self.checkpoint, self.config["run_id"], teacher, student)
            except ValueError:
                # a training process pruned it since load_run: take the newer one
                if self.checkpoint.is_dir():
                    raise
                newer = latest_checkpoint(self.out_dir)
                if newer is None or newer == self.checkpoint:
                    raise
                self.checkpoint = newer
                continue
            break
        self._objects.update(teacher=teacher, student=student, loaded=True)

    @property
    def teacher(self) -> Any:
        self._load_objects()
        return self._objects["teacher"]

    @property
    def student(self) -> Any:
        self._load_objects()
        return self._objects["student"]

    def __getitem__(self, key: str) -> Any:  # the dict interface of earlier versions
        if key in ("config", "test_set", "episodes", "evals"):
            return getattr(self, key)
        raise KeyError(key)


def load_run(run_dir: str | os.PathLike, *, teacher: Any = None, student: Any = None) -> LoadedRun:
    """Read the run in ``run_dir`` (ValueError naming it when it is not a run directory)."""
    out = Path(run_dir)
    if not (out / "config.json").exists():
        raise ValueError(f"{out} is not a run directory (no config.json)")
    config = read_config(out)  # every field checked (ValueError naming config.json)
    spec = RunSpec.from_dict(config["spec"])
    ts_path = out / "test_set.json"
    loaded = LoadedRun(
        out_dir=out, spec=spec, config=config,
        test_set=TestSet.load(ts_path) if ts_path.exists() else None,
        episodes=read_jsonl(out / "episodes.jsonl"), evals=read_jsonl(out / "evals.jsonl"),
        checkpoint=latest_checkpoint(out),
    )
    loaded._objects.update({k: v for k, v in (("teacher", teacher), ("student", student))
                            if v is not None})
    return loaded
