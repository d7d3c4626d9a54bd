"""The training driver: the CTS loop for a budget of student steps, plus callbacks.

The loop itself (:meth:`RunContext.play_episode` inside :func:`train`)::

    while ctx.steps < ctx.total_steps:
        task = teacher.sample_task()              # the teacher picks
        r = student.run_episode(task)             # the student plays (and learns)
        teacher.update(task, r)                   # the teacher learns
        ctx.steps += episode_steps(student); ctx.episodes += 1
        ctx.emit("on_episode_end", record)        # logs, progress, yours, evaluation, checkpoint

Everything else is a callback (:mod:`teacher_student_env.run.callbacks`). Steps: after each
episode the loop reads the student's ``last_episode_length`` (an int >= 1, as
:class:`~teacher_student_env.students.SACStudent` sets it); a student without it (the toy
student) counts one step per episode. A teacher that plays episodes itself (PAIRED's
antagonist, a second student the builder gives it) reports their steps through
``pop_extra_steps()``; the loop adds them to ``ctx.steps``, so they spend the budget too.

Run directories (see :mod:`teacher_student_env.run.files` for the files):

* a fresh run (``resume=False``) needs a missing or empty ``out_dir``; a directory that holds
  anything else is refused with a ValueError naming it (nothing there is overwritten or
  deleted);
* ``resume=True`` continues the run in ``out_dir`` from its last checkpoint (a missing or
  empty directory starts the run). Every field of the spec that defines the run must equal the
  one in ``config.json`` (all but ``total_steps``, ``checkpoint_every``, ``device``,
  ``num_threads``), and so must the resolved threshold, the teacher's and student's classes
  and the test set; otherwise the resume is refused naming the differing fields. The budget
  may grow, never fall below the checkpoint's steps; ``checkpoint_every`` left unset takes the
  run's value, a different explicit value is refused. With the same seeds on the CPU a
  resumed run continues exactly as an uninterrupted one (a SIGKILL loses only the steps since
  the last checkpoint).
"""

from __future__ import annotations

import os
import uuid
import warnings
from collections.abc import Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any

from ..checks import check_int
from ..evaluation import TestSet
from ..serialization import load_json, save_json, to_plain
from .builder import Run, build_run
from .callbacks import Callback, Checkpointer, Evaluation, JsonlLogger, Progress, TensorBoard
from .context import RunContext
from .files import RUN_FORMAT, RUN_VERSION, latest_checkpoint, restore_checkpoint
from .spec import RESUMABLE_FIELDS, RunSpec

__all__ = ["RunContext", "RunResult", "train"]

@dataclass(frozen=True)
class RunResult:
    """What :func:`train` returns: the run directory, counters and the last evaluation."""

    out_dir: Path
    steps: int
    episodes: int
    last_evaluation: dict[str, Any] | None


# ---------------------------------------------------------------------- run directory
def _describe(obj: Any) -> dict[str, Any]:
    desc: dict[str, Any] = {"class": type(obj).__name__}
    if isinstance(getattr(obj, "name", None), str):
        desc["name"] = obj.name
    for attr in ("get_params", "hyperparameters"):
        fn = getattr(obj, attr, None)
        if callable(fn):
            try:
                desc["params"] = to_plain(fn())
            except (ValueError, TypeError):
                pass
            break
    return desc


def _config(run: Run, run_id: str, checkpoint_every: int) -> dict[str, Any]:
    return {
        "format": RUN_FORMAT,
        "version": RUN_VERSION,
        "run_id": run_id,
        "spec": run.spec.to_dict(),
        "threshold": float(run.threshold),
        "checkpoint_every": checkpoint_every,
        "teacher_params": to_plain(run.teacher_params),
        "seeds": run.spec.seeds(),
        "teacher": _describe(run.teacher),
        "student": _describe(run.student),
    }


