"""``tse report DIR [DIR ...] --teacher NAME``: one Markdown page placing a teacher among the others.

Each ``DIR`` is a ``tse bench`` results directory (a testbed), typically made with
``--compare reference`` so that it holds the shipped reference runs beside the new teacher's
(labelled ``<name>@ref``). The card (``report.md`` in ``--out``, default the first ``DIR``) has,
per testbed:

* the teacher's rank by IQM of the final metric over seeds x configs, with the stratified
  bootstrap 95% CI (:mod:`.aggregate`), and every teacher's row;
* the probability of improvement of the teacher over Random and over the best other teacher;
* per config: the teacher's median, Random's and the best other teacher's, and the verdict
  ("wins": above every other teacher's median; "loses": below Random's);
* the testbed's figures (``tse plot``'s learning curves or toy medians, the skill-profile radar),
  linked by relative path.

Statistical power at a reference record's budget: with 5 seeds a Welch test detects a
difference of about 2.0 standard deviations (3.1 with 3 seeds) with 80% power at p < 0.05; the IQM over seeds x
configs pools every config, so its interval narrows with the number of configs too.
"""

from __future__ import annotations

import os
from collections.abc import Sequence
from pathlib import Path
from typing import Any

import numpy as np

from .aggregate import iqm, probability_of_improvement, stratified_bootstrap_ci
from .analysis import load_results, teacher_scores
from .reference import REFERENCE_SUFFIX

__all__ = ["make_report_card", "teacher_scores"]


def _find(scores: dict[str, np.ndarray], name: str) -> str | None:
    for t in (name, name + REFERENCE_SUFFIX):
        if t in scores:
            return t
    return None


def _testbed_section(root: Path, teacher: str, out_dir: Path, reps: int) -> tuple[list[str], dict[str, Any]]:
    rs = load_results(root)
    name = rs.experiment.get("name", root.name)
    configs, scores = teacher_scores(rs)
    if teacher not in scores:
        raise ValueError(f"{root}: teacher {teacher!r} has no finished runs here (teachers: {rs.teachers})")
    lines = [f"## {name} ({root})", ""]
    rows = []
    for t, m in scores.items():
        est, lo, hi = stratified_bootstrap_ci(iqm, m, reps=reps, seed=0)
        rows.append((est, t, lo, hi, m.shape[0]))
    rows.sort(key=lambda r: (-r[0], r[1]))
    mine = next(r[0] for r in rows if r[1] == teacher)
    rank = 1 + sum(r[0] > mine for r in rows)  # ties share a rank
    lines += [(f"**{teacher}: rank {rank} of {len(rows)}** by IQM of the final {rs.metric} over "
               f"{len(configs)} configs x seeds (95% stratified bootstrap CI; ties share a rank)."), "",
              "| rank | teacher | IQM | 95% CI | seeds |", "|---|---|---|---|---|"]
    for est, t, lo, hi, n in rows:
        i = 1 + sum(r[0] > est for r in rows)
        label = f"**{t}**" if t == teacher else t
        lines.append(f"| {i} | {label} | {est:.1f} | [{lo:.1f}, {hi:.1f}] | {n} |")
    lines.append("")
    random = _find(scores, "random")
    others = [r for r in rows if r[1] != teacher]
    best = others[0][1] if others else None
    comparisons = [(label, other) for label, other in (("Random", random), (f"the best other ({best})", best))
                   if other is not None and other != teacher]
    for label, other in dict.fromkeys(comparisons):
        _, lo, hi = stratified_bootstrap_ci(probability_of_improvement, scores[teacher], scores[other],
                                            reps=reps, seed=0)
        p = probability_of_improvement(scores[teacher], scores[other])
        lines.append(f"- P({teacher} > {label}) = {p:.2f} [{lo:.2f}, {hi:.2f}]")
    lines += ["", "| config | " + teacher + " (median) | Random | best other | verdict |", "|---|---|---|---|---|"]
    wins, losses = [], []
    for j, cid in enumerate(configs):
        med = float(np.median(scores[teacher][:, j]))
        rnd = float(np.median(scores[random][:, j])) if random and random != teacher else float("nan")
        other_meds = {t: float(np.median(m[:, j])) for t, m in scores.items() if t != teacher}
        top = max(other_meds, key=other_meds.get) if other_meds else None
        verdict = ""
        if other_meds and med > max(other_meds.values()):
            verdict = "wins"
            wins.append(cid)
        elif not np.isnan(rnd) and med < rnd:
            verdict = "loses (below Random)"
            losses.append(cid)
        top_txt = f"{other_meds[top]:.1f} ({top})" if top else ""
        lines.append(f"| {cid} | {med:.1f} | {rnd:.1f} | {top_txt} | {verdict} |")
    lines += ["", f"Wins on: {', '.join(wins) or 'none'}. Loses on: {', '.join(losses) or 'none'}.", ""]
    for fig in ("profiles_radar.png", "learning_curves.png", "toy_space.png"):
        if (root / fig).exists():
            lines.append(f"![{name}: {fig}]({os.path.relpath(root / fig, out_dir)})")
    lines.append("")
    return lines, {"testbed": name, "rank": rank, "of": len(rows), "wins": wins, "losses": losses}


def make_report_card(dirs: Sequence[str | os.PathLike], teacher: str, *, out: str | os.PathLike | None = None,
                     figures: bool = True, reps: int = 5000) -> dict[str, Any]:
    """Write ``report.md`` for ``teacher`` over the results directories ``dirs`` (run
    ``tse plot``'s figures there first unless ``figures=False``); returns ``{"path", "text",
    "testbeds": [{testbed, rank, of, wins, losses}]}``."""
    if not dirs:
        raise ValueError("give at least one results directory")
    roots = [Path(d) for d in dirs]
    for r in roots:
        if not (r / "runs").is_dir():
            raise ValueError(f"{r} is not a tse bench results directory (no runs/)")
    out_dir = Path(out) if out is not None else roots[0]
    out_dir.mkdir(parents=True, exist_ok=True)
    if figures:
        from .report import make_report

        for r in roots:
            make_report(r, figures=True)
    lines = [f"# Report card: {teacher}", ""]
    summary = []
    for r in roots:
        section, info = _testbed_section(r, teacher, out_dir, reps)
        lines += section
        summary.append(info)
    head = [f"- {s['testbed']}: rank {s['rank']} of {s['of']}; wins on {len(s['wins'])}, "
            f"loses on {len(s['losses'])}" for s in summary]
    lines[2:2] = [*head, ""]
    text = "\n".join(lines) + "\n"
    path = out_dir / "report.md"
    path.write_text(text)
    return {"path": path, "text": text, "testbeds": summary}
