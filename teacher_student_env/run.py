"""The CTS training loop: a teacher picks tasks, a student learns on them, for a step budget.

:func:`train` runs the loop and keeps a run directory::

    out_dir/
      config.json          what was run (teacher, student, budget, seed, run id)
      test_set.json        the test set (plain data)
      episodes.jsonl       one line per episode: episode, step, task, return, length, time
      evals.jsonl          one line per evaluation: step, episode, time, returns, percent_mastered
      checkpoints/
        latest.json        which checkpoint is the last complete one
        ckpt-000000050000/ teacher.json (plain data), student.pt (torch) or student.json,
                           loop.json (counters and the log files' byte offsets)
      tb/                  TensorBoard event files (``tensorboard=True``)

Steps
-----
The budget counts the student's environment steps: after each episode the loop reads the
student's ``last_episode_length`` (an int >= 1, as :class:`~teacher_student_env.students.SACStudent`
sets it). A student without that attribute (e.g. a toy student, whose episodes are single
draws) counts one step per episode.

Durability
----------
Each log line goes to disk in a single ``write`` to an append-only file, so a killed run
leaves whole lines. A checkpoint is written into a temporary directory, renamed, and only
then made current through an atomic rename of ``latest.json``. ``resume=True`` loads the
current checkpoint and truncates the logs back to the offsets it recorded, so a run killed
with SIGKILL loses only the steps since its last checkpoint and, with the same seeds on the
CPU, continues exactly as an uninterrupted run would have.
"""

from __future__ import annotations

import json
import os
import shutil
import sys
import time
import uuid
from collections.abc import Iterator
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

from .evaluation import DEFAULT_THRESHOLD, TestSet, evaluate
from .serialization import atomic_write_text, from_plain, load_json, save_json, to_plain

__all__ = [
    "RunResult",
    "episode_steps",
    "latest_checkpoint",
    "load_run",
    "load_student_state",
    "read_jsonl",
    "save_student_state",
    "train",
]

RUN_FORMAT = "teacher_student_env.run"
CKPT_FORMAT = "teacher_student_env.checkpoint"
RUN_VERSION = 1
_CURRENT = object()


@dataclass(frozen=True)
class RunResult:
    """What :func:`train` returns: the run directory, counters and the last evaluation."""

    out_dir: Path
    steps: int
    episodes: int
    last_evaluation: dict[str, Any] | None


# ---------------------------------------------------------------------- logs
class _JsonlLog:
    """An append-only JSON-lines file written one whole line per ``write`` call."""

    def __init__(self, path: Path) -> None:
        self.path = path
        self.fd = os.open(path, os.O_WRONLY | os.O_APPEND | os.O_CREAT, 0o644)

    def write(self, record: dict[str, Any]) -> None:
        data = (json.dumps(record, allow_nan=False) + "\n").encode()
        view = memoryview(data)
        while view:
            n = os.write(self.fd, view)
            view = view[n:]

    def offset(self) -> int:
        return os.fstat(self.fd).st_size

    def flush(self) -> None:
        os.fsync(self.fd)

    def close(self) -> None:
        os.close(self.fd)


def read_jsonl(path: str | os.PathLike) -> list[dict[str, Any]]:
    """The records of a JSON-lines log (a trailing partial line, if any, is ignored)."""
    path = Path(path)
    if not path.exists():
        return []
    out = []
    text = path.read_text()
    lines = text.split("\n")
    for i, line in enumerate(lines):
        if not line:
            continue
        try:
            out.append(json.loads(line))
        except json.JSONDecodeError:
            if i == len(lines) - 1:  # an unterminated last line
                break
            raise ValueError(f"{path}: corrupt line {i + 1}") from None
    return out


# ---------------------------------------------------------------------- student state files
def _has_tensors(obj: Any) -> bool:
    if type(obj).__module__.startswith("torch"):
        return True
    if isinstance(obj, dict):
        return any(_has_tensors(v) for v in obj.values())
    if isinstance(obj, (list, tuple)):
        return any(_has_tensors(v) for v in obj)
    return False


