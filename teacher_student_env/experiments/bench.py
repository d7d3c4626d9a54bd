"""The benchmark driver behind ``tse bench``: expand, sort out what is missing, execute, check.

:func:`run_experiment` expands an experiment at a scale into runs, writes (or checks)
``DIR/experiment.json``, classifies every run (done, partial, corrupt, missing, locked),
hands the unfinished ones to an executor, prints overall progress as runs finish, and finally
re-reads every result file itself (the executors' word is not taken for it).
"""

from __future__ import annotations

import dataclasses
import json
import math
import os
import sys
import threading
import time
from collections import Counter
from collections.abc import Callable, Sequence
from pathlib import Path
from typing import Any

from ..checks import check_choice, check_float
from ..serialization import atomic_write_text
from .executors import EXECUTORS, check_workers, make_executor
from .spec import BenchRun, Experiment, load_experiment
from .store import CorruptResult, RunDir, read_json_object

__all__ = ["BenchSummary", "InFlight", "plan", "run_experiment"]


class BenchSummary(dict):
    """Counts and lists returned by :func:`run_experiment`: ``total``, ``done`` (valid results
    after this call), ``ran`` (executed now), ``skipped`` (already done before), ``locked``
    (held by another process), ``failed`` (run ids with messages), ``resumed`` (run ids),
    ``wall_s``."""

    @property
    def ok(self) -> bool:
        return not self["failed"]


def _experiment_doc(exp: Experiment, scale: float, specs: Sequence[BenchRun]) -> dict[str, Any]:
    return {
        "name": exp.name,
        "kind": exp.kind,
        "metric": exp.metric,
        "scale": scale,
        "source": exp.source,
        "description": exp.description,
        "paper": exp.paper,
        "extra": exp.extra,
        "configs": [
            {"id": c["id"], "group": c.get("group", c["id"])} for c in exp.configs
        ],
        "teachers": list(dict.fromkeys(s.teacher for s in specs)),
        "n_runs": len(specs),
    }


def write_experiment_doc(out: Path, exp: Experiment, scale: float, specs: Sequence[BenchRun]) -> None:
    """Write ``out/experiment.json``, or check it: a directory holds one experiment at one
    scale (ValueError otherwise); teachers and seeds may be added later."""
    path = out / "experiment.json"
    doc = _experiment_doc(exp, scale, specs)
    if out.exists() and not out.is_dir():
        raise ValueError(f"--out {out} is a file, not a directory: choose a directory for the "
                         "results")
    if path.exists():
        old = read_json_object(path, "experiment file (delete it or choose another --out)")
        if old.get("name") != exp.name or float(old.get("scale", -1)) != float(scale):
            raise ValueError(
                f"{out} holds experiment {old.get('name')!r} at scale {old.get('scale')}; "
                f"use another --out for {exp.name!r} at scale {scale}"
            )
        doc["teachers"] = list(dict.fromkeys([*old.get("teachers", []), *doc["teachers"]]))
        doc["n_runs"] = max(doc["n_runs"], int(old.get("n_runs", 0)))
    out.mkdir(parents=True, exist_ok=True)
    atomic_write_text(path, json.dumps(doc, indent=1))


def _fmt_s(seconds: float | None) -> str:
    if seconds is None or not math.isfinite(seconds):
        return "?"
    seconds = int(seconds)
    return f"{seconds // 3600}h{seconds % 3600 // 60:02d}m" if seconds >= 3600 else (
        f"{seconds // 60}m{seconds % 60:02d}s" if seconds >= 60 else f"{seconds}s")


