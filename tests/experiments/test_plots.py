"""``tse plot``'s tables and figures on a small synthetic results directory."""

from __future__ import annotations

import csv
import json

import numpy as np
import pytest
from bench_helpers import synthetic_results
from scipy import stats

from teacher_student_env.experiments import RunDir
from teacher_student_env.experiments.analysis import (
    aligned_curves,
    final_table,
    load_results,
    mean_sem,
    pairwise_table,
    unfeasibility_table,
    welch_p,
)
from teacher_student_env.experiments.report import make_report

PNG_MAGIC = b"\x89PNG\r\n\x1a\n"

FINALS = {
    ("height-0-3", "alp-gmm"): [40.0, 38.0, 44.0, 30.0],
    ("height-0-3", "random"): [18.0, 20.0, 10.0, 14.0],
    ("height-0-4", "alp-gmm"): [36.0, 42.0, 28.0],
    ("height-0-4", "random"): [12.0, 16.0, 22.0, 2.0, 8.0],
    ("height-0-5", "alp-gmm"): [30.0, 20.0, 36.0, 34.0],
    ("height-0-5", "random"): [0.0, 0.0, 0.0, 0.0],
}


@pytest.fixture
def results(tmp_path):
    synthetic_results(tmp_path, FINALS, experiment={"extra": {"reference_config": "height-0-3"}})
    return tmp_path


def test_welch_table_matches_scipy(results):
    rs = load_results(results)
    rows = {r["teacher"]: r for r in unfeasibility_table(rs)}
    for teacher in ("alp-gmm", "random"):
        ref = FINALS[("height-0-3", teacher)]
        for cid in ("height-0-4", "height-0-5"):
            other = FINALS[(cid, teacher)]
            expected = stats.ttest_ind(ref, other, equal_var=False).pvalue
            assert rows[teacher][f"{cid} p"] == pytest.approx(expected, rel=1e-12)
            assert rows[teacher][f"{cid} mean"] == pytest.approx(np.mean(other))
            assert rows[teacher][f"{cid} std"] == pytest.approx(np.std(other, ddof=1))
        assert "height-0-3 p" not in rows[teacher]
    assert rows["alp-gmm"]["height-0-3"].startswith("38.0 ± 5.9")
    pw = {r["teacher"]: r for r in pairwise_table(rs, "height-0-4")}
    assert pw["alp-gmm"]["random"] == pytest.approx(
        stats.ttest_ind(FINALS[("height-0-4", "alp-gmm")], FINALS[("height-0-4", "random")],
                        equal_var=False).pvalue)
    # scipy gives NaN for two constant samples; equal constants are "no difference"
    assert welch_p([0.0, 0.0], [0.0, 0.0]) == 1.0
    assert np.isnan(welch_p([1.0], [2.0, 3.0]))


def test_curves_mean_and_standard_error(results):
    rs = load_results(results)
    x, Y = aligned_curves(rs.select("height-0-4", "random"))
    assert Y.shape == (5, 5) and x[-1] == 1000
    m, se = mean_sem(Y)
    assert m[-1] == pytest.approx(np.mean(FINALS[("height-0-4", "random")]))
    assert se[-1] == pytest.approx(stats.sem(FINALS[("height-0-4", "random")]))
    table = {(r["config"], r["teacher"]): r for r in final_table(rs)}
    assert table[("height-0-5", "random")]["mean"] == 0.0
    assert table[("height-0-3", "alp-gmm")]["median"] == pytest.approx(39.0)


def test_report_writes_pngs_and_tables_and_leaves_out_corrupt_runs(results):
    # one run's result is damaged: it must be listed as left out, not averaged in
    spec = next(s for s in load_results(results).runs if s.spec.config_id == "height-0-4"
            and s.spec.teacher == "alp-gmm").spec
    p = RunDir(results, spec).result_path
    intact = p.read_text()
    p.write_text(intact[:-20])
    report = make_report(results)
    for name in ("learning_curves.png", "final_boxplots.png", "snapshots_height-0-3.png",
                 "test_map_height-0-3.png"):
        assert (results / name).read_bytes()[:8] == PNG_MAGIC, name
    md = (results / "unfeasibility_table.md").read_text()
    assert "| alp-gmm |" in md and ("(p = " in md or "(p < " in md)
    with open(results / "unfeasibility_table.csv") as fh:
        rows = {r["teacher"]: r for r in csv.DictReader(fh)}
    assert int(rows["alp-gmm"]["height-0-4 n"]) == 2  # the damaged run is not counted
    left_out = [s.run_id for s in [spec]]
    assert left_out[0] in (results / "excluded_runs.md").read_text()
    assert report["n_runs"] == sum(len(v) for v in FINALS.values()) - 1
    assert (results / "final_performance.csv").exists() and (results / "welch_height-0-5.md").exists()
    # once the run is whole again (redone), the next report leaves nothing out
    p.write_text(intact)
    assert make_report(results)["n_runs"] == report["n_runs"] + 1
    assert not (results / "excluded_runs.md").exists() and not (results / "excluded_runs.csv").exists()


