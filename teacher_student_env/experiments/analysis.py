"""Reading a results directory and the paper's statistics (numpy and scipy; no matplotlib).

:func:`load_results` walks ``DIR/runs/*/*/seed_*`` (layout in :mod:`.store`) and keeps only
runs whose ``result.json`` passes every check; the others are listed in ``invalid`` with the
reason and are never averaged in. On top of it:

* :func:`aligned_curves`: the metric of every seed of a condition on a common x grid;
* :func:`mean_sem`: mean and standard error of the mean over seeds (Figures 3, 5, 10);
* :func:`final_table`: final performance per condition (mean, std, sem, median, quartiles);
* :func:`welch_p`: Welch's t-test p-value, ``scipy.stats.ttest_ind(equal_var=False)``;
* :func:`unfeasibility_table`: the paper's Table 1 (each teacher on each config, with the p-value
  of its reference config against the others);
* :func:`pairwise_table`: p-values between teachers on one config (the p-values of Sec. 5.1);
* :func:`baseline_comparison_table`: per condition, the median final value of several
  metrics and Welch's p-values against reference teachers (Random, ALP-GMM) in the same run;
* :func:`write_table`: a table as Markdown and CSV.
"""

from __future__ import annotations

import csv
import io
import math
import os
import warnings
from collections.abc import Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from .spec import BenchRun
from .store import CorruptResult, read_json_object, read_result_file, read_spec_file

__all__ = [
    "PValue",
    "ResultSet",
    "Run",
    "aligned_curves",
    "baseline_comparison_table",
    "final_metric_values",
    "final_table",
    "final_values",
    "format_markdown",
    "format_p",
    "load_results",
    "mean_sem",
    "pairwise_table",
    "teacher_scores",
    "toy_median_table",
    "unfeasibility_table",
    "welch_p",
    "write_table",
]


@dataclass
class Run:
    """One finished run: its spec and its checked payload."""

    spec: BenchRun
    payload: dict[str, Any]

    @property
    def x(self) -> np.ndarray:
        return np.asarray(self.payload["x"], dtype=np.float64)

    @property
    def y(self) -> np.ndarray:
        return np.asarray(self.payload["y"], dtype=np.float64)

    @property
    def final(self) -> float:
        return float(self.payload["final"])


@dataclass
class ResultSet:
    """The valid runs of a results directory, and the runs left out (``invalid``)."""

    root: Path
    experiment: dict[str, Any]
    runs: list[Run] = field(default_factory=list)
    invalid: list[tuple[str, str]] = field(default_factory=list)

    @property
    def config_ids(self) -> list[str]:
        """Config ids in the experiment's order (then any others found)."""
        order = [c["id"] for c in self.experiment.get("configs", [])]
        found = {r.spec.config_id for r in self.runs}
        return [c for c in order if c in found] + sorted(found - set(order))

    def group_of(self, config_id: str) -> str:
        for c in self.experiment.get("configs", []):
            if c["id"] == config_id:
                return c.get("group", config_id)
        return config_id

    @property
    def teachers(self) -> list[str]:
        """Teachers in the experiment's order (then any others found)."""
        order = list(self.experiment.get("teachers", []))
        found = {r.spec.teacher for r in self.runs}
        return [t for t in order if t in found] + sorted(found - set(order))

    def select(self, config_id: str | None = None, teacher: str | None = None) -> list[Run]:
        """Runs of a config and/or teacher, ordered by seed."""
        out = [
            r
            for r in self.runs
            if (config_id is None or r.spec.config_id == config_id)
            and (teacher is None or r.spec.teacher == teacher)
        ]
        return sorted(out, key=lambda r: (r.spec.config_id, r.spec.teacher, r.spec.seed))

    @property
    def x_name(self) -> str:
        return self.runs[0].payload.get("x_name", "env_steps") if self.runs else "env_steps"

    @property
    def metric(self) -> str:
        return self.experiment.get("metric", "percent_mastered")


def load_results(root: str | os.PathLike) -> ResultSet:
    """Every run under ``root/runs`` with a valid result; the others go to ``invalid``."""
    root = Path(root)
    exp_path = root / "experiment.json"
    experiment = read_json_object(exp_path, "experiment file") if exp_path.exists() else {}
    rs = ResultSet(root=root, experiment=experiment)
    for run_dir in sorted(p for p in (root / "runs").glob("*/*/seed_*") if p.is_dir()):
        rel = str(run_dir.relative_to(root / "runs"))
        try:
            spec = read_spec_file(run_dir / "spec.json")
        except FileNotFoundError:
            rs.invalid.append((rel, "no spec.json (never started, or its spec file was lost)"))
            continue
        except CorruptResult as exc:
            rs.invalid.append((rel, f"bad spec.json: {exc}"))
            continue
        if spec.run_id != rel:
            rs.invalid.append((rel, f"bad spec.json: it is the spec of run {spec.run_id}"))
            continue
        try:
            payload = read_result_file(run_dir / "result.json", spec)
        except FileNotFoundError:
            rs.invalid.append((rel, "no result yet (unfinished)"))
            continue
        except CorruptResult as exc:
            rs.invalid.append((rel, f"corrupt result: {exc}"))
            continue
        rs.runs.append(Run(spec, payload))
    return rs