def _encode_mixed(obj: Any) -> Any:
    """Numpy arrays to tagged plain data, tensors and containers kept (for torch.save)."""
    if type(obj).__module__.startswith("torch"):
        return obj
    if isinstance(obj, dict):
        return {k: _encode_mixed(v) for k, v in obj.items()}  # keys kept (optimizer ids are ints)
    if isinstance(obj, tuple):
        return tuple(_encode_mixed(v) for v in obj)
    if isinstance(obj, list):
        return [_encode_mixed(v) for v in obj]
    return to_plain(obj)


def save_student_state(path: str | os.PathLike, envelope: dict[str, Any]) -> Path:
    """Write ``envelope`` (whose ``"state"`` is a student's ``state_dict()``).

    Torch tensors anywhere: ``torch.save`` to ``<path>.pt`` (load with ``weights_only=True``);
    otherwise plain JSON to ``<path>.json``. Returns the file written.
    """
    path = Path(path)
    if _has_tensors(envelope):
        import torch

        out = path.with_suffix(".pt")
        with open(out, "wb") as fh:
            torch.save(_encode_mixed(envelope), fh)
            fh.flush()
            os.fsync(fh.fileno())
        return out
    out = path.with_suffix(".json")
    save_json(out, envelope)
    return out


def load_student_state(path: str | os.PathLike) -> dict[str, Any]:
    """Read a file written by :func:`save_student_state`; ValueError naming the file when it
    is truncated, not a checkpoint, or not loadable with ``weights_only=True``."""
    path = Path(path)
    if path.suffix == ".pt":
        try:
            import torch
        except ImportError:
            raise ImportError(
                f"{path} holds torch tensors: pip install 'teacher-student-env[torchrl]'"
            ) from None
        try:
            data = torch.load(path, weights_only=True, map_location="cpu")
        except Exception as exc:  # torch raises several kinds for bad files  # noqa: BLE001 (torch raises several kinds for bad files)
            raise ValueError(
                f"{path}: not a readable student checkpoint (truncated, corrupt or not written "
                f"by torch.save of plain state): {type(exc).__name__}: {str(exc)[:200]}"
            ) from None
        data = from_plain(data)
    else:
        try:
            data = load_json(path)
        except (OSError, UnicodeDecodeError) as exc:
            raise ValueError(f"{path}: not a readable student checkpoint: {exc}") from None
    if not isinstance(data, dict) or data.get("format") != CKPT_FORMAT or data.get("kind") != "student":
        raise ValueError(f"{path}: not a student checkpoint of a teacher_student_env run")
    return data


def episode_steps(student: Any) -> int:
    """Steps one finished episode counts for: ``student.last_episode_length`` when it is an
    int >= 1, else 1 (students without environment steps)."""
    n = getattr(student, "last_episode_length", None)
    if isinstance(n, (int, np.integer)) and not isinstance(n, bool) and n >= 1:
        return int(n)
    return 1


# ---------------------------------------------------------------------- checkpoints
def latest_checkpoint(out_dir: str | os.PathLike) -> Path | None:
    """The directory of the run's last complete checkpoint (None when there is none)."""
    out_dir = Path(out_dir)
    pointer = out_dir / "checkpoints" / "latest.json"
    if not pointer.exists():
        return None
    data = load_json(pointer)
    if not isinstance(data, dict) or "checkpoint" not in data:
        raise ValueError(f"{pointer}: not a checkpoint pointer")
    ckpt = out_dir / "checkpoints" / str(data["checkpoint"])
    if not ckpt.is_dir():
        raise ValueError(f"{pointer} names {ckpt.name}, which does not exist")
    return ckpt


def _describe(obj: Any) -> dict[str, Any]:
    desc: dict[str, Any] = {"class": type(obj).__name__}
    if hasattr(obj, "name") and isinstance(obj.name, str):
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


def load_run(out_dir: str | os.PathLike) -> dict[str, Any]:
    """A run directory's config, test set, episode and evaluation records."""
    out_dir = Path(out_dir)
    cfg_path = out_dir / "config.json"
    if not cfg_path.exists():
        raise ValueError(f"{out_dir} is not a run directory (no config.json)")
    config = load_json(cfg_path)
    ts_path = out_dir / "test_set.json"
    return {
        "config": config,
        "test_set": TestSet.load(ts_path) if ts_path.exists() else None,
        "episodes": read_jsonl(out_dir / "episodes.jsonl"),
        "evals": read_jsonl(out_dir / "evals.jsonl"),
    }