class InFlight:
    """Watch the runs in flight and log their progress every ``every`` seconds.

    Student runs keep ``<run>/train/progress.json`` current (the
    :class:`~teacher_student_env.run.ProgressFile` callback), toy runs ``<run>/progress.json``
    (episodes, at each record), in whatever process or machine runs them, as long as the
    results directory is shared; a thread of the driver reads the files of the unfinished
    runs and logs one line per run updated in the last ``stale`` seconds: steps (or episodes)
    done of the budget, their rate, the time left.
    """

    def __init__(self, specs: Sequence[BenchRun], out: Path, log: Callable[[str], None], *,
                 every: float = 30.0, stale: float = 120.0) -> None:
        from .kinds import TOY_PROGRESS_FILE
        from .student_runs import PROGRESS_FILE

        self.dirs = [(s.run_id, RunDir(out, s), PROGRESS_FILE if s.kind == "student"
                      else TOY_PROGRESS_FILE) for s in specs]
        self.log = log
        self.every = every
        self.stale = stale
        self._stop = threading.Event()
        self._thread: threading.Thread | None = None

    def lines(self) -> list[str]:
        """One line per run in flight (reading the progress files now)."""
        now = time.time()
        out = []
        for run_id, rd, progress_file in self.dirs:
            path = rd.path / progress_file
            try:
                p = json.loads(path.read_text())
                steps, total = int(p["steps"]), int(p["total_steps"])
            except (OSError, ValueError, KeyError, TypeError):
                continue  # not started, or a file being replaced: next time
            if p.get("phase") == "done" or now - float(p.get("updated", 0)) > self.stale:
                continue
            if rd.result_path.exists():
                continue
            pct = 100.0 * steps / max(total, 1)
            rate = float(p.get("steps_per_s") or 0.0)
            phase = " (evaluating)" if p.get("phase") == "evaluating" else ""
            unit = "episodes" if p.get("unit") == "episodes" else "steps"
            out.append(f"[tse bench]   {run_id}: {steps}/{total} {unit} ({pct:.0f}%), "
                       f"{rate:.0f} {unit}/s, {_fmt_s(p.get('eta_s'))} left{phase}")
        return out

    def _run(self) -> None:
        while not self._stop.wait(self.every):
            lines = self.lines()
            if lines:
                self.log(f"[tse bench] {len(lines)} run(s) in flight:\n" + "\n".join(lines))

    def __enter__(self) -> InFlight:  # noqa: PYI034
        if self.dirs and self.every > 0:
            self._thread = threading.Thread(target=self._run, name="tse-bench-progress", daemon=True)
            self._thread.start()
        return self

    def __exit__(self, *exc: object) -> None:
        self._stop.set()
        if self._thread is not None:
            self._thread.join()


def plan(specs: Sequence[BenchRun], out: str | os.PathLike) -> dict[str, list[BenchRun]]:
    """Classify runs by :meth:`RunDir.status` (``done``, ``partial``, ``corrupt``,
    ``missing``) plus ``locked`` for unfinished runs whose lock is held now."""
    groups: dict[str, list[BenchRun]] = {k: [] for k in ("done", "partial", "corrupt", "missing", "locked")}
    for s in specs:
        rd = RunDir(out, s)
        st = rd.status()
        if st != "done" and rd.path.exists() and rd.is_locked():
            st = "locked"
        groups[st].append(s)
    return groups