def test_toy_report_draws_medians(tmp_path):
    synthetic_results(tmp_path, {("ref", "random"): [1.0, 3.0], ("ref", "riac"): [50.0, 70.0]},
                      experiment={"kind": "toy", "metric": "percent_unlocked"})
    report = make_report(tmp_path)
    assert (tmp_path / "toy_space.png").read_bytes()[:8] == PNG_MAGIC
    assert "median@1000" in (tmp_path / "toy_medians.md").read_text()
    assert json.loads((tmp_path / "experiment.json").read_text())["kind"] == "toy"
    assert report["n_runs"] == 4


def test_every_registered_teacher_has_its_own_colour():
    # A figure of all registered teachers (the point-mass study draws 13) never gives two
    # teachers one colour.
    import baselines
    from teacher_student_env.experiments.figures import COLOURS, _colour

    # the library's own teachers (other tests register user teachers in the same process)
    names = [n for n in baselines.names()
             if baselines.teacher_class(n).__module__.startswith("baselines.")]
    assert len(names) >= 15 and set(names) <= set(COLOURS)
    colours = [_colour(t, i) for i, t in enumerate(names)]
    assert len(set(colours)) == len(colours)


def test_p_values_print_three_significant_figures_and_flag_few_seeds():
    from teacher_student_env.experiments.analysis import PValue, format_markdown, format_p

    # one format for every p-value of a table (it printed 0.00, 0.01 and 9.122e-05 side by side)
    assert format_p(PValue(9.122e-05, 5)) == "< 0.001"
    assert format_p(PValue(0.0123456, 5)) == "0.0123"
    assert format_p(PValue(0.5, 8)) == "0.500"
    assert format_p(PValue(1.0, 5)) == "1.00"
    assert format_p(PValue(float("nan"), 1)) == "n/a"
    # fewer than 5 seeds on a side: flagged, and the table says what the flag means
    assert format_p(PValue(0.0312, 3)) == "0.0312†"
    md = format_markdown([{"teacher": "a", "p vs random": PValue(0.0312, 3), "mean": 0.004}])
    assert "0.0312†" in md and "fewer than 5 seeds" in md
    assert "0.004" in md  # other small numbers keep their own format
    assert "fewer than" not in format_markdown([{"p": PValue(0.2, 5)}])


def test_tables_carry_p_values_with_their_seed_counts(results):
    rs = load_results(results)
    pw = {r["teacher"]: r for r in pairwise_table(rs, "height-0-4")}
    assert pw["alp-gmm"]["random"].n == 3  # alp-gmm has 3 seeds there, random 5
    rows = {r["teacher"]: r for r in unfeasibility_table(rs)}
    assert "†" in rows["alp-gmm"]["height-0-4"]  # 4 and 3 seeds
    make_report(results, figures=False)
    assert "fewer than 5 seeds" in (results / "unfeasibility_table.md").read_text()


def test_plot_says_so_when_every_run_scores_zero(tmp_path):
    synthetic_results(tmp_path, {("gate", "currot"): [0.0, 0.0], ("gate", "random"): [0.0, 0.0]})
    text = make_report(tmp_path, figures=False)["text"]
    assert "every run scores 0 on percent_mastered" in text
    other = tmp_path / "other"
    synthetic_results(other, {("gate", "currot"): [0.0, 1.0], ("gate", "random"): [0.0, 0.0]})
    assert "every run scores 0" not in make_report(other, figures=False)["text"]


def test_knowledge_levels_keep_their_teachers_colour():
    # toy_teachers draws "adr+low" and "adr+high": they took user colours by rank, so RIAC, ADR
    # and SFL were all drawn orange in one figure
    from teacher_student_env.experiments import load_experiment
    from teacher_student_env.experiments.figures import COLOURS, _colour

    teachers = load_experiment("toy_teachers").teachers
    colours = {t: _colour(t, i, teachers) for i, t in enumerate(teachers)}
    assert colours["adr+high"] == COLOURS["adr"] and colours["robust-plr+no"] == COLOURS["robust-plr"]
    assert colours["adr+low"] != colours["adr+high"]
    assert len(set(colours.values())) == len(colours)
