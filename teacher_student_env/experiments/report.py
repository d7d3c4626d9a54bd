"""``tse plot DIR``: every table and figure of a results directory, written into it.

Files (all in ``DIR``; figures need matplotlib, tables do not):

=================================  ==========================================================
``final_performance.md/.csv``      per condition: n, mean, std, sem, median, quartiles
``welch_<config>.md/.csv``         Welch p-values between teachers on one config
``unfeasibility_table.md/.csv``    Table 1 (experiments with a ``reference_config``)
``toy_medians.md/.csv``            median % unlocked at 25/50/100% of the budget (toy)
``aggregate.md/.csv``              IQM over seeds x configs, bootstrap 95% CI, P(> Random)
``vs_baselines.md/.csv``           median final % mastered and % unlocked, Welch p vs Random
                                   and ALP-GMM (toy; when either ran)
``learning_curves.png``            mean ± s.e. over seeds (Figures 3, 5, 10)
``toy_space.png``                  medians with every run faint (Appendix A; toy)
``final_boxplots.png``             final performance box plots (Figures 9, 11)
``performance_profiles.png``       fraction of runs above each score, with bootstrap bands
``snapshots_<config>.png``         teacher snapshots, tasks coloured by ALP (Figures 2, 7, 8)
``test_map_<config>.png``          mastered / not mastered test tasks (Figures 2 d, 5 right)
``profiles_median.md/.csv``        skill profiles (experiments with ``"radar": true``): median
                                   final metric per teacher and profile
``profiles_ratio.md/.csv``         the same as ratios to Random's median
``profiles_radar.png``             one radar chart per teacher (TeachMyAgent's Figure 3)
``excluded_runs.md``               runs left out (unfinished or corrupt), with the reason
=================================  ==========================================================
"""

from __future__ import annotations

import os
from pathlib import Path
from typing import Any

from .analysis import (
    ResultSet,
    baseline_comparison_table,
    final_table,
    load_results,
    pairwise_table,
    toy_median_table,
    unfeasibility_table,
    write_table,
)
from .reference import REFERENCE_SUFFIX

__all__ = ["aggregate_table", "make_report"]

_FINAL_COLS = ["config", "teacher", "n", "mean", "std", "sem", "median", "q1", "q3"]


def all_zero_metrics(rs: Any) -> list[str]:
    """The metrics (the experiment's and its ``table_metrics``) on which every finished run
    ends at exactly 0, e.g. ``success_rate`` when no run passes a gate."""
    import numpy as np

    from .analysis import final_metric_values

    extra = rs.experiment.get("extra", {})
    metrics = list(dict.fromkeys([rs.metric, *extra.get("table_metrics", [])]))
    out = []
    for m in metrics:
        vals = np.concatenate([final_metric_values(rs, c, t, m) for c in rs.config_ids
                               for t in rs.teachers] or [np.zeros(0)])
        vals = vals[np.isfinite(vals)]
        if vals.size and np.all(vals == 0):
            out.append(m)
    return out


def _present(rs: ResultSet, name: str) -> str | None:
    """``name`` if it ran in ``rs``, else its reference runs (``name@ref``, from ``tse bench
    --compare``) if those are there, else None."""
    for t in (name, name + REFERENCE_SUFFIX):
        if t in rs.teachers:
            return t
    return None


def aggregate_table(rs: ResultSet, *, reps: int = 5000) -> list[dict[str, Any]]:
    """Per teacher (sorted by IQM): the IQM of the final metric over seeds x the configs every
    teacher ran, its stratified bootstrap 95% CI, the mean, and P(> Random) with its CI (when
    Random, or its reference runs, are there). Empty when no config is common to all."""
    from .aggregate import aggregate_mean, iqm, probability_of_improvement, stratified_bootstrap_ci
    from .analysis import teacher_scores

    _, scores = teacher_scores(rs)
    if not scores:
        return []
    random_name = _present(rs, "random")
    rows = []
    for t, m in scores.items():
        est, lo, hi = stratified_bootstrap_ci(iqm, m, reps=reps, seed=0)
        row = {"teacher": t, "runs": int(m.size), "IQM": est, "IQM 95% CI": f"[{lo:.2f}, {hi:.2f}]",
               "mean": aggregate_mean(m)}
        if random_name is not None and t != random_name and scores[random_name].shape[1] == m.shape[1]:
            p, plo, phi = stratified_bootstrap_ci(probability_of_improvement, m, scores[random_name],
                                                  reps=reps, seed=0)
            row["P(> Random)"] = p
            row["P 95% CI"] = f"[{plo:.2f}, {phi:.2f}]"
        rows.append(row)
    rows.sort(key=lambda r: (-r["IQM"], r["teacher"]))
    return rows


