"""What a ``tse bench`` will cost, said before it starts (``--dry-run`` and its first lines).

A run's cost is its budget (episodes for toy experiments, student steps otherwise) over a rate
in budget units per CPU second, looked up in this order:

1. **measured here**: the rates ``tse bench`` itself records after every run it finishes (not
   a resumed one), per experiment and teacher, in a small JSON file of this machine's cache
   (:func:`rates_path`: ``$TSE_CACHE_DIR``, else ``$XDG_CACHE_HOME/teacher_student_env``, else
   ``~/.cache/teacher_student_env``; ``rates.json``). The rate is the sum of the budgets over
   the sum of the CPU seconds of the recorded runs (evaluations included, which dominate a
   miniature's cost, so rates measured at one scale are approximate at another);
2. **measured here for another teacher** of the same experiment (their mean);
3. **shipped**: the experiment file's ``"cost": {"rates": {teacher or "*": rate}, "measured":
   "where and when"}`` (measured on the project's 2-core machine, see
   ``benchmarks/RESULTS.md``);
4. unknown: the estimate says so rather than guess.

Wall time at ``workers`` processes: the CPU total over ``min(workers, runs)``, and never less
than the longest run. Both are estimates on an otherwise idle machine; a shared one is slower.
"""

from __future__ import annotations

import json
import math
import os
import tempfile
from collections.abc import Sequence
from pathlib import Path
from typing import Any

__all__ = ["estimate", "format_estimate", "load_measured", "rates_path", "record_run", "units"]


def rates_path() -> Path:
    """The file of the rates measured on this machine (see the module docstring)."""
    base = os.environ.get("TSE_CACHE_DIR")
    if not base:
        xdg = os.environ.get("XDG_CACHE_HOME") or str(Path.home() / ".cache")
        base = str(Path(xdg) / "teacher_student_env")
    return Path(base) / "rates.json"


def units(spec: Any) -> tuple[int, str]:
    """``(budget, unit)`` of one run: ``(episodes, "episodes")`` for a toy run, else
    ``(total_steps, "steps")``."""
    if spec.kind == "toy":
        return int(spec.budget["episodes"]), "episodes"
    return int(spec.budget["total_steps"]), "steps"


def load_measured(path: Path | None = None) -> dict[str, dict[str, float]]:
    """``{"<experiment>/<teacher>": {"units": sum, "cpu_s": sum, "runs": n}}`` measured here;
    ``{}`` when there is no file yet or it cannot be read (a cache: never fatal)."""
    path = path or rates_path()
    try:
        data = json.loads(path.read_text())
    except (OSError, ValueError):
        return {}
    return data if isinstance(data, dict) else {}


def record_run(experiment: str, teacher: str, n_units: int, cpu_s: float,
               path: Path | None = None) -> None:
    """Add one finished run to the rates measured here (written to a temporary file, then
    renamed; an unwritable cache is skipped silently: it only refines estimates)."""
    if not (cpu_s > 0 and math.isfinite(cpu_s)) or n_units < 1:
        return
    path = path or rates_path()
    data = load_measured(path)
    key = f"{experiment}/{teacher}"
    entry = data.get(key) if isinstance(data.get(key), dict) else {}
    data[key] = {"units": float(entry.get("units", 0.0)) + n_units,
                 "cpu_s": float(entry.get("cpu_s", 0.0)) + float(cpu_s),
                 "runs": int(entry.get("runs", 0)) + 1}
    try:
        path.parent.mkdir(parents=True, exist_ok=True)
        fd, tmp = tempfile.mkstemp(dir=path.parent, prefix=".rates-", suffix=".json")
        with os.fdopen(fd, "w") as fh:
            json.dump(data, fh, indent=1, sort_keys=True)
        os.replace(tmp, path)
    except OSError:
        return


def _rate(experiment: Any, teacher: str, measured: dict[str, dict[str, float]]
          ) -> tuple[float | None, str]:
    """Budget units per CPU second for ``teacher`` in ``experiment`` and where it comes from
    (``"here"``, ``"here (other teachers)"``, ``"shipped"``, ``"unknown"``)."""
    name = experiment.name
    e = measured.get(f"{name}/{teacher}")
    if e and e.get("cpu_s", 0) > 0:
        return e["units"] / e["cpu_s"], "here"
    others = [v["units"] / v["cpu_s"] for k, v in measured.items()
              if k.startswith(f"{name}/") and isinstance(v, dict) and v.get("cpu_s", 0) > 0]
    if others:
        return sum(others) / len(others), "here (other teachers)"
    from .spec import registry_name

    shipped = (experiment.extra.get("cost") or {}).get("rates") or {}
    for key in (teacher, registry_name(teacher), "*"):
        if key in shipped:
            return float(shipped[key]), "shipped"
    return None, "unknown"


def estimate(experiment: Any, specs: Sequence[Any], workers: int | None,
             measured: dict[str, dict[str, float]] | None = None) -> dict[str, Any]:
    """The cost of running ``specs`` (runs of ``experiment``) at ``workers`` processes:
    ``{"runs", "units" (total budget), "unit", "cpu_s", "wall_s" (None when a rate is
    unknown), "sources": {source: runs}, "workers"}``."""
    measured = load_measured() if measured is None else measured
    workers = max(1, int(workers or os.cpu_count() or 1))
    total, cpu, longest, known = 0, 0.0, 0.0, True
    sources: dict[str, int] = {}
    unit = "steps" if experiment.kind != "toy" else "episodes"
    for s in specs:
        n, unit = units(s)
        total += n
        rate, source = _rate(experiment, s.teacher, measured)
        sources[source] = sources.get(source, 0) + 1
        if rate is None or rate <= 0:
            known = False
            continue
        cpu += n / rate
        longest = max(longest, n / rate)
    wall = max(cpu / min(workers, max(1, len(specs))), longest) if specs else 0.0
    return {"runs": len(specs), "units": total, "unit": unit, "workers": workers,
            "cpu_s": cpu if known else None, "wall_s": wall if known else None,
            "sources": sources}


def _dur(seconds: float) -> str:
    if seconds < 90:
        return f"{seconds:.0f} s"
    if seconds < 5400:
        return f"{seconds / 60:.0f} min"
    hours = seconds / 3600
    return f"{hours:.1f} h" if hours < 100 else f"{hours:,.0f} h"


def format_estimate(est: dict[str, Any], what: str = "to run") -> str:
    """One line: runs, total budget, CPU and wall time, where the rates come from."""
    head = f"{est['runs']} runs {what}, {est['units']:,} {est['unit']} in all"
    src = ", ".join(f"{k}: {v}" for k, v in sorted(est["sources"].items()))
    if est["cpu_s"] is None:
        return (f"{head}; cost unknown (no measured rate for some runs; rates {src}): run one "
                "small scale first, tse bench records its rates")
    return (f"{head}; estimated {_dur(est['cpu_s'])} of CPU, about {_dur(est['wall_s'])} wall at "
            f"{est['workers']} workers on an idle machine (rates {src})")
