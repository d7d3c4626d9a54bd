"""The results directory of a benchmark: one directory per run, a lock per run, checked results.

Layout of ``DIR`` (written by ``tse bench``, read by ``tse plot``)::

    DIR/experiment.json                 the experiment as run: name, scale, seeds, teachers
    DIR/runs/<config>/<teacher>/seed_<k>/
        spec.json                       the BenchRun (plain data, with its fingerprint)
        .lock                           lock file (pid of its holder) while a process executes the run
        attempts.jsonl                  one line per start of the run (pid, time, resumed from)
        train/                          student runs: run.train's directory (logs, checkpoints)
        result.json                     the final result, written last and atomically
        result.json.corrupt-<n>         a result that failed validation, kept for inspection
        spec.json.corrupt-<n>           a spec file that failed validation (the run is redone)

``result.json`` is ``{"format": 1, "complete": true, "fingerprint": <spec fingerprint>,
"sha256": <hex digest of the canonical JSON of payload>, "payload": {...}}``. The payload holds
``x_name`` (``"episodes"`` or ``"env_steps"``), ``x`` and ``y`` (the metric in percent at each
evaluation, same length), ``final`` (= ``y[-1]``), ``episodes``, ``env_steps``,
``snapshots`` (list of ``{"episode", "snapshot", "tasks", "alp"}``), optional ``test_map``
(``{"tasks", "returns", "threshold"}``) and ``wall_s``. A result whose checksum, fingerprint
or shape is wrong is *corrupt*: it is never read as data, and the run is redone.

Locks are :func:`teacher_student_env.run.lock.hold_lock` on ``.lock`` (the same lock
``run.train`` takes on its run directory): a second process (another ``tse bench`` on the same
directory) that finds the lock held skips the run; the kernel releases the lock when its
holder dies, even by SIGKILL.
"""

from __future__ import annotations

import contextlib
import hashlib
import itertools
import json
import math
import os
import time
from collections.abc import Iterator
from pathlib import Path
from typing import Any

from ..run.lock import RunLocked, hold_lock
from ..serialization import atomic_write_text
from .spec import BenchRun, canonical_json

__all__ = [
    "CorruptResult",
    "RunDir",
    "RunLocked",
    "make_result",
    "read_json_object",
    "read_result_file",
    "read_spec_file",
    "validate_payload",
]

RESULT_FORMAT = 1


class CorruptResult(ValueError):
    """A result file exists but is partial, corrupt, or belongs to another spec."""


def validate_payload(payload: Any) -> None:
    """Raise CorruptResult unless ``payload`` has the documented shape and finite values."""
    if not isinstance(payload, dict):
        raise CorruptResult("payload is not an object")
    for key in ("x_name", "x", "y", "final"):
        if key not in payload:
            raise CorruptResult(f"payload lacks {key!r}")
    x, y = payload["x"], payload["y"]
    if not isinstance(x, list) or not isinstance(y, list) or len(x) != len(y) or not x:
        raise CorruptResult("payload x and y must be non-empty lists of the same length")
    try:
        xs = [float(v) for v in x]
        ys = [float(v) for v in y]
        final = float(payload["final"])
    except (TypeError, ValueError):
        raise CorruptResult("payload x, y and final must be numbers") from None
    if not all(math.isfinite(v) for v in xs + ys + [final]):
        raise CorruptResult("payload holds non-finite numbers")
    if any(b < a for a, b in itertools.pairwise(xs)):
        raise CorruptResult("payload x is not increasing")
    if final != ys[-1]:
        raise CorruptResult("payload final differs from the last y")


def make_result(spec: BenchRun, payload: dict[str, Any]) -> dict[str, Any]:
    """Wrap ``payload`` into the checked result document of ``spec``."""
    validate_payload(payload)
    return {
        "format": RESULT_FORMAT,
        "complete": True,
        "fingerprint": spec.fingerprint(),
        "sha256": hashlib.sha256(canonical_json(payload).encode()).hexdigest(),
        "run_id": spec.run_id,
        "payload": payload,
    }