def make_report(root: str | os.PathLike, *, figures: bool = True) -> dict[str, Any]:
    """Write the tables (Markdown + CSV) and figures (PNG) of ``root``; returns
    ``{"text": printable summary, "files": [paths], "n_runs": int, "excluded": [...]}``."""
    root = Path(root)
    rs = load_results(root)
    files: list[Path] = []
    parts: list[str] = []
    name = rs.experiment.get("name", root.name)
    parts.append(
        f"# {name} (scale {rs.experiment.get('scale', '?')}): {len(rs.runs)} finished runs"
        + (f", {len(rs.invalid)} left out" if rs.invalid else "")
    )
    if rs.invalid:
        rows = [{"run": r, "reason": why} for r, why in rs.invalid]
        md = write_table(rows, root / "excluded_runs",
                         title="Runs left out of every table and figure")
        files.append(root / "excluded_runs.md")
        parts.append(md)  # printed too: a run left out is never silent
    else:  # a table from an earlier plot would name runs that have finished since
        for suffix in (".md", ".csv"):
            (root / f"excluded_runs{suffix}").unlink(missing_ok=True)
    if not rs.runs:
        parts.append("no finished runs yet")
        return {"text": "\n".join(parts), "files": files, "n_runs": 0, "excluded": rs.invalid}

    zero = all_zero_metrics(rs)
    if zero:
        parts.append(
            "every run scores 0 on " + " and ".join(zero) + ": nothing here tells the teachers "
            "apart (the budget is too small for the student to get there: give a larger "
            "--scale, or an experiment's quick preset such as point_mass_gate_quick)")
    rows = final_table(rs)
    md = write_table(rows, root / "final_performance", columns=_FINAL_COLS,
                     title=f"Final {rs.metric} per condition")
    files += [root / "final_performance.md", root / "final_performance.csv"]
    parts.append(md)
    rows = aggregate_table(rs)
    if rows:
        md = write_table(rows, root / "aggregate", title=(
            f"Aggregate final {rs.metric} over seeds x configs: IQM with a stratified bootstrap 95% CI, "
            "mean, and the probability of improvement over Random (rliable's statistics)"))
        files += [root / "aggregate.md", root / "aggregate.csv"]
        parts.append(md)

    if rs.experiment.get("kind") == "toy":
        rows = toy_median_table(rs)
        md = write_table(rows, root / "toy_medians", title=f"Median {rs.metric} over seeds")
        files += [root / "toy_medians.md", root / "toy_medians.csv"]
        parts.append(md)
        toy_refs = [t for t in (_present(rs, "random"), _present(rs, "alp-gmm")) if t]
        if toy_refs:
            rows = baseline_comparison_table(rs, references=toy_refs)
            md = write_table(rows, root / "vs_baselines",
                             title="Median final % mastered and % unlocked over seeds; Welch's "
                                   "t-test p-values against Random and ALP-GMM")
            files += [root / "vs_baselines.md", root / "vs_baselines.csv"]
            parts.append(md)
    else:
        refs = [_present(rs, r) or r for r in rs.experiment.get("extra", {}).get("references", [])]
        if refs and any(rs.select(None, ref) for ref in refs):
            metrics = list(rs.experiment.get("extra", {}).get("table_metrics", [rs.metric]))
            rows = baseline_comparison_table(rs, references=refs, metrics=metrics)
            md = write_table(rows, root / "vs_baselines",
                             title=f"Median final {', '.join(metrics)} over seeds; Welch's t-test "
                                   f"p-values against {', '.join(refs)}")
            files += [root / "vs_baselines.md", root / "vs_baselines.csv"]
            parts.append(md)
        for cid in rs.config_ids:
            rows = pairwise_table(rs, cid)
            if len(rows) < 2:
                continue
            md = write_table(rows, root / f"welch_{cid}",
                             title=f"{cid}: Welch's t-test p-values between teachers (final {rs.metric})")
            files += [root / f"welch_{cid}.md", root / f"welch_{cid}.csv"]
            parts.append(md)
    extra = rs.experiment.get("extra", {})
    if extra.get("skipped_teachers"):
        parts.append("teachers skipped (cannot be built for this experiment):\n" + "\n".join(
            f"  {t}: {why}" for t, why in extra["skipped_teachers"].items()))
    random_name = _present(rs, "random")
    radar = bool(extra.get("radar")) and random_name is not None
    if radar:
        from .profile_report import RATIO_FLOOR, profile_table

        med_rows, ratio_rows = profile_table(rs, reference=random_name)
        cols = ["teacher", *rs.config_ids]
        md = write_table(med_rows, root / "profiles_median", columns=cols,
                         title=f"Median final {rs.metric} per teacher (rows) and student profile")
        parts.append(md)
        md = write_table(ratio_rows, root / "profiles_ratio", columns=cols,
                         title=f"Ratio to Random's median (both medians floored at "
                               f"{RATIO_FLOOR:g})")
        parts.append(md)
        files += [root / f"profiles_{k}.{e}" for k in ("median", "ratio") for e in ("md", "csv")]
    ref = extra.get("reference_config")
    if ref and ref in rs.config_ids and len(rs.config_ids) > 1:
        rows = unfeasibility_table(rs, ref)
        cols = ["teacher", *rs.config_ids]
        md = write_table(rows, root / "unfeasibility_table", columns=cols,
                         title=f"Table 1: final {rs.metric}, mean ± std; p: Welch's t-test against {ref}")
        files += [root / "unfeasibility_table.md", root / "unfeasibility_table.csv"]
        parts.append(md)

    if figures:
        from . import figures as fg

        if rs.experiment.get("kind") == "toy":
            files.append(fg.plot_toy_medians(rs, root / "toy_space.png"))
        else:
            files.append(fg.plot_learning_curves(rs, root / "learning_curves.png"))
        files.append(fg.plot_final_boxplots(rs, root / "final_boxplots.png"))
        profile = fg.plot_performance_profiles(rs, root / "performance_profiles.png")
        if profile is not None:
            files.append(profile)
        if radar:
            from .profile_report import plot_profile_radars

            files.append(plot_profile_radars(rs, root / "profiles_radar.png", reference=random_name))
        for cid in rs.config_ids:
            p = fg.plot_snapshots(rs, root / f"snapshots_{cid}.png", cid)
            if p is not None:
                files.append(p)
            p = fg.plot_test_map(rs, root / f"test_map_{cid}.png", cid)
            if p is not None:
                files.append(p)
    parts.append("files:\n" + "\n".join(f"  {f}" for f in files))
    return {"text": "\n\n".join(parts), "files": files, "n_runs": len(rs.runs), "excluded": rs.invalid}


