"""The files of a run directory: JSON-lines logs, student state files, checkpoints.

Layout (written by :func:`teacher_student_env.run.train`)::

    out_dir/
      config.json          what was run: format, run id, the RunSpec, resolved threshold,
                           checkpoint interval and teacher parameters, teacher/student classes
      test_set.json        the test set (plain data)
      episodes.jsonl       one line per episode: episode, step, task, return, length, duration, time
      evals.jsonl          one line per evaluation: step, episode, time, returns, threshold,
                           percent_mastered, mean_return
      progress.json        (optional) the ProgressFile callback's last report
      checkpoints/
        latest.json        which checkpoint is the last complete one
        ckpt-000000050000/ teacher.json (plain data; arrays of 4,096+ elements in teacher.npz),
                           student.pt (torch) or student.json,
                           antagonist.pt or antagonist.json (PAIRED's second student),
                           loop.json (counters and every stateful callback's state, the
                           logs' byte offsets included)
      tb/                  TensorBoard event files (the TensorBoard callback)

Durability: each log line goes to disk in a single ``write`` to an append-only file, so a
killed run leaves whole lines; the logs are fsynced before each checkpoint. A checkpoint is
written into a temporary directory (files fsynced), renamed, and only then made current by an
atomic rename of ``latest.json``.
"""

from __future__ import annotations

import json
import os
import shutil
import uuid
from collections.abc import Iterator
from pathlib import Path
from typing import Any

import numpy as np

from ..serialization import (
    atomic_write_text,
    from_plain,
    load_json,
    load_state,
    save_json,
    save_state,
    to_plain,
)

__all__ = [
    "CKPT_FORMAT",
    "RUN_FORMAT",
    "JsonlLog",
    "episode_steps",
    "iter_records",
    "latest_checkpoint",
    "load_student_state",
    "read_checkpoint",
    "read_jsonl",
    "save_student_state",
    "write_checkpoint",
]

RUN_FORMAT = "teacher_student_env.run"
CKPT_FORMAT = "teacher_student_env.checkpoint"
#: config.json version 2: the RunSpec under "spec" (version 1 kept the CLI's spec in "extra").
RUN_VERSION = 2
CKPT_PREFIX = "ckpt-"


# ---------------------------------------------------------------------- logs
class JsonlLog:
    """An append-only JSON-lines file written one whole line per ``write`` call.

    ``flush()`` makes what was written durable (``fsync``); the training driver calls it
    before every checkpoint, so a checkpoint never points past the log on disk.
    """

    def __init__(self, path: Path) -> None:
        self.path = Path(path)
        self.fd = os.open(self.path, os.O_WRONLY | os.O_APPEND | os.O_CREAT, 0o644)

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
        except Exception as exc:  # noqa: BLE001 (torch raises several kinds for bad files)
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
def iter_records(path: str | os.PathLike) -> Iterator[dict[str, Any]]:
    """Iterate over the records of a JSON-lines log (see :func:`read_jsonl`)."""
    yield from read_jsonl(path)


# ---------------------------------------------------------------------- checkpoints
def latest_checkpoint(out_dir: str | os.PathLike) -> Path | None:
    """The directory of the run's last complete checkpoint (None when there is none)."""
    out_dir = Path(out_dir)
    pointer = out_dir / "checkpoints" / "latest.json"
    if not pointer.exists():
        return None
    try:
        data = load_json(pointer)
    except (OSError, ValueError, UnicodeDecodeError) as exc:
        raise ValueError(f"{pointer}: not a checkpoint pointer ({exc})") from None
    if not isinstance(data, dict) or "checkpoint" not in data:
        raise ValueError(f"{pointer}: not a checkpoint pointer")
    ckpt = out_dir / "checkpoints" / str(data["checkpoint"])
    if not ckpt.is_dir():
        raise ValueError(f"{pointer} names {ckpt.name}, which does not exist")
    return ckpt


def checkpoint_step(path: Path) -> int | None:
    """The step in a ``ckpt-<step>`` directory name (None for other names)."""
    name = path.name
    if not name.startswith(CKPT_PREFIX):
        return None
    try:
        return int(name[len(CKPT_PREFIX):])
    except ValueError:
        return None


def _accepts(fn: Any, name: str) -> bool:
    import inspect

    try:
        return name in inspect.signature(fn).parameters
    except (TypeError, ValueError):
        return False


def _owner(ckpt: Path) -> str | None:
    try:
        data = load_json(ckpt / "loop.json")
    except (OSError, ValueError, UnicodeDecodeError):
        return None
    return data.get("run_id") if isinstance(data, dict) else None