def read_json_object(path: str | os.PathLike, what: str) -> dict[str, Any]:
    """A JSON object from ``path``; ValueError naming the file (and ``what`` it should be)
    when it is not UTF-8, not JSON, or not an object."""
    try:
        doc = json.loads(Path(path).read_bytes().decode("utf-8"))
    except UnicodeDecodeError:
        raise ValueError(f"{path}: corrupt {what}: not UTF-8 text") from None
    except json.JSONDecodeError as exc:
        raise ValueError(f"{path}: corrupt {what}: not valid JSON ({exc})") from None
    if not isinstance(doc, dict):
        raise ValueError(f"{path}: corrupt {what}: not a JSON object")  # noqa: TRY004
    return doc


def read_spec_file(path: str | os.PathLike) -> BenchRun:
    """Read and check a run's ``spec.json``; return its BenchRun.

    Raises FileNotFoundError when missing and CorruptResult (naming the file) when it is not
    UTF-8 JSON, lacks ``spec`` or ``fingerprint``, or its fingerprint is not that of its spec.
    """
    data = Path(path).read_bytes()
    try:
        doc = json.loads(data.decode("utf-8"))
    except UnicodeDecodeError:
        raise CorruptResult(f"{path}: not UTF-8 text") from None
    except json.JSONDecodeError as exc:
        raise CorruptResult(f"{path}: not valid JSON ({exc.msg})") from None
    if not isinstance(doc, dict) or not isinstance(doc.get("spec"), dict):
        raise CorruptResult(f"{path}: no 'spec' object")
    try:
        spec = BenchRun.from_dict(doc["spec"])
        fingerprint = spec.fingerprint()
    except (ValueError, TypeError, KeyError) as exc:
        raise CorruptResult(f"{path}: not a run spec ({exc})") from None
    if doc.get("fingerprint") != fingerprint:
        raise CorruptResult(f"{path}: fingerprint does not match its spec")
    return spec


def read_result_file(path: str | os.PathLike, spec: BenchRun | None = None) -> dict[str, Any]:
    """Read and check a result file; return its payload.

    Raises FileNotFoundError when missing and CorruptResult when it is not valid JSON, is
    partial (no ``complete`` marker), fails its checksum, belongs to another spec (when
    ``spec`` is given) or has a payload of the wrong shape.
    """
    text = Path(path).read_text()
    try:
        doc = json.loads(text)
    except json.JSONDecodeError as exc:
        raise CorruptResult(f"{path}: not valid JSON ({exc.msg})") from None
    if not isinstance(doc, dict) or doc.get("complete") is not True:
        raise CorruptResult(f"{path}: no completion marker")
    if doc.get("format") != RESULT_FORMAT:
        raise CorruptResult(f"{path}: unknown format {doc.get('format')!r}")
    payload = doc.get("payload")
    try:
        digest = hashlib.sha256(canonical_json(payload).encode()).hexdigest()
    except (TypeError, ValueError):
        raise CorruptResult(f"{path}: payload is not plain JSON data") from None
    if digest != doc.get("sha256"):
        raise CorruptResult(f"{path}: checksum mismatch")
    if spec is not None and doc.get("fingerprint") != spec.fingerprint():
        raise CorruptResult(f"{path}: result belongs to another run spec")
    try:
        validate_payload(payload)
    except CorruptResult as exc:
        raise CorruptResult(f"{path}: {exc}") from None
    return payload