def aligned_curves(runs: Sequence[Run]) -> tuple[np.ndarray, np.ndarray]:
    """``(x, Y)``: the x grid of the first run and ``Y`` of shape ``(n_runs, len(x))``.

    Runs of one condition share their evaluation schedule; a run with another grid is
    interpolated linearly onto the first one's (and held constant past its last point).
    """
    if not runs:
        return np.zeros(0), np.zeros((0, 0))
    x = runs[0].x
    rows = []
    for r in runs:
        rx, ry = r.x, r.y
        rows.append(ry if rx.shape == x.shape and np.array_equal(rx, x) else np.interp(x, rx, ry))
    return x, np.vstack(rows)


def mean_sem(values: np.ndarray, axis: int = 0) -> tuple[np.ndarray, np.ndarray]:
    """Mean and standard error of the mean (``std(ddof=1) / sqrt(n)``; 0 for one run)."""
    v = np.asarray(values, dtype=np.float64)
    n = v.shape[axis]
    mean = v.mean(axis=axis)
    if n < 2:
        return mean, np.zeros_like(mean)
    return mean, v.std(axis=axis, ddof=1) / math.sqrt(n)


def final_values(rs: ResultSet, config_id: str, teacher: str) -> np.ndarray:
    """Final metric of every seed of a condition, shape ``(n_seeds,)``."""
    return np.asarray([r.final for r in rs.select(config_id, teacher)], dtype=np.float64)


def welch_p(a: Sequence[float], b: Sequence[float]) -> float:
    """Two-sided p-value of Welch's t-test (``scipy.stats.ttest_ind(equal_var=False)``).

    NaN when a side has fewer than two values. When both samples are constant (scipy gives
    NaN), 1.0 if they are equal (e.g. every run of both teachers at 0%) and 0.0 otherwise.
    """
    from scipy import stats

    a = np.asarray(a, dtype=np.float64)
    b = np.asarray(b, dtype=np.float64)
    if a.size < 2 or b.size < 2:
        return float("nan")
    if np.ptp(a) == 0 and np.ptp(b) == 0:
        return 1.0 if a[0] == b[0] else 0.0
    with warnings.catch_warnings():  # scipy warns on nearly constant samples
        warnings.simplefilter("ignore", RuntimeWarning)
        return float(stats.ttest_ind(a, b, equal_var=False).pvalue)


#: Fewer seeds than this on either side of a comparison: its p-value is printed flagged (†).
MIN_SEEDS_FOR_P = 5


class PValue(float):
    """A p-value (a float) that remembers ``n``, the fewer seeds of its two samples, so that a
    table can print it as a p-value (3 significant figures or ``< 0.001``) and flag one that
    rests on fewer than :data:`MIN_SEEDS_FOR_P` seeds. CSV files keep the full float."""

    n: int

    def __new__(cls, value: float, n: int):  # returns a PValue
        obj = super().__new__(cls, value)
        obj.n = int(n)
        return obj

    def __reduce__(self):  # copy/pickle keep n
        return (PValue, (float(self), self.n))


def _welch(a: Sequence[float], b: Sequence[float]) -> PValue:
    """:func:`welch_p` as a :class:`PValue` (n = the smaller sample)."""
    return PValue(welch_p(a, b), min(len(a), len(b)))


def _std(v: np.ndarray) -> float:
    return float(v.std(ddof=1)) if v.size > 1 else 0.0


def final_table(rs: ResultSet) -> list[dict[str, Any]]:
    """One row per condition: config, teacher, n, mean, std, sem, median, q1, q3, min, max."""
    rows = []
    for cid in rs.config_ids:
        for t in rs.teachers:
            v = final_values(rs, cid, t)
            if v.size == 0:
                continue
            rows.append(
                {
                    "config": cid,
                    "teacher": t,
                    "n": int(v.size),
                    "mean": float(v.mean()),
                    "std": _std(v),
                    "sem": _std(v) / math.sqrt(v.size),
                    "median": float(np.median(v)),
                    "q1": float(np.percentile(v, 25)),
                    "q3": float(np.percentile(v, 75)),
                    "min": float(v.min()),
                    "max": float(v.max()),
                }
            )
    return rows