# ---------------------------------------------------------------------- progress
class _Progress:
    def __init__(self, enabled: bool, total: int, initial: int) -> None:
        self.enabled = enabled
        self.bar = None
        self.last_print = 0.0
        self.total = total
        self.t0 = time.perf_counter()
        self.s0 = initial
        if not enabled:
            return
        try:
            from tqdm.auto import tqdm
        except ImportError:
            tqdm = None
        if tqdm is not None:
            self.bar = tqdm(total=total, initial=initial, unit="step", dynamic_ncols=True,
                            smoothing=0.1)

    def update(self, steps: int, episodes: int, last_eval: float | None) -> None:
        if not self.enabled:
            return
        ev = "-" if last_eval is None else f"{last_eval:.1f}%"
        if self.bar is not None:
            self.bar.set_postfix(episodes=episodes, mastered=ev, refresh=False)
            self.bar.update(max(0, min(steps, self.total) - self.bar.n))  # tqdm computes the speed
            return
        now = time.perf_counter()
        if now - self.last_print < 2.0 and steps < self.total:
            return
        self.last_print = now
        speed = (steps - self.s0) / max(now - self.t0, 1e-9)
        print(
            f"step {steps}/{self.total} ({100.0 * steps / self.total:.1f}%) | episodes "
            f"{episodes} | mastered {ev} | {speed:.0f} steps/s",
            file=sys.stderr,
            flush=True,
        )

    def close(self) -> None:
        if self.bar is not None:
            self.bar.close()


# ---------------------------------------------------------------------- train
def _check_pos_int(value: Any, name: str, allow_none: bool = False) -> int | None:
    if value is None and allow_none:
        return None
    if isinstance(value, float) and value.is_integer():
        value = int(value)
    if isinstance(value, bool) or not isinstance(value, (int, np.integer)) or value < 1:
        raise ValueError(f"{name} must be an int >= 1{' or None' if allow_none else ''}; got {value!r}")
    return int(value)