class RunDir:
    """The directory of one run under ``<out>/runs/`` (see the module docstring)."""

    def __init__(self, out_dir: str | os.PathLike, spec: BenchRun) -> None:
        self.out_dir = Path(out_dir)
        self.spec = spec
        self.path = self.out_dir / "runs" / spec.run_id

    # ------------------------------------------------------------------ paths
    @property
    def result_path(self) -> Path:
        return self.path / "result.json"

    @property
    def spec_path(self) -> Path:
        return self.path / "spec.json"

    @property
    def train_dir(self) -> Path:
        return self.path / "train"

    # ------------------------------------------------------------------ state
    def status(self) -> str:
        """``"done"`` (valid result and spec), ``"corrupt"`` (a result, or the ``spec.json``
        beside a result, that fails validation), ``"partial"`` (started: no result yet, but
        attempts or a training directory) or ``"missing"``."""
        if self.result_path.exists():
            try:
                read_result_file(self.result_path, self.spec)
                self.check_spec()
                return "done"
            except (CorruptResult, OSError):
                return "corrupt"
        if self.train_dir.exists() or (self.path / "attempts.jsonl").exists():
            return "partial"
        return "missing"

    def read_result(self) -> dict[str, Any]:
        """The valid payload (FileNotFoundError / CorruptResult otherwise)."""
        return read_result_file(self.result_path, self.spec)

    def check_spec(self) -> None:
        """CorruptResult unless ``spec.json`` is this run's spec (missing counts as corrupt:
        ``tse plot`` finds runs by their spec file)."""
        try:
            found = read_spec_file(self.spec_path)
        except FileNotFoundError:
            raise CorruptResult(f"{self.spec_path}: missing") from None
        if found.fingerprint() != self.spec.fingerprint():
            raise CorruptResult(f"{self.spec_path}: belongs to another run spec ({found.run_id})")

    def quarantine_spec(self) -> Path | None:
        """Move a bad ``spec.json`` aside (``spec.json.corrupt-<n>``); returns the new path."""
        return self._quarantine(self.spec_path)

    def write_result(self, payload: dict[str, Any]) -> None:
        """Atomically write the checked result (temporary file, fsync, rename)."""
        atomic_write_text(self.result_path, json.dumps(make_result(self.spec, payload)))

    def quarantine_result(self) -> Path | None:
        """Move a bad result aside (``result.json.corrupt-<n>``); returns the new path."""
        return self._quarantine(self.result_path)

    def _quarantine(self, path: Path) -> Path | None:
        if not path.exists():
            return None
        n = 0
        while (self.path / f"{path.name}.corrupt-{n}").exists():
            n += 1
        dest = self.path / f"{path.name}.corrupt-{n}"
        os.replace(path, dest)
        return dest

    def write_spec(self) -> None:
        self.path.mkdir(parents=True, exist_ok=True)
        doc = {"fingerprint": self.spec.fingerprint(), "spec": self.spec.to_dict()}
        atomic_write_text(self.path / "spec.json", json.dumps(doc, indent=1))

    def record_attempt(self, **info: Any) -> None:
        """Append one line to ``attempts.jsonl`` (pid, time and ``info``)."""
        self.path.mkdir(parents=True, exist_ok=True)
        line = json.dumps({"pid": os.getpid(), "time": time.time(), **info})
        with open(self.path / "attempts.jsonl", "a") as fh:
            fh.write(line + "\n")
            fh.flush()
            os.fsync(fh.fileno())

    def attempts(self) -> list[dict[str, Any]]:
        """Lines of ``attempts.jsonl`` (a torn last line is ignored)."""
        p = self.path / "attempts.jsonl"
        if not p.exists():
            return []
        out = []
        for line in p.read_text().splitlines():
            try:
                out.append(json.loads(line))
            except json.JSONDecodeError:
                continue
        return out

    @contextlib.contextmanager
    def lock(self) -> Iterator[None]:
        """Hold this run's lock for the ``with`` block; RunLocked at once if it is held."""
        self.path.mkdir(parents=True, exist_ok=True)
        with hold_lock(self.path / ".lock", f"run {self.spec.run_id}"):
            yield

    def is_locked(self) -> bool:
        """Whether some process holds the lock now (probes without keeping it)."""
        try:
            with self.lock():
                return False
        except RunLocked:
            return True