def unfeasibility_table(
    rs: ResultSet, reference: str | None = None, configs: Sequence[str] | None = None
) -> list[dict[str, Any]]:
    """The paper's Table 1: per teacher, ``mean ± std`` of the final metric on each config and
    Welch's p-value of the reference config against each other config.

    Row keys: ``teacher``, then for each config ``<config>`` (text ``"m ± s"``),
    ``<config> mean``, ``<config> std``, ``<config> n`` and, except for the reference,
    ``<config> p`` (the p-value as a float).
    """
    cids = list(configs) if configs else rs.config_ids
    ref = reference or rs.experiment.get("extra", {}).get("reference_config") or cids[0]
    if ref not in cids:
        raise ValueError(f"reference config {ref!r} is not among {cids}")
    rows = []
    for t in rs.teachers:
        ref_v = final_values(rs, ref, t)
        row: dict[str, Any] = {"teacher": t}
        for cid in cids:
            v = final_values(rs, cid, t)
            mean = float(v.mean()) if v.size else float("nan")
            row[cid] = f"{mean:.1f} ± {_std(v):.1f}" if v.size else "-"
            row[f"{cid} mean"] = mean
            row[f"{cid} std"] = _std(v) if v.size else float("nan")
            row[f"{cid} n"] = int(v.size)
            if cid != ref:
                p = _welch(ref_v, v)
                row[f"{cid} p"] = p
                if v.size:
                    text = format_p(p)
                    row[cid] += f" (p {text})" if text.startswith("<") else f" (p = {text})"
        rows.append(row)
    return rows


def pairwise_table(rs: ResultSet, config_id: str) -> list[dict[str, Any]]:
    """Welch's p-values between every pair of teachers on one config (final metric).

    Rows ``{"teacher": a, "<b>": p(a, b), ...}``; the diagonal is left empty.
    """
    teachers = [t for t in rs.teachers if final_values(rs, config_id, t).size]
    rows = []
    for a in teachers:
        row: dict[str, Any] = {"teacher": a, "mean": float(final_values(rs, config_id, a).mean())}
        for b in teachers:
            row[b] = "" if a == b else _welch(final_values(rs, config_id, a),
                                              final_values(rs, config_id, b))
        rows.append(row)
    return rows


def final_metric_values(rs: ResultSet, config_id: str, teacher: str, metric: str) -> np.ndarray:
    """Final value of ``metric`` of every seed of a condition: the last point of
    ``payload["curves"][metric]`` when the run recorded that curve (toy runs record
    ``percent_unlocked`` and ``percent_mastered``), else its final value when ``metric`` is
    the experiment's metric; shape ``(n_seeds,)``, NaN where neither exists."""
    out = []
    for r in rs.select(config_id, teacher):
        curves = r.payload.get("curves") or {}
        if metric in curves and len(curves[metric]):
            out.append(float(curves[metric][-1]))
        elif r.payload.get("metric", rs.metric) == metric:
            out.append(r.final)
        else:
            out.append(float("nan"))
    return np.asarray(out, dtype=np.float64)


def baseline_comparison_table(
    rs: ResultSet,
    references: Sequence[str] = ("random", "alp-gmm"),
    metrics: Sequence[str] = ("percent_mastered", "percent_unlocked"),
) -> list[dict[str, Any]]:
    """One row per condition: for each metric the median final value over seeds and Welch's
    p-value against each reference teacher present on that config (same run, same seeds).

    Keys: ``config``, ``teacher``, ``n``, then per metric ``median <metric>`` and
    ``p vs <ref> (<metric>)``; the reference's own p-value against itself is left empty.
    """
    rows = []
    for cid in rs.config_ids:
        refs = [t for t in references if rs.select(cid, t)]
        for t in rs.teachers:
            if not rs.select(cid, t):
                continue
            row: dict[str, Any] = {"config": cid, "teacher": t, "n": len(rs.select(cid, t))}
            for m in metrics:
                v = final_metric_values(rs, cid, t, m)
                row[f"median {m}"] = float(np.median(v)) if v.size and np.all(np.isfinite(v)) else float("nan")
                for ref in refs:
                    row[f"p vs {ref} ({m})"] = "" if ref == t else _welch(
                        v, final_metric_values(rs, cid, ref, m))
            rows.append(row)
    return rows


