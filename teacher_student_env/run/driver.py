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

* one writer: ``train`` holds ``out_dir/.lock`` (:func:`~teacher_student_env.run.lock.hold_lock`,
  the lock ``tse bench`` takes for its runs) for the whole run; a second writer is refused
  at once with :class:`~teacher_student_env.run.lock.RunLocked` naming the holder's pid (a
  dead holder's lock is taken over);
* a resume validates everything (``config.json`` field by field, the checkpoint's counters
  against its header, its directory name and the logs) before it writes anything: a refused
  resume leaves every file as it was;
* a fresh run (``resume=False``) needs a missing or empty ``out_dir`` (a stale ``.lock`` and
  the temporary files of a kill do not count); a directory that holds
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

import hashlib
import os
import uuid
import warnings
from collections.abc import Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any

from ..checks import check_int
from ..evaluation import TestSet
from ..serialization import load_json, save_json, to_json, to_plain
from .builder import Run, build_run
from .callbacks import Callback, Checkpointer, Evaluation, JsonlLogger, Progress, TensorBoard
from .context import RunContext
from .files import (
    RUN_FORMAT,
    RUN_VERSION,
    checkpoint_step,
    clean_leftovers,
    latest_checkpoint,
    leftovers,
    prune_checkpoints,
    restore_checkpoint,
)
from .lock import LOCK_NAME, hold_lock
from .spec import RESUMABLE_FIELDS, RunSpec

__all__ = ["RunContext", "RunResult", "train"]

_MISSING = object()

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
        "test_set_sha256": None if run.test_set is None else _test_set_sha(run.test_set),
    }


def _test_set_sha(test_set: TestSet) -> str:
    return hashlib.sha256(to_json(test_set.to_dict()).encode()).hexdigest()


def read_config(out_dir: Path) -> dict[str, Any]:
    """``out_dir/config.json`` checked to be a run config of this version, every field it
    needs present and of its type (ValueError naming the file and the field)."""
    path = Path(out_dir) / "config.json"
    try:
        cfg = load_json(path)
    except (OSError, ValueError, UnicodeDecodeError) as exc:
        raise ValueError(f"{path}: not a readable run config ({exc})") from None
    if not isinstance(cfg, dict) or cfg.get("format") != RUN_FORMAT:
        raise ValueError(f"{path}: not a teacher_student_env run config")
    if cfg.get("version") != RUN_VERSION:
        raise ValueError(f"{path}: a run config of version {cfg.get('version')!r}; this "
                         f"version reads version {RUN_VERSION} (start a new run)")
    if not isinstance(cfg.get("spec"), dict):
        raise ValueError(f"{path}: corrupt run config: spec (the RunSpec) is missing or not an "  # noqa: TRY004 (a bad file)
                         "object")

    def bad(field: str, what: str) -> ValueError:
        return ValueError(f"{path}: corrupt run config: {field} {what}; got {cfg.get(field)!r:.80}")

    for field in ("run_id", "threshold", "checkpoint_every", "teacher", "student"):
        if field not in cfg:
            raise ValueError(f"{path}: corrupt run config: {field} is missing")
    if not isinstance(cfg["run_id"], str) or not cfg["run_id"]:
        raise bad("run_id", "must be a non-empty string")
    threshold = cfg["threshold"]
    if isinstance(threshold, bool) or not isinstance(threshold, (int, float)):
        raise bad("threshold", "must be a number")
    if type(cfg["checkpoint_every"]) is not int or cfg["checkpoint_every"] < 1:
        raise bad("checkpoint_every", "must be an int >= 1")
    for field in ("teacher", "student"):
        if not isinstance(cfg[field], dict) or not isinstance(cfg[field].get("class"), str):
            raise bad(field, "must be an object with the class name (class)")
    if "teacher_params" in cfg and not isinstance(cfg["teacher_params"], dict):
        raise bad("teacher_params", "must be an object")
    sha = cfg.get("test_set_sha256")
    if sha is not None and not isinstance(sha, str):
        raise bad("test_set_sha256", "must be null or a hex digest")
    try:
        RunSpec.from_dict(cfg["spec"])
    except (TypeError, ValueError) as exc:
        raise ValueError(f"{path}: corrupt run config: spec: {exc}") from None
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
    ts_path = out / "test_set.json"
    expected = old.get("test_set_sha256", _MISSING)
    if ts_path.exists():
        if run.test_set is None or TestSet.load(ts_path) != run.test_set:
            lines.append("test set: " + ("none" if run.test_set is None else "differs from the "
                                         "run's test_set.json") + (" (the run's: given)" if
                                                                   run.test_set is None else ""))
    elif expected is _MISSING or expected is None:  # the run has none (or an old config)
        if run.test_set is not None:
            lines.append("test set: given (the run's: none)")
    elif run.test_set is None or _test_set_sha(run.test_set) != expected:
        # killed before its test_set.json was written: config.json holds its digest
        lines.append("test set: " + ("none" if run.test_set is None else "differs from the "
                                     "run's (test_set_sha256 in config.json)"))
    old_every = old["checkpoint_every"]
    if checkpoint_every is not None and checkpoint_every != old_every:
        lines.append(f"checkpoint_every: {checkpoint_every} (the run's: {old_every}; leave it "
                     "unset to keep the run's)")
    if lines:
        raise ValueError(f"cannot resume {out}: this is not the same run; differing fields: "
                         + "; ".join(lines))
    return old_every


