"""The files of a run directory: JSON-lines logs, student state files, checkpoints.

Layout (written by :func:`teacher_student_env.run.train`)::

    out_dir/
      .lock                while a process writes the run: its pid (run.lock.hold_lock)
      config.json          what was run: format, run id, the RunSpec, resolved threshold,
                           checkpoint interval and teacher parameters, teacher/student classes,
                           the test set's SHA-256 (written first: the run's identity)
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
atomic rename of ``latest.json``. Pruning renames a checkpoint to ``.ckpt-*.deleting`` before
deleting it; the lock holder removes such leftovers of a kill when it starts
(:func:`clean_leftovers`).
"""

from __future__ import annotations

import json
import math
import os
import shutil
import uuid
from collections.abc import Callable, Iterator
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
    """The directory of the run's last complete checkpoint (None when there is none).

    ValueError naming ``checkpoints/latest.json`` when it is corrupt: not an object, a
    ``checkpoint`` that is not a ``ckpt-<step>`` name of that directory, a ``step`` other than
    the name's, or a checkpoint that does not exist. Read while another process checkpoints
    and prunes, a pointer whose checkpoint was just pruned is read again (the newer one)."""
    out_dir = Path(out_dir)
    pointer = out_dir / "checkpoints" / "latest.json"
    for attempt in range(5):
        if not pointer.exists():
            return None
        try:
            data = load_json(pointer)
        except FileNotFoundError:
            continue
        except (OSError, ValueError, UnicodeDecodeError) as exc:
            raise ValueError(f"{pointer}: not a checkpoint pointer ({exc})") from None
        if not isinstance(data, dict) or "checkpoint" not in data:
            raise ValueError(f"{pointer}: not a checkpoint pointer (no 'checkpoint' field)")
        name = data["checkpoint"]
        if not isinstance(name, str) or Path(name).name != name or checkpoint_step(Path(name)) is None:
            raise ValueError(f"{pointer}: corrupt checkpoint pointer: 'checkpoint' must be a "
                             f"ckpt-<step> name in {pointer.parent}; got {name!r}")
        step = data.get("step", checkpoint_step(Path(name)))
        if type(step) is not int or step != checkpoint_step(Path(name)):
            raise ValueError(f"{pointer}: corrupt checkpoint pointer: 'step' is {step!r} but it "
                             f"names {name}")
        ckpt = out_dir / "checkpoints" / name
        if ckpt.is_dir():
            return ckpt
        if attempt == 4 or not _pointer_moved(pointer, name):
            raise ValueError(f"{pointer} names {name}, which does not exist")
    return None


def _pointer_moved(pointer: Path, name: str) -> bool:
    try:
        data = load_json(pointer)
    except (OSError, ValueError, UnicodeDecodeError):
        return True
    return not isinstance(data, dict) or data.get("checkpoint") != name


def checkpoint_step(path: Path) -> int | None:
    """The step in a ``ckpt-<step>`` directory name (None for other names)."""
    name = path.name
    if not name.startswith(CKPT_PREFIX):
        return None
    digits = name[len(CKPT_PREFIX):]
    return int(digits) if digits.isdigit() and digits.isascii() else None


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


def remove_tree(path: Path) -> None:
    """Delete a directory so that no kill leaves it half-deleted under its name: it is
    renamed to a hidden ``.<name>.<hex>.deleting`` first (atomic), then deleted; a kill
    during the deletion leaves only that hidden name, which :func:`clean_leftovers` removes."""
    trash = path.parent / f".{path.name}.{uuid.uuid4().hex[:8]}.deleting"
    os.rename(path, trash)
    shutil.rmtree(trash, ignore_errors=True)


#: Leftovers of an interrupted writer: temporary checkpoints, half-deleted ones and the
#: temporary files of atomic writes of the files ``train`` owns (never anything else).
_LEFTOVERS = {
    ".": [".config.json.*.tmp", ".test_set.json.*.tmp", ".progress.json.*.tmp"],
    "checkpoints": [f".{CKPT_PREFIX}*.tmp", f".{CKPT_PREFIX}*.deleting", ".latest.json.*.tmp"],
}


