"""``tse bench skill_profiles``: every registered teacher on every profile; ``tse plot``
writes the profile tables and the radar charts."""

from __future__ import annotations

import pytest

from teacher_student_env.experiments import load_experiment, run_experiment
from teacher_student_env.toy.profiles import PROFILES


def test_skill_profiles_covers_every_profile_and_every_registered_teacher():
    import baselines

    exp = load_experiment("skill_profiles")
    ids = exp.config_ids
    assert set(ids) == set(PROFILES)
    runs = exp.expand(1.0)
    teachers = {r.teacher for r in runs}
    skipped = set(exp.extra.get("skipped_teachers", {}))
    assert teachers | skipped == set(baselines.names())  # every registered teacher
    assert {r.seed for r in runs} == set(range(5))
    budgets = {r.config_id: r.budget["episodes"] for r in runs}
    assert budgets["slow"] > budgets["reference"] > budgets["fast"]
    assert budgets["mostly-trivial"] < budgets["reference"]


def test_a_teacher_needing_knowledge_the_toy_cannot_give_is_skipped_with_a_note(monkeypatch):
    import baselines
    from baselines.random_teacher import RandomTeacher

    class NeedsTarget(RandomTeacher):  # knowledge no toy declares (it declares the
        # success threshold and the initial and target distributions)
        def __init__(self, task_space, *, expert_map, seed=None, **kw):
            super().__init__(task_space, seed=seed, **kw)

    reg = baselines.default_registry
    reg.register("needs-target-test", NeedsTarget, overwrite=True)
    try:
        exp = load_experiment("skill_profiles")
        runs = exp.expand(0.1, seeds=1)
        assert "needs-target-test" not in {r.teacher for r in runs}
        assert "expert_map" in exp.extra["skipped_teachers"]["needs-target-test"]
    finally:
        if "needs-target-test" in reg:
            reg.unregister("needs-target-test")


def test_bench_and_plot_write_the_profile_table_and_radar(tmp_path):
    pytest.importorskip("matplotlib")
    from teacher_student_env.experiments.report import make_report

    exp = load_experiment("skill_profiles")
    summary = run_experiment(exp, tmp_path, scale=0.04, seeds=2,
                             teachers=["random", "covar-gmm", "oracle"],
                             configs=["reference", "mirrored", "walker-scale"],
                             executor="inline")
    assert summary.ok and summary["done"] == 3 * 3 * 2
    report = make_report(tmp_path)
    for name in ("profiles_median.md", "profiles_ratio.md", "profiles_radar.png"):
        assert (tmp_path / name).exists(), name
    ratio = (tmp_path / "profiles_ratio.md").read_text()
    assert "| random | 1.00 | 1.00 | 1.00 |" in ratio  # Random against itself
    assert "Ratio to Random" in report["text"]