def _check_out_dir(out: Path, resume: bool) -> None:
    """Refuse ``out`` before anything is written: a file, a dangling symbolic link, or a
    directory that is neither empty nor a run (its leftovers of a kill aside)."""
    if out.is_symlink() and not out.exists():
        raise ValueError(f"out_dir {out} is a dangling symbolic link (to {os.readlink(out)}): "
                         "make its target directory or choose another directory")
    if out.exists() and not out.is_dir():
        raise ValueError(f"out_dir {out} exists and is not a directory")
    if out.is_dir() and not (out / "config.json").exists():
        ignored = {LOCK_NAME, *(p.name for p in leftovers(out) if p.parent == out)}
        if any(p.name not in ignored for p in out.iterdir()):
            what = "resume it" if resume else "write a new run there"
            raise ValueError(f"{out} is not empty and holds no run (no config.json): cannot "
                             f"{what}; nothing there was changed (choose an empty or new "
                             "directory)")


def _check_callbacks(ctx: RunContext, loop_path: Path, state: dict[str, Any]) -> None:
    """Restore the callbacks' states and cross-check them with the counters and the logs."""
    states = state["callbacks"]
    for cb in ctx.callbacks:
        if isinstance(cb, (JsonlLogger, Evaluation, Checkpointer)) and cb.name not in states:
            raise ValueError(f"{loop_path}: corrupt checkpoint: state.callbacks.{cb.name} (the "
                             f"{type(cb).__name__}'s state) is missing")
    try:
        ctx.restore(state)
    except ValueError as exc:
        raise ValueError(f"{loop_path}: corrupt checkpoint: {exc}") from None
    evaluation = next((cb for cb in ctx.callbacks if isinstance(cb, Evaluation)), None)
    for cb in ctx.callbacks:
        if isinstance(cb, Checkpointer) and not cb.next_ckpt > ctx.steps:
            raise ValueError(f"{loop_path}: corrupt checkpoint: state.callbacks.checkpoints."
                             f"next_ckpt is {cb.next_ckpt}, not after its step {ctx.steps}")
        if cb is evaluation and not cb.next_eval > ctx.steps:
            raise ValueError(f"{loop_path}: corrupt checkpoint: state.callbacks.evaluation."
                             f"next_eval is {cb.next_eval}, not after its step {ctx.steps}")
        if isinstance(cb, JsonlLogger):
            cb.check_logs(ctx.out_dir, ctx.steps, ctx.episodes, evaluation)