def read_config(out_dir: Path) -> dict[str, Any]:
    """``out_dir/config.json`` checked to be a run config of this version."""
    path = out_dir / "config.json"
    try:
        cfg = load_json(path)
    except (OSError, ValueError, UnicodeDecodeError) as exc:
        raise ValueError(f"{path}: not a readable run config ({exc})") from None
    if not isinstance(cfg, dict) or cfg.get("format") != RUN_FORMAT:
        raise ValueError(f"{path}: not a teacher_student_env run config")
    if cfg.get("version") != RUN_VERSION or not isinstance(cfg.get("spec"), dict):
        raise ValueError(f"{path}: a run config of version {cfg.get('version')!r}; this version "
                         f"reads version {RUN_VERSION} (start a new run)")
    return cfg


def _check_resume(out: Path, old: dict[str, Any], run: Run, checkpoint_every: int | None) -> int:
    """Refuse a resume of another run; returns the checkpoint interval to use."""
    try:
        old_spec = RunSpec.from_dict(old["spec"])
    except (TypeError, ValueError) as exc:
        raise ValueError(f"{out / 'config.json'}: bad spec ({exc})") from None
    diffs = run.spec.differences(old_spec, ignore=RESUMABLE_FIELDS + ("threshold",))
    mine, theirs = run.spec.to_dict(), old_spec.to_dict()
    lines = [f"{k}: {mine[k]!r} (the run's: {theirs[k]!r})" for k in diffs]
    if float(old.get("threshold", float("nan"))) != float(run.threshold):
        lines.append(f"threshold: {float(run.threshold)!r} (the run's: {old.get('threshold')!r})")
    for key in ("teacher", "student"):
        new_cls, old_cls = _describe(getattr(run, key))["class"], old[key].get("class")
        if new_cls != old_cls:
            lines.append(f"{key} class: {new_cls} (the run's: {old_cls})")
    if run.test_set is not None and (out / "test_set.json").exists():
        if TestSet.load(out / "test_set.json") != run.test_set:
            lines.append("test set: differs from the run's test_set.json")
    elif (run.test_set is None) != (not (out / "test_set.json").exists()):
        lines.append("test set: " + ("none" if run.test_set is None else "given") + " (the run's: "
                     + ("given" if run.test_set is None else "none") + ")")
    old_every = int(old["checkpoint_every"])
    if checkpoint_every is not None and checkpoint_every != old_every:
        lines.append(f"checkpoint_every: {checkpoint_every} (the run's: {old_every}; leave it "
                     "unset to keep the run's)")
    if lines:
        raise ValueError(f"cannot resume {out}: this is not the same run; differing fields: "
                         + "; ".join(lines))
    return old_every


def _open_run_dir(out: Path, run: Run, resume: bool) -> tuple[str, int, Path | None]:
    """Prepare ``out`` for ``run``: ``(run_id, checkpoint_every, checkpoint to resume)``."""
    spec = run.spec
    if out.exists() and not out.is_dir():
        raise ValueError(f"out_dir {out} exists and is not a directory")
    cfg_path = out / "config.json"
    if cfg_path.exists():
        if not resume:
            raise ValueError(f"{out} already holds a run (config.json); pass resume=True "
                             "(tse train --resume) to continue it, or choose another directory")
        old = read_config(out)
        every = _check_resume(out, old, run, spec.checkpoint_every)
        ckpt = latest_checkpoint(out)
        if ckpt is not None:
            done = int(ckpt.name.split("-")[-1])
            if spec.total_steps < done:
                raise ValueError(f"cannot resume {out}: total_steps={spec.total_steps} is smaller "
                                 f"than the {done} steps of its last checkpoint")
        config = {**old, "spec": {**old["spec"], **{k: spec.to_dict()[k] for k in RESUMABLE_FIELDS}}}
        config["spec"]["checkpoint_every"] = old["spec"]["checkpoint_every"]
        save_json(cfg_path, config)
        return old["run_id"], every, ckpt
    if out.exists() and any(out.iterdir()):
        what = "resume it" if resume else "write a new run there"
        raise ValueError(f"{out} is not empty and holds no run (no config.json): cannot {what}; "
                         "nothing there was changed (choose an empty or new directory)")
    every = spec.resolved_checkpoint_every
    run_id = uuid.uuid4().hex
    out.mkdir(parents=True, exist_ok=True)
    if run.test_set is not None:
        run.test_set.save(out / "test_set.json")
    save_json(cfg_path, _config(run, run_id, every))
    return run_id, every, None