def leftovers(out: Path) -> list[Path]:
    """What an interrupted writer left in the run directory ``out`` (see :func:`clean_leftovers`)."""
    found = []
    for sub, patterns in _LEFTOVERS.items():
        root = out / sub
        if root.is_dir():
            for pattern in patterns:
                found.extend(root.glob(pattern))
    return sorted(found)


def clean_leftovers(out: Path) -> None:
    """Remove what an interrupted writer (a kill, a full disk) left behind: temporary and
    half-deleted checkpoint directories, temporary files of atomic writes. Called by the
    holder of the run directory's lock only (so no other writer's temporary file goes)."""
    for path in leftovers(out):
        if path.is_dir() and not path.is_symlink():
            shutil.rmtree(path, ignore_errors=True)
        else:
            path.unlink(missing_ok=True)


def write_checkpoint(
    out: Path, run_id: str, teacher: Any, student: Any, loop_state: dict[str, Any], *,
    save_buffer: bool = True, keep: int = 2,
) -> Path:
    """Write ``checkpoints/ckpt-<steps>/`` (teacher, student, ``loop_state``), make it current,
    and delete this run's older checkpoints beyond the last ``keep``. Checkpoints of another
    run id, and anything else in ``checkpoints/``, are never deleted. A failure (a full disk:
    OSError) removes the temporary directory and leaves the previous checkpoint current."""
    root = out / "checkpoints"
    root.mkdir(exist_ok=True)
    name = f"{CKPT_PREFIX}{loop_state['steps']:012d}"
    tmp = root / f".{name}.{uuid.uuid4().hex[:8]}.tmp"
    tmp.mkdir()
    try:
        head = {"format": CKPT_FORMAT, "run_id": run_id, "step": loop_state["steps"]}
        # large arrays (a neural teacher's weights) go to teacher.npz beside it
        save_state(tmp / "teacher.json", {**head, "kind": "teacher", "state": teacher.state_dict()})
        if _accepts(student.state_dict, "include_buffer"):
            sstate = student.state_dict(include_buffer=save_buffer)
        else:
            sstate = student.state_dict()
        student_file = save_student_state(tmp / "student", {**head, "kind": "student",
                                                            "state": sstate})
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
                raise ValueError(f"{final} exists and was not written by this run; refusing to "
                                 "replace it")
            remove_tree(final)
        os.replace(tmp, final)
    except BaseException:
        shutil.rmtree(tmp, ignore_errors=True)
        raise
    atomic_write_text(root / "latest.json", json.dumps({"checkpoint": name, "step": loop_state["steps"],
                                                        "run_id": run_id}))
    prune_checkpoints(out, run_id, keep)
    for stale in leftovers(out):
        if stale.parent == root and stale.suffix in (".tmp", ".deleting") and stale.is_dir():
            shutil.rmtree(stale, ignore_errors=True)
    return final


def prune_checkpoints(out: Path, run_id: str, keep: int) -> None:
    """Delete this run's checkpoints but the last ``keep`` (each renamed, then deleted:
    :func:`remove_tree`); other runs' checkpoints and other files are never touched."""
    root = out / "checkpoints"
    ours = sorted(
        (p for p in root.iterdir() if p.is_dir() and checkpoint_step(p) is not None
         and _owner(p) == run_id),
        key=checkpoint_step,
    )
    for old in ours[:-keep]:
        remove_tree(old)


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


def _corrupt(path: Path, what: str) -> ValueError:
    return ValueError(f"{path}: corrupt checkpoint: {what}")


def _count(path: Path, state: dict[str, Any], key: str, hi: int | None = None) -> int:
    if key not in state:
        raise _corrupt(path, f"state.{key} is missing")
    value = state[key]
    if type(value) is not int or value < 0 or (hi is not None and value > hi):
        bound = "" if hi is None else f" and <= {hi}"
        raise _corrupt(path, f"state.{key} must be an int >= 0{bound}; got {value!r}")
    return value