def run_experiment(
    experiment: str | Experiment,
    out: str | os.PathLike,
    *,
    scale: float = 1.0,
    executor: Any = "local",
    workers: int | None = None,
    address: str | None = None,
    teachers: Sequence[str] | None = None,
    seeds: int | None = None,
    configs: Sequence[str] | None = None,
    evals: int | None = None,
    imports: Sequence[str] = (),
    log: Callable[[str], None] | None = None,
    progress_every: float = 30.0,
    device: str = "cpu",
) -> BenchSummary:
    """Run every missing run of ``experiment`` at ``scale`` into ``out``.

    Finished runs are skipped, partial ones resumed, corrupt ones redone, runs locked by
    another process left to it. ``teachers`` replaces the experiment's list (any registered
    name; ``imports`` names modules or ``.py`` files that register them, imported here and in
    every worker); ``seeds``, ``configs`` and ``evals`` as in :meth:`Experiment.expand`. ``executor`` is ``"local"`` (process pool of ``workers``), ``"ray"``
    (``address`` of a cluster, None for a local Ray) or ``"inline"``, or an executor object
    (anything with ``run(specs, out_dir, imports)`` yielding Outcomes). Every
    ``progress_every`` seconds (0: never) the student runs in flight are logged with their
    steps, rate and time left (see :class:`InFlight`).
    """
    log = log or (lambda msg: print(msg, file=sys.stderr, flush=True))
    exp = experiment if isinstance(experiment, Experiment) else load_experiment(experiment)
    out = Path(out)
    specs = exp.expand(scale, teachers=teachers, seeds=seeds, configs=configs, evals=evals)
    # every argument is checked before anything is written (experiment.json included)
    if isinstance(executor, str):
        check_choice("executor", executor, EXECUTORS)
        check_workers(workers)
    check_float("progress_every", progress_every, 0.0)
    if not isinstance(device, str) or not device:
        raise TypeError(f"device must be a string such as 'cpu' or 'cuda'; got {device!r}")
    if device.startswith("cuda"):
        import torch

        if not torch.cuda.is_available():
            raise ValueError(f"device {device!r}: torch finds no CUDA device on this machine")
    if device != "cpu":  # the students' device (not part of the runs' fingerprints)
        specs = [dataclasses.replace(s, device=device) for s in specs]
    from .runner import import_user_modules

    import_user_modules(imports)
    check_teachers({s.teacher for s in specs})
    write_experiment_doc(out, exp, scale, specs)
    groups = plan(specs, out)
    todo = groups["partial"] + groups["corrupt"] + groups["missing"]
    log(
        f"[tse bench] {exp.name} at scale {scale:g}: {len(specs)} runs "
        f"({len({s.condition_id for s in specs})} conditions x seeds); "
        + ", ".join(f"{k} {len(v)}" for k, v in groups.items() if v)
    )
    from .cost import estimate, format_estimate

    log("[tse bench] " + format_estimate(estimate(exp, todo, workers if executor != "inline"
                                                  else 1), "to run"))
    summary = BenchSummary(
        total=len(specs), done=0, ran=0, skipped=len(groups["done"]), locked=[s.run_id for s in groups["locked"]],
        failed={}, resumed=[], wall_s=0.0,
    )
    t0 = time.time()
    n_done = len(groups["done"])
    by_id = {s.run_id: s for s in todo}
    if todo:
        ex = (make_executor(executor, workers=workers, address=address)
              if isinstance(executor, str) else executor)
        with InFlight(todo, out, log, every=progress_every):
            for k, outcome in enumerate(ex.run(todo, str(out), list(imports)), start=1):
                if outcome.status in ("done", "already-done"):
                    n_done += 1
                    summary["ran"] += outcome.status == "done"
                elif outcome.status == "locked":
                    summary["locked"].append(outcome.run_id)
                else:
                    summary["failed"][outcome.run_id] = outcome.message
                if outcome.resumed_from:
                    summary["resumed"].append(outcome.run_id)
                elif outcome.status == "done":
                    _record_rate(exp.name, out, by_id.get(outcome.run_id))
                extra = f" (resumed from {outcome.resumed_from})" if outcome.resumed_from else ""
                msg = f": {outcome.message}" if outcome.status == "failed" else ""
                log(
                    f"[tse bench] [{k}/{len(todo)}] {outcome.run_id} {outcome.status} in "
                    f"{outcome.wall_s:.1f}s{extra}{msg} | {n_done}/{len(specs)} done, "
                    f"elapsed {time.time() - t0:.0f}s"
                )
    # the driver checks the result files itself
    final = Counter(RunDir(out, s).status() for s in specs)
    summary["done"] = final["done"]
    summary["wall_s"] = time.time() - t0
    for s in specs:
        st = RunDir(out, s).status()
        if st != "done" and s.run_id not in summary["failed"] and s.run_id not in summary["locked"]:
            summary["failed"][s.run_id] = f"no valid result after the run (status {st})"
    log(
        f"[tse bench] {summary['done']}/{len(specs)} runs done ({summary['ran']} ran now, "
        f"{summary['skipped']} were done, {len(summary['locked'])} locked by another process, "
        f"{len(summary['failed'])} failed) in {summary['wall_s']:.0f}s; results in {out}"
    )
    return summary


def _record_rate(experiment: str, out: Path, spec: BenchRun | None) -> None:
    """Add a run finished now (not resumed) to the rates measured here
    (:func:`.cost.record_run`), from the CPU seconds its result records."""
    from .cost import record_run, units

    if spec is None:
        return
    try:
        payload = RunDir(out, spec).read_result()
    except (OSError, ValueError, CorruptResult):
        return
    cpu = payload.get("cpu_s") if isinstance(payload, dict) else None
    if isinstance(cpu, (int, float)):
        record_run(experiment, spec.teacher, units(spec)[0], float(cpu))


def check_teachers(names: set[str]) -> None:
    """Fail early, naming the registered teachers, when a name is unknown."""
    import baselines

    from .spec import registry_name

    unknown = sorted(n for n in names if registry_name(n) not in baselines.default_registry)
    if unknown:
        raise ValueError(
            f"unknown teacher(s) {unknown}; registered: {baselines.names()} "
            "(register yours with baselines.register and pass its module with --import)"
        )