# ---------------------------------------------------------------------- train
def _check_run(run: Run) -> None:
    for name in ("sample_task", "update", "state_dict", "load_state_dict"):
        if not callable(getattr(run.teacher, name, None)):
            raise TypeError(f"teacher must have a {name}() method (a Teacher)")
    for name in ("run_episode", "evaluate", "state_dict", "load_state_dict"):
        if not callable(getattr(run.student, name, None)):
            raise TypeError(f"student must have a {name}() method (a Student)")
    if run.test_set is not None and not isinstance(run.test_set, TestSet):
        raise TypeError(f"test_set must be a TestSet or None; got {type(run.test_set).__name__}")


def train(
    run: RunSpec | Run,
    out_dir: str | os.PathLike,
    *,
    resume: bool = False,
    callbacks: Sequence[Callback] = (),
    progress: bool = True,
    tensorboard: bool = False,
    save_buffer: bool = True,
    keep_checkpoints: int = 2,
) -> RunResult:
    """Train: the CTS loop of ``run`` for ``run.spec.total_steps`` student steps into ``out_dir``.

    Parameters
    ----------
    run:
        A :class:`RunSpec` (built with :func:`build_run`) or a :class:`Run` (your objects:
        :meth:`Run.from_objects`).
    out_dir:
        The run directory: missing or empty for a new run (see the module docstring).
    resume:
        Continue the run in ``out_dir`` from its last checkpoint.
    callbacks:
        Your :class:`~teacher_student_env.run.callbacks.Callback` objects, called after the
        built-in logs, TensorBoard and progress and before evaluation and checkpointing.
    progress:
        Show a progress bar (:class:`~teacher_student_env.run.callbacks.Progress`).
    tensorboard:
        Also write TensorBoard events under ``out_dir/tb``.
    save_buffer:
        Checkpoint the student's replay buffer (needed for an exact resume).
    keep_checkpoints:
        How many checkpoints of this run to keep (>= 1).
    """
    if isinstance(run, RunSpec):
        run = build_run(run)
    if not isinstance(run, Run):
        raise TypeError(f"run must be a RunSpec or a Run; got {type(run).__name__}")
    _check_run(run)
    keep_checkpoints = check_int("keep_checkpoints", keep_checkpoints, 1)
    user = list(callbacks)
    for cb in user:
        if not isinstance(cb, Callback):
            raise TypeError(f"callbacks must be Callback instances; got {type(cb).__name__}")
    cbs: list[Callback] = [JsonlLogger()]
    if tensorboard:
        cbs.append(TensorBoard())
    if progress:
        cbs.append(Progress())
    cbs += user
    if run.test_set is not None:
        cbs.append(Evaluation(run.spec.eval_every))
    names = [cb.name for cb in cbs] + [Checkpointer.name]
    dupes = sorted({n for n in names if names.count(n) > 1})
    if dupes:
        raise ValueError(f"callback names must be unique (they key the saved states); repeated: {dupes}")

    out = Path(out_dir)  # every argument is checked: now the directory may be touched
    run_id, every, ckpt = _open_run_dir(out, run, resume)
    cbs.append(Checkpointer(every, keep=keep_checkpoints, save_buffer=save_buffer))
    ctx = RunContext(run, out, run_id, cbs)
    if ckpt is not None:
        ctx.restore(restore_checkpoint(ckpt, run_id, run.teacher, run.student))
    try:
        ctx.emit("on_run_start")
        while ctx.steps < ctx.total_steps:
            ctx.emit("on_episode_end", ctx.play_episode())
        ctx.emit("on_run_end")
    finally:
        for cb in reversed(cbs):
            cb.close(ctx)
    if ctx.episodes and not ctx.training_episodes:
        warnings.warn(
            f"{out}: the teacher marked all {ctx.episodes} episodes of the run evaluation-only "
            f"(last_task_eval_only): the student never trained. A teacher that probes before it "
            f"trains (SFL's n_candidates x n_rollouts, say) may need settings that fit the "
            f"budget of {ctx.total_steps} steps", RuntimeWarning, stacklevel=2)
    return RunResult(out_dir=out, steps=ctx.steps, episodes=ctx.episodes,
                     last_evaluation=ctx.last_evaluation)