def write_checkpoint(
    out: Path, run_id: str, teacher: Any, student: Any, loop_state: dict[str, Any], *,
    save_buffer: bool = True, keep: int = 2,
) -> Path:
    """Write ``checkpoints/ckpt-<steps>/`` (teacher, student, ``loop_state``), make it current,
    and delete this run's older checkpoints beyond the last ``keep``. Checkpoints of another
    run id, and anything else in ``checkpoints/``, are never deleted."""
    root = out / "checkpoints"
    root.mkdir(exist_ok=True)
    name = f"{CKPT_PREFIX}{loop_state['steps']:012d}"
    tmp = root / f".{name}.{uuid.uuid4().hex[:8]}.tmp"
    tmp.mkdir()
    head = {"format": CKPT_FORMAT, "run_id": run_id, "step": loop_state["steps"]}
    # large arrays (a neural teacher's weights) go to teacher.npz beside it
    save_state(tmp / "teacher.json", {**head, "kind": "teacher", "state": teacher.state_dict()})
    if _accepts(student.state_dict, "include_buffer"):
        sstate = student.state_dict(include_buffer=save_buffer)
    else:
        sstate = student.state_dict()
    student_file = save_student_state(tmp / "student", {**head, "kind": "student", "state": sstate})
    antagonist = getattr(teacher, "antagonist", None)  # PAIRED's second student
    if antagonist is not None:
        if _accepts(antagonist.state_dict, "include_buffer"):
            astate = antagonist.state_dict(include_buffer=save_buffer)
        else:
            astate = antagonist.state_dict()
        save_student_state(tmp / "antagonist", {**head, "kind": "student", "state": astate})
    save_json(tmp / "loop.json", {**head, "kind": "loop", "student_file": student_file.name,
                                   "state": loop_state})
    final = root / name
    if final.exists():
        if _owner(final) != run_id:
            shutil.rmtree(tmp, ignore_errors=True)
            raise ValueError(f"{final} exists and was not written by this run; refusing to replace it")
        shutil.rmtree(final)
    os.replace(tmp, final)
    atomic_write_text(root / "latest.json", json.dumps({"checkpoint": name, "step": loop_state["steps"],
                                                        "run_id": run_id}))
    ours = sorted(
        (p for p in root.iterdir() if p.is_dir() and checkpoint_step(p) is not None
         and _owner(p) == run_id),
        key=checkpoint_step,
    )
    for old in ours[:-keep]:
        if old != final:
            shutil.rmtree(old, ignore_errors=True)
    for stale in root.glob(f".{CKPT_PREFIX}*.tmp"):
        shutil.rmtree(stale, ignore_errors=True)
    return final


def _check_head(data: Any, path: Path, kind: str, run_id: str) -> dict[str, Any]:
    if not isinstance(data, dict) or data.get("format") != CKPT_FORMAT or data.get("kind") != kind:
        raise ValueError(f"{path}: not a {kind} checkpoint of a teacher_student_env run")
    if data.get("run_id") != run_id:
        raise ValueError(
            f"{path}: checkpoint belongs to another run (run id {data.get('run_id')!r}, this run "
            f"is {run_id!r})"
        )
    return data


def _load_json_file(path: Path) -> Any:
    try:
        return load_json(path)
    except (OSError, UnicodeDecodeError, ValueError) as exc:
        raise ValueError(f"{path}: not readable JSON ({exc})") from None


def read_teacher_file(path: Path) -> Any:
    """The teacher file of a checkpoint (``teacher.json`` and its ``teacher.npz``, written by
    :func:`~teacher_student_env.serialization.save_state`); ValueError naming the file."""
    try:
        return load_state(path)
    except (OSError, UnicodeDecodeError, ValueError) as exc:
        raise ValueError(f"{path}: not a readable teacher checkpoint of a teacher_student_env "
                         f"run ({exc})") from None


def read_checkpoint(ckpt: Path, run_id: str) -> tuple[dict[str, Any], dict[str, Any], dict[str, Any], Path]:
    """``(loop_state, teacher_state, student_state, student_file)`` of a checkpoint of
    ``run_id``; ValueError naming the file when one is missing, corrupt or of another run."""
    loop = _check_head(_load_json_file(ckpt / "loop.json"), ckpt / "loop.json", "loop", run_id)
    tdata = _check_head(read_teacher_file(ckpt / "teacher.json"), ckpt / "teacher.json", "teacher",
                        run_id)
    spath = ckpt / str(loop.get("student_file", "student.pt"))
    sdata = _check_head(load_student_state(spath), spath, "student", run_id)
    for name, data in (("teacher", tdata), ("student", sdata)):
        if data.get("step") != loop.get("step"):
            raise ValueError(f"{ckpt}: the {name} file is from step {data.get('step')}, not {loop.get('step')}")
    state = loop.get("state")
    if not isinstance(state, dict) or not isinstance(state.get("steps"), int):
        raise ValueError(f"{ckpt / 'loop.json'}: no loop state")  # noqa: TRY004 (a bad file)
    return state, tdata["state"], sdata["state"], spath


def restore_checkpoint(ckpt: Path, run_id: str, teacher: Any, student: Any) -> dict[str, Any]:
    """Load a checkpoint into ``teacher`` and ``student``; returns the loop state."""
    state, tstate, sstate, spath = read_checkpoint(ckpt, run_id)
    try:
        teacher.load_state_dict(tstate)
    except (TypeError, ValueError) as exc:
        raise ValueError(f"{ckpt / 'teacher.json'}: {exc}") from None
    antagonist = getattr(teacher, "antagonist", None)  # PAIRED's second student
    astate, apath = None, None
    if antagonist is not None:
        found = sorted(ckpt.glob("antagonist.*"))
        if len(found) != 1:
            raise ValueError(f"{ckpt}: the teacher has an antagonist but the checkpoint holds "
                             f"{len(found)} antagonist files (expected antagonist.json or .pt)")
        apath = found[0]
        adata = _check_head(load_student_state(apath), apath, "student", run_id)
        if adata.get("step") != state.get("steps"):
            raise ValueError(f"{ckpt}: the antagonist file is from step {adata.get('step')}, "
                             f"not {state.get('steps')}")
        astate = adata["state"]
    try:
        student.load_state_dict(sstate)
    except (TypeError, ValueError) as exc:
        raise ValueError(f"{spath}: {exc}") from None
    if antagonist is not None:
        try:
            antagonist.load_state_dict(astate)
        except (TypeError, ValueError) as exc:
            raise ValueError(f"{apath}: {exc}") from None
    return state