def _open_run_dir(out: Path, run: Run, resume: bool, cbs: list[Callback],
                  checkpointer: dict[str, Any]) -> RunContext:
    """Prepare ``out`` (locked by the caller) for ``run``; returns the context, restored
    from the last checkpoint on a resume. Everything is validated before anything is
    written: a refused resume leaves every file as it was."""
    spec = run.spec
    cfg_path = out / "config.json"
    if not cfg_path.exists():
        _check_out_dir(out, resume)  # again, now that no other writer can come in between
        every = spec.resolved_checkpoint_every
        run_id = uuid.uuid4().hex
        clean_leftovers(out)
        # the run's identity first (atomically): a kill at any later point leaves a run
        # that --resume continues (config.json holds the test set's digest)
        save_json(cfg_path, _config(run, run_id, every))
        if run.test_set is not None:
            run.test_set.save(out / "test_set.json")
        cbs.append(Checkpointer(every, **checkpointer))
        return RunContext(run, out, run_id, cbs)
    if not resume:
        raise ValueError(f"{out} already holds a run (config.json); pass resume=True "
                         "(tse train --resume) to continue it, or choose another directory")
    old = read_config(out)
    every = _check_resume(out, old, run, spec.checkpoint_every)
    run_id = old["run_id"]
    cbs.append(Checkpointer(every, **checkpointer))
    ctx = RunContext(run, out, run_id, cbs)
    ckpt = latest_checkpoint(out)
    if ckpt is not None:
        done = checkpoint_step(ckpt)
        if spec.total_steps < done:
            raise ValueError(f"cannot resume {out}: total_steps={spec.total_steps} is smaller "
                             f"than the {done} steps of its last checkpoint")
        restore_checkpoint(ckpt, run_id, run.teacher, run.student,
                           check=lambda s: _check_callbacks(ctx, ckpt / "loop.json", s))
    else:
        root = out / "checkpoints"
        ours = [p for p in root.iterdir() if checkpoint_step(p) is not None
                and (p / "loop.json").exists()] if root.is_dir() else []
        if len(ours) > 1:
            raise ValueError(f"{root / 'latest.json'} is missing but {len(ours)} checkpoints are "
                             "there: restore it (a run never loses it) or start a new run")
        # no checkpoint yet (killed before its first): the run starts over, logs emptied
    # everything is validated: now the directory may change
    config = {**old, "spec": {**old["spec"], **{k: spec.to_dict()[k] for k in RESUMABLE_FIELDS}}}
    config["spec"]["checkpoint_every"] = old["spec"]["checkpoint_every"]
    if config != old:
        save_json(cfg_path, config)
    if run.test_set is not None and not (out / "test_set.json").exists():
        run.test_set.save(out / "test_set.json")  # killed before it was written
    clean_leftovers(out)
    if ckpt is not None:  # killed as it pruned: finish the pruning
        prune_checkpoints(out, run_id, checkpointer["keep"])
    return ctx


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
    _check_out_dir(out, resume)
    out.mkdir(parents=True, exist_ok=True)
    with hold_lock(out / LOCK_NAME, f"run directory {out}"):
        ctx = _open_run_dir(out, run, resume, cbs, {"keep": keep_checkpoints,
                                                    "save_buffer": save_buffer})
        _drive(ctx, cbs)
    return _finish(ctx, out)


def _drive(ctx: RunContext, cbs: list[Callback]) -> None:
    try:
        ctx.emit("on_run_start")
        while ctx.steps < ctx.total_steps:
            ctx.emit("on_episode_end", ctx.play_episode())
        ctx.emit("on_run_end")
    finally:
        for cb in reversed(cbs):
            cb.close(ctx)


def _finish(ctx: RunContext, out: Path) -> RunResult:
    if ctx.episodes and not ctx.training_episodes:
        warnings.warn(
            f"{out}: the teacher marked all {ctx.episodes} episodes of the run evaluation-only "
            f"(last_task_eval_only): the student never trained. A teacher that probes before it "
            f"trains (SFL's n_candidates x n_rollouts, say) may need settings that fit the "
            f"budget of {ctx.total_steps} steps", RuntimeWarning, stacklevel=3)
    return RunResult(out_dir=out, steps=ctx.steps, episodes=ctx.episodes,
                     last_evaluation=ctx.last_evaluation)
