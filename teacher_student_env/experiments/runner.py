"""Executing one run: lock, skip, resume or redo, write the checked result.

:func:`execute_run` is what every executor calls (in a pool worker, a Ray task or inline).
It takes plain data (a BenchRun dict and the output directory) so that it pickles cheaply:

1. take the run's lock without waiting; a held lock means another process is executing it:
   return ``"locked"`` and touch nothing;
2. a valid ``result.json`` (checksum, completion marker, spec fingerprint): ``"already-done"``;
3. a corrupt or partial ``result.json``, or a valid one beside a corrupt, missing or foreign
   ``spec.json``, is moved aside (``*.corrupt-<n>``) and the run is executed again: student runs resume from their last checkpoint through
   ``run.train(resume=True)`` (so a SIGKILL loses at most one checkpoint interval), toy runs
   are redone from the start (they are fast; see :mod:`.kinds`);
4. the payload is written atomically with its checksum: ``"done"``.

This module is above ``baselines`` (it builds teachers by name): the core never imports it.
"""

from __future__ import annotations

import sys
import time
import traceback
from collections.abc import Sequence
from pathlib import Path
from typing import Any

from ..run.user_modules import import_user_modules
from .spec import BenchRun
from .store import CorruptResult, RunDir, RunLocked

__all__ = ["execute_run", "import_user_modules"]


def execute_run(spec_dict: dict[str, Any], out_dir: str, imports: Sequence[str] = ()) -> dict:
    """Execute one run if needed; returns an :class:`~.executors.Outcome` as a dict."""
    from . import kinds

    spec = BenchRun.from_dict(spec_dict)
    rd = RunDir(out_dir, spec)
    start = time.time()
    cpu0 = time.process_time()  # this process plays one run at a time: its CPU is the run's
    try:
        with rd.lock():
            try:
                rd.read_result()
                rd.check_spec()
                return _outcome(spec, "already-done", start)
            except FileNotFoundError:
                pass
            except CorruptResult as exc:
                # a bad result, or a good one beside a bad spec.json (which tse plot reads to
                # know the run): both are moved aside and the run is redone
                moved = [p for p in (rd.quarantine_result(), _bad_spec(rd)) if p is not None]
                print(f"[tse bench] {spec.run_id}: {exc}; moved to "
                      f"{', '.join(map(str, moved)) or 'nowhere'}; redoing the run",
                      file=sys.stderr)
            import_user_modules(imports)
            rd.write_spec()
            (rd.path / "error.txt").unlink(missing_ok=True)
            try:
                payload, resumed_from = kinds.run(spec, rd)
            except Exception as exc:  # noqa: BLE001 - any failure of a run is reported
                (rd.path / "error.txt").write_text(traceback.format_exc())
                return _outcome(spec, "failed", start, f"{type(exc).__name__}: {exc}")
            payload["wall_s"] = float(time.time() - start)
            payload["cpu_s"] = float(time.process_time() - cpu0)
            rd.write_result(payload)
            return _outcome(spec, "done", start, resumed_from=resumed_from)
    except RunLocked as exc:
        return _outcome(spec, "locked", start, str(exc))


def _bad_spec(rd: RunDir) -> Path | None:
    """Quarantine ``spec.json`` unless it is this run's (it is rewritten before the run)."""
    try:
        rd.check_spec()
    except CorruptResult:
        return rd.quarantine_spec()
    return None


def _outcome(spec: BenchRun, status: str, start: float, message: str = "", resumed_from: int = 0):
    return {
        "run_id": spec.run_id,
        "status": status,
        "message": message,
        "wall_s": float(time.time() - start),
        "resumed_from": int(resumed_from),
    }