def check_loop_state(path: Path, loop: dict[str, Any], ckpt: Path) -> dict[str, Any]:
    """The loop state of a ``loop.json`` (``path``) of checkpoint directory ``ckpt``, its
    counters cross-checked: the header's ``step``, the directory name's step and
    ``state.steps`` agree; ``state.episodes <= state.steps`` (every episode counts a step);
    ``training_episodes <= episodes``; ``elapsed`` finite and >= 0; ``callbacks`` an object.
    ValueError naming the file and the field otherwise."""
    step = loop.get("step")
    if type(step) is not int or step < 0:
        raise _corrupt(path, f"the header's step must be an int >= 0; got {step!r}")
    if checkpoint_step(ckpt) != step:
        raise _corrupt(path, f"the header's step is {step} but the directory is {ckpt.name}")
    state = loop.get("state")
    if not isinstance(state, dict):
        raise _corrupt(path, "no loop state (state)")
    steps = _count(path, state, "steps")
    if steps != step:
        raise _corrupt(path, f"state.steps is {steps} but the checkpoint is of step {step} "
                             f"(its header and directory {ckpt.name})")
    episodes = _count(path, state, "episodes", hi=steps)
    if "training_episodes" in state:
        _count(path, state, "training_episodes", hi=episodes)
    elapsed = state.get("elapsed", 0.0)
    if isinstance(elapsed, bool) or not isinstance(elapsed, (int, float)) or not (
            math.isfinite(elapsed) and elapsed >= 0):
        raise _corrupt(path, f"state.elapsed must be a number of seconds >= 0; got {elapsed!r}")
    if not isinstance(state.get("callbacks"), dict):
        raise _corrupt(path, "state.callbacks (the callbacks' states) is missing or not an object")
    return state


def read_checkpoint(ckpt: Path, run_id: str) -> tuple[dict[str, Any], dict[str, Any], dict[str, Any], Path]:
    """``(loop_state, teacher_state, student_state, student_file)`` of a checkpoint of
    ``run_id``; ValueError naming the file (and the field) when one is missing, corrupt, of
    another run, or its counters disagree (see :func:`check_loop_state`)."""
    loop_path = ckpt / "loop.json"
    loop = _check_head(_load_json_file(loop_path), loop_path, "loop", run_id)
    state = check_loop_state(loop_path, loop, ckpt)
    if "student_file" not in loop:
        raise _corrupt(loop_path, "student_file (the student's file name) is missing")
    sname = loop["student_file"]
    if sname not in ("student.pt", "student.json"):
        raise _corrupt(loop_path, f"student_file must be 'student.pt' or 'student.json'; got {sname!r}")
    tdata = _check_head(read_teacher_file(ckpt / "teacher.json"), ckpt / "teacher.json", "teacher",
                        run_id)
    spath = ckpt / sname
    sdata = _check_head(load_student_state(spath), spath, "student", run_id)
    for name, data, path in (("teacher", tdata, ckpt / "teacher.json"), ("student", sdata, spath)):
        if data.get("step") != loop.get("step"):
            raise _corrupt(path, f"the {name} file is from step {data.get('step')}, not "
                                 f"{loop.get('step')} (loop.json)")
        if "state" not in data:
            raise _corrupt(path, f"no {name} state (state)")
    return state, tdata["state"], sdata["state"], spath


#: What a load_state_dict raises for a state of the wrong shape (missing keys included).
STATE_ERRORS = (KeyError, IndexError, TypeError, ValueError, OverflowError)


def _state_error(path: Path, exc: BaseException) -> ValueError:
    if isinstance(exc, KeyError):
        return ValueError(f"{path}: corrupt state: the field {exc} is missing")
    return ValueError(f"{path}: {exc}")


def restore_checkpoint(ckpt: Path, run_id: str, teacher: Any, student: Any, *,
                       check: Callable[[dict[str, Any]], None] | None = None) -> dict[str, Any]:
    """Load a checkpoint into ``teacher`` and ``student`` (and PAIRED's antagonist); returns
    the loop state. Everything is read and checked first (``check(state)``, the caller's own
    test of the loop state, included), so a refused checkpoint changes nothing. The one place
    that restores a run: the driver's resume and :func:`~teacher_student_env.run.load_run`."""
    state, tstate, sstate, spath = read_checkpoint(ckpt, run_id)
    if check is not None:
        check(state)
    load_objects(ckpt, teacher, student, tstate, sstate, spath)
    return state