def toy_median_table(
    rs: ResultSet,
    checkpoints: Sequence[float] = (0.1, 0.25, 0.5, 1.0),
    levels: Sequence[float] = (50.0, 100.0),
) -> list[dict[str, Any]]:
    """Median metric over seeds per condition at fractions of the budget, and the first
    evaluation at which the median curve reaches each of ``levels`` (Appendix A: "reaching a
    100% median performance after 52k episodes"); ``"-"`` when it never does."""
    rows = []
    for cid in rs.config_ids:
        for t in rs.teachers:
            runs = rs.select(cid, t)
            if not runs:
                continue
            x, Y = aligned_curves(runs)
            med = np.median(Y, axis=0)
            row: dict[str, Any] = {"config": cid, "teacher": t, "n": len(runs)}
            for f in checkpoints:
                target = f * x[-1]
                j = int(np.searchsorted(x, target - 1e-9))
                j = min(j, len(x) - 1)
                row[f"median@{int(x[j])}"] = float(med[j])
            for level in levels:
                hit = np.flatnonzero(med >= level - 1e-9)
                row[f"median reaches {level:g}% at"] = int(x[hit[0]]) if hit.size else "-"
            rows.append(row)
    return rows


#: The mark of a p-value from fewer than :data:`MIN_SEEDS_FOR_P` seeds, and its footnote.
FEW_SEEDS_MARK = "†"
FEW_SEEDS_NOTE = (f"{FEW_SEEDS_MARK} fewer than {MIN_SEEDS_FOR_P} seeds on a side: too few for "
                  "the p-value to decide anything")


def format_p(p: float) -> str:
    """A p-value as printed in every table: ``< 0.001``, else 3 significant figures
    (``0.0312``, ``0.500``, ``1.00``); ``n/a`` for NaN (a side with fewer than 2 seeds);
    followed by ``†`` for a :class:`PValue` from fewer than :data:`MIN_SEEDS_FOR_P` seeds."""
    if isinstance(p, str):
        return p
    if math.isnan(p):
        return "n/a"
    text = "< 0.001" if p < 0.001 else f"{p:#.3g}"
    if isinstance(p, PValue) and p.n < MIN_SEEDS_FOR_P:
        text += FEW_SEEDS_MARK
    return text


_fmt_p = format_p


def _fmt(v: Any) -> str:
    if isinstance(v, PValue):
        return format_p(v)
    if isinstance(v, float):
        if math.isnan(v):
            return "n/a"
        return f"{v:.4g}" if abs(v) < 1e-2 and v != 0 else f"{v:.2f}"
    return str(v)


def format_markdown(rows: Sequence[dict[str, Any]], columns: Sequence[str] | None = None) -> str:
    """A Markdown table of ``rows`` (dicts) over ``columns`` (default: the first row's keys)."""
    if not rows:
        return "(no rows)\n"
    cols = list(columns) if columns else list(rows[0].keys())
    lines = ["| " + " | ".join(cols) + " |", "|" + "|".join("---" for _ in cols) + "|"]
    flagged = False
    for r in rows:
        cells = [_fmt(r.get(c, "")) for c in cols]
        flagged = flagged or any(FEW_SEEDS_MARK in c for c in cells)
        lines.append("| " + " | ".join(cells) + " |")
    if flagged:
        lines += ["", FEW_SEEDS_NOTE]
    return "\n".join(lines) + "\n"


def write_table(
    rows: Sequence[dict[str, Any]],
    path_stem: str | os.PathLike,
    columns: Sequence[str] | None = None,
    csv_columns: Sequence[str] | None = None,
    title: str | None = None,
) -> str:
    """Write ``<stem>.md`` (``columns``) and ``<stem>.csv`` (``csv_columns``, default every
    key, full precision); returns the Markdown text."""
    stem = Path(path_stem)
    stem.parent.mkdir(parents=True, exist_ok=True)
    md = format_markdown(rows, columns)
    if title:
        md = f"{title}\n\n{md}"
    stem.with_suffix(".md").write_text(md)
    keys: list[str] = list(csv_columns) if csv_columns else []
    if not keys:
        for r in rows:
            keys.extend(k for k in r if k not in keys)
    buf = io.StringIO()
    w = csv.DictWriter(buf, fieldnames=keys, extrasaction="ignore")
    w.writeheader()
    for r in rows:
        w.writerow({k: r.get(k, "") for k in keys})
    stem.with_suffix(".csv").write_text(buf.getvalue())
    return md


def teacher_scores(rs: ResultSet) -> tuple[list[str], dict[str, np.ndarray]]:
    """Per teacher, its final metric as a ``(n_seeds, n_configs)`` matrix over the configs every
    teacher ran (seeds in order; a teacher with fewer seeds than others keeps its own count)."""
    configs = [c for c in rs.config_ids if all(rs.select(c, t) for t in rs.teachers)]
    out = {}
    for t in rs.teachers:
        cols = [np.array([r.final for r in rs.select(c, t)]) for c in configs]
        n = min(len(c) for c in cols) if cols else 0
        if n:
            out[t] = np.stack([c[:n] for c in cols], axis=1)
    return configs, out