def train(
    teacher: Any,
    student: Any,
    *,
    total_steps: int,
    eval_every: int | None,
    test_set: TestSet | None,
    seed: int | None,
    out_dir: str | os.PathLike,
    checkpoint_every: int | None = None,
    resume: bool = False,
    progress: bool = True,
    tensorboard: bool = False,
    threshold: float = DEFAULT_THRESHOLD,
    save_buffer: bool = True,
    keep_checkpoints: int = 2,
    config: dict[str, Any] | None = None,
) -> RunResult:
    """Run the CTS loop until the student has taken ``total_steps`` steps.

    Each episode: ``task = teacher.sample_task()``, ``r = student.run_episode(task)``,
    ``teacher.update(task, r)``; the step counter grows by :func:`episode_steps`.

    Parameters
    ----------
    teacher:
        A :class:`~teacher_student_env.teacher.Teacher` (plain-data ``state_dict``).
    student:
        Any :class:`~teacher_student_env.student.Student`.
    total_steps:
        Budget in student steps (>= 1); the episode that crosses it is finished.
    eval_every:
        Evaluate on ``test_set`` at step 0, each time the counter passes a multiple of
        ``eval_every``, and at the end (None: only at 0 and at the end).
    test_set:
        The :class:`~teacher_student_env.evaluation.TestSet` (None: no evaluations).
    seed:
        The run's seed: recorded in the config and checked on resume (the teacher and the
        student own their generators, seeded when they were built).
    out_dir:
        The run directory (created). A directory holding a run needs ``resume=True``.
    checkpoint_every:
        Checkpoint each time the counter passes a multiple of this (default: ``eval_every``,
        or ``total_steps // 10`` without evaluations), and at the end.
    resume:
        Continue the run in ``out_dir`` from its last checkpoint (from the start if it has
        none). ``teacher`` and ``student`` must be built as for the original run; the budget
        may be raised.
    progress:
        Show a progress bar (tqdm when installed, else a line on stderr every 2 s).
    tensorboard:
        Also write TensorBoard events under ``out_dir/tb`` (learning curve, evaluations, the
        teacher's task distribution); needs the ``tensorboard`` package.
    threshold:
        Mastery threshold of the evaluations (return strictly above it).
    save_buffer:
        Checkpoint the student's replay buffer too (``state_dict(include_buffer=...)`` where the
        student accepts it); needed for an exact resume.
    keep_checkpoints:
        How many checkpoints to keep (>= 1).
    config:
        Extra plain data stored in ``config.json`` under ``"extra"`` (the command line keeps
        what it needs to rebuild the teacher and the student there).
    """
    total_steps = _check_pos_int(total_steps, "total_steps")
    eval_every = _check_pos_int(eval_every, "eval_every", allow_none=True)
    checkpoint_every = _check_pos_int(checkpoint_every, "checkpoint_every", allow_none=True)
    keep_checkpoints = _check_pos_int(keep_checkpoints, "keep_checkpoints")
    if checkpoint_every is None:
        checkpoint_every = eval_every if eval_every is not None else max(1, total_steps // 10)
    if test_set is not None and not isinstance(test_set, TestSet):
        raise ValueError(f"test_set must be a TestSet or None; got {type(test_set).__name__}")
    if seed is not None and (isinstance(seed, bool) or not isinstance(seed, (int, np.integer)) or seed < 0):
        raise ValueError(f"seed must be a non-negative int or None; got {seed!r}")
    for name in ("sample_task", "update", "state_dict", "load_state_dict"):
        if not callable(getattr(teacher, name, None)):
            raise ValueError(f"teacher must have a {name}() method (a Teacher)")  # noqa: TRY004
    for name in ("run_episode", "evaluate", "state_dict", "load_state_dict"):
        if not callable(getattr(student, name, None)):
            raise ValueError(f"student must have a {name}() method (a Student)")  # noqa: TRY004
    thr = float(threshold)
    out = Path(out_dir)
    out.mkdir(parents=True, exist_ok=True)
    cfg_path = out / "config.json"

    base_config = {
        "format": RUN_FORMAT,
        "version": RUN_VERSION,
        "seed": None if seed is None else int(seed),
        "total_steps": total_steps,
        "eval_every": eval_every,
        "checkpoint_every": checkpoint_every,
        "threshold": thr,
        "teacher": _describe(teacher),
        "student": _describe(student),
        "extra": to_plain(config) if config is not None else None,
    }

    state = {"steps": 0, "episodes": 0, "elapsed": 0.0, "next_eval": 0, "next_ckpt": checkpoint_every,
             "last_eval": None, "offsets": {"episodes": 0, "evals": 0}}
    if cfg_path.exists():
        if not resume:
            raise ValueError(
                f"{out} already holds a run (config.json); pass resume=True to continue it or "
                "choose another out_dir"
            )
        old = load_json(cfg_path)
        if not isinstance(old, dict) or old.get("format") != RUN_FORMAT:
            raise ValueError(f"{cfg_path}: not a teacher_student_env run config")
        for key in ("seed", "eval_every", "threshold"):
            if old.get(key) != base_config[key]:
                raise ValueError(
                    f"cannot resume {out}: {key}={base_config[key]!r} differs from the run's "
                    f"{old.get(key)!r}"
                )
        for key in ("teacher", "student"):
            if old[key].get("class") != base_config[key]["class"]:
                raise ValueError(
                    f"cannot resume {out}: the {key} is a {base_config[key]['class']}, the run's "
                    f"was a {old[key].get('class')}"
                )
        run_id = old["run_id"]
        if test_set is not None:
            ts_path = out / "test_set.json"
            if ts_path.exists() and TestSet.load(ts_path) != test_set:
                raise ValueError(f"cannot resume {out}: test_set differs from the run's test_set.json")
        old_ckpt_every = old.get("checkpoint_every", checkpoint_every)
        base_config["run_id"] = run_id
        base_config["checkpoint_every"] = old_ckpt_every
        checkpoint_every = old_ckpt_every
        state["next_ckpt"] = checkpoint_every
        ckpt = latest_checkpoint(out)
        if ckpt is not None:
            state = _restore(ckpt, run_id, teacher, student)
    else:
        if resume and any(out.iterdir()):
            raise ValueError(f"cannot resume {out}: it holds no config.json")
        run_id = uuid.uuid4().hex
        base_config["run_id"] = run_id
        if test_set is not None:
            test_set.save(out / "test_set.json")
    save_json(cfg_path, base_config)

    # Logs back to the checkpoint (or empty without one).
    for name in ("episodes", "evals"):
        path = out / f"{name}.jsonl"
        if path.exists():
            os.truncate(path, state["offsets"][name])
    ep_log = _JsonlLog(out / "episodes.jsonl")
    ev_log = _JsonlLog(out / "evals.jsonl")
    tb = _TensorBoard(out / "tb", purge_step=state["steps"]) if tensorboard else None

    steps, episodes = state["steps"], state["episodes"]
    next_eval, next_ckpt = state["next_eval"], state["next_ckpt"]
    last_eval = state["last_eval"]
    elapsed0 = state["elapsed"]
    t0 = time.perf_counter()
    bar = _Progress(progress, total_steps, steps)
    recent_tasks: list[np.ndarray] = []

    def wall() -> float:
        return elapsed0 + (time.perf_counter() - t0)

    def run_eval() -> dict[str, Any]:
        ev = evaluate(student, test_set, threshold=thr).to_dict()
        rec = {"step": steps, "episode": episodes, "time": wall(), **ev}
        ev_log.write(rec)
        if tb is not None:
            tb.evaluation(rec, recent_tasks, teacher)
            recent_tasks.clear()
        return rec

    def checkpoint(offsets: dict[str, int] | None = None, ev: Any = _CURRENT) -> None:
        _write_checkpoint(
            out, run_id, teacher, student, save_buffer, keep_checkpoints,
            {
                "steps": steps, "episodes": episodes, "elapsed": wall(), "next_eval": next_eval,
                "next_ckpt": next_ckpt, "last_eval": last_eval if ev is _CURRENT else ev,
                "offsets": offsets or {"episodes": ep_log.offset(), "evals": ev_log.offset()},
            },
        )

    try:
        if test_set is not None and steps == 0 and next_eval == 0:
            last_eval = run_eval()
        if next_eval == 0:
            next_eval = eval_every if eval_every is not None else total_steps + 1
        while steps < total_steps:
            t_ep = time.perf_counter()
            task = teacher.sample_task()
            ret = float(student.run_episode(task))
            teacher.update(task, ret)
            length = episode_steps(student)
            steps += length
            episodes += 1
            ep_log.write({
                "episode": episodes, "step": steps, "task": [float(v) for v in task],
                "return": ret, "length": length, "duration": time.perf_counter() - t_ep,
                "time": wall(),
            })
            if tb is not None:
                tb.episode(steps, ret, length)
                recent_tasks.append(np.asarray(task, dtype=np.float64))
            if test_set is not None and eval_every is not None and steps >= next_eval:
                last_eval = run_eval()
            while eval_every is not None and next_eval <= steps:
                next_eval += eval_every
            due_ckpt = steps >= next_ckpt
            while next_ckpt <= steps:
                next_ckpt += checkpoint_every
            if due_ckpt and steps < total_steps:
                checkpoint()
            bar.update(steps, episodes, None if last_eval is None else last_eval["percent_mastered"])
        # The end-of-budget evaluation is off the schedule: the final checkpoint points before
        # it, so that a resume with a larger budget continues as an uninterrupted run would.
        offsets = {"episodes": ep_log.offset(), "evals": ev_log.offset()}
        scheduled_eval = last_eval
        if test_set is not None and (last_eval is None or last_eval["step"] != steps):
            last_eval = run_eval()
        checkpoint(offsets, scheduled_eval)
    finally:
        bar.close()
        ep_log.close()
        ev_log.close()
        if tb is not None:
            tb.close()
    return RunResult(out_dir=out, steps=steps, episodes=episodes, last_evaluation=last_eval)


def _write_checkpoint(
    out: Path, run_id: str, teacher: Any, student: Any, save_buffer: bool, keep: int,
    loop_state: dict[str, Any],
) -> None:
    root = out / "checkpoints"
    root.mkdir(exist_ok=True)
    name = f"ckpt-{loop_state['steps']:012d}"
    tmp = root / f".{name}.{uuid.uuid4().hex[:8]}.tmp"
    tmp.mkdir()
    head = {"format": CKPT_FORMAT, "run_id": run_id, "step": loop_state["steps"]}
    save_json(tmp / "teacher.json", {**head, "kind": "teacher", "state": teacher.state_dict()})
    if _accepts(student.state_dict, "include_buffer"):
        sstate = student.state_dict(include_buffer=save_buffer)
    else:
        sstate = student.state_dict()
    student_file = save_student_state(tmp / "student", {**head, "kind": "student", "state": sstate})
    save_json(tmp / "loop.json", {**head, "kind": "loop", "student_file": student_file.name,
                                   "state": loop_state})
    final = root / name
    if final.exists():
        shutil.rmtree(final)
    os.replace(tmp, final)
    atomic_write_text(root / "latest.json", json.dumps({"checkpoint": name, "step": loop_state["steps"],
                                                        "run_id": run_id}))
    ckpts = sorted(p for p in root.iterdir() if p.is_dir() and p.name.startswith("ckpt-"))
    for old in ckpts[:-keep]:
        shutil.rmtree(old, ignore_errors=True)
    for stale in root.glob(".ckpt-*.tmp"):
        shutil.rmtree(stale, ignore_errors=True)


def _accepts(fn: Any, name: str) -> bool:
    import inspect

    try:
        return name in inspect.signature(fn).parameters
    except (TypeError, ValueError):
        return False


def _check_head(data: Any, path: Path, kind: str, run_id: str) -> dict[str, Any]:
    if not isinstance(data, dict) or data.get("format") != CKPT_FORMAT or data.get("kind") != kind:
        raise ValueError(f"{path}: not a {kind} checkpoint of a teacher_student_env run")
    if data.get("run_id") != run_id:
        raise ValueError(
            f"{path}: checkpoint belongs to another run (run id {data.get('run_id')!r}, this run "
            f"is {run_id!r})"
        )
    return data


def _restore(ckpt: Path, run_id: str, teacher: Any, student: Any) -> dict[str, Any]:
    loop = _check_head(load_json(ckpt / "loop.json"), ckpt / "loop.json", "loop", run_id)
    tdata = _check_head(load_json(ckpt / "teacher.json"), ckpt / "teacher.json", "teacher", run_id)
    spath = ckpt / str(loop.get("student_file", "student.pt"))
    sdata = _check_head(load_student_state(spath), spath, "student", run_id)
    for name, data in (("teacher", tdata), ("student", sdata)):
        if data.get("step") != loop.get("step"):
            raise ValueError(f"{ckpt}: the {name} file is from step {data.get('step')}, not {loop.get('step')}")
    try:
        teacher.load_state_dict(tdata["state"])
    except ValueError as exc:
        raise ValueError(f"{ckpt / 'teacher.json'}: {exc}") from None
    try:
        student.load_state_dict(sdata["state"])
    except ValueError as exc:
        raise ValueError(f"{spath}: {exc}") from None
    return dict(loop["state"])


# ---------------------------------------------------------------------- tensorboard
class _TensorBoard:
    def __init__(self, log_dir: Path, purge_step: int) -> None:
        try:
            from torch.utils.tensorboard import SummaryWriter
        except ImportError as exc:
            raise ImportError(
                "tensorboard=True needs torch and tensorboard: pip install "
                "'teacher-student-env[torchrl]' tensorboard"
            ) from exc
        self.writer = SummaryWriter(log_dir=str(log_dir), purge_step=purge_step or None)

    def episode(self, step: int, ret: float, length: int) -> None:
        self.writer.add_scalar("train/return", ret, step)
        self.writer.add_scalar("train/episode_length", length, step)

    def evaluation(self, rec: dict[str, Any], tasks: list[np.ndarray], teacher: Any) -> None:
        step = rec["step"]
        self.writer.add_scalar("eval/percent_mastered", rec["percent_mastered"], step)
        self.writer.add_scalar("eval/mean_return", rec["mean_return"], step)
        if tasks:
            arr = np.stack(tasks)
            names = _dim_names(teacher, arr.shape[1])
            for i, name in enumerate(names):
                self.writer.add_histogram(f"teacher/task_{name}", arr[:, i], step)
        self.writer.flush()

    def close(self) -> None:
        self.writer.close()


def _dim_names(teacher: Any, d: int) -> tuple[str, ...]:
    from .spaces import dim_names

    space = getattr(teacher, "task_space", None)
    return dim_names(space) if space is not None else tuple(f"p{i}" for i in range(d))


def iter_records(path: str | os.PathLike) -> Iterator[dict[str, Any]]:
    """Iterate over the records of a JSON-lines log (see :func:`read_jsonl`)."""
    yield from read_jsonl(path)