def load_objects(ckpt: Path, teacher: Any, student: Any, tstate: Any, sstate: Any,
                 spath: Path) -> None:
    """``load_state_dict`` of both, and of PAIRED's antagonist (``teacher.antagonist``) from its
    own file; ValueError naming the file (and a missing field). The antagonist's file is read
    and checked before anything is loaded."""
    antagonist = getattr(teacher, "antagonist", None)  # PAIRED's second student
    astate, apath = None, None
    if antagonist is not None:
        found = sorted(ckpt.glob("antagonist.*"))
        if len(found) != 1:
            raise ValueError(f"{ckpt}: the teacher has an antagonist but the checkpoint holds "
                             f"{len(found)} antagonist files (expected antagonist.json or .pt)")
        apath = found[0]
        head = _load_json_file(ckpt / "loop.json")
        adata = _check_head(load_student_state(apath), apath, "student", head.get("run_id"))
        if adata.get("step") != head.get("step"):
            raise _corrupt(apath, f"the antagonist file is from step {adata.get('step')}, not "
                                  f"{head.get('step')} (loop.json)")
        if "state" not in adata:
            raise _corrupt(apath, "no antagonist state (state)")
        astate = adata["state"]
    try:
        teacher.load_state_dict(tstate)
    except STATE_ERRORS as exc:
        raise _state_error(ckpt / "teacher.json", exc) from None
    try:
        student.load_state_dict(sstate)
    except STATE_ERRORS as exc:
        raise _state_error(spath, exc) from None
    if antagonist is not None:
        try:
            antagonist.load_state_dict(astate)
        except STATE_ERRORS as exc:
            raise _state_error(apath, exc) from None


# ---------------------------------------------------------------------- logs at a checkpoint
def _count_lines(path: Path, offset: int) -> tuple[int, bytes]:
    """``(number of lines, last line)`` of the first ``offset`` bytes of ``path``, which end
    with a newline."""
    n = 0
    with open(path, "rb") as fh:
        remaining = offset
        while remaining:
            chunk = fh.read(min(1 << 20, remaining))
            if not chunk:
                break
            n += chunk.count(b"\n")
            remaining -= len(chunk)
        window = 1 << 16
        while True:  # the last line: read back far enough to hold it whole
            start = max(0, offset - window)
            fh.seek(start)
            lines = fh.read(offset - start).split(b"\n")
            if len(lines) >= 3 or start == 0:
                break
            window *= 4
    return n, lines[-2] if len(lines) >= 2 else b""


def check_log_offset(path: Path, offset: int, *, lines: int | None = None) -> dict[str, Any] | None:
    """Check that a log can be cut back to ``offset`` (a checkpoint's byte offset): the log
    is at least that long, ``offset`` ends a line, and (when given) exactly ``lines`` lines
    come before it. Returns the last record before ``offset`` (None when there is none);
    ValueError naming the log otherwise. Nothing is changed."""
    size = path.stat().st_size if path.exists() else 0
    if size < offset:
        raise ValueError(
            f"{path} holds {size} bytes but the checkpoint recorded {offset}: the log lost "
            "lines written before the checkpoint; restore it or start a new run")
    if offset == 0:
        n, last = 0, b""
    else:
        with open(path, "rb") as fh:
            fh.seek(offset - 1)
            if fh.read(1) != b"\n":
                raise ValueError(f"{path}: the checkpoint's offset {offset} is not at the end of a "
                                 "line: the checkpoint does not match this log")
        n, last = _count_lines(path, offset)
    if lines is not None and n != lines:
        raise ValueError(f"{path}: the checkpoint's offset {offset} ends line {n}, but the "
                         f"checkpoint counts {lines}: the checkpoint does not match this log")
    if not last:
        return None
    try:
        record = json.loads(last)
    except json.JSONDecodeError:
        raise ValueError(f"{path}: line {n} (before the checkpoint's offset) is corrupt") from None
    if not isinstance(record, dict):
        raise ValueError(f"{path}: line {n} (before the checkpoint's offset) is not a record")  # noqa: TRY004 (a bad file)
    return record
