"""The point_mass_gate experiment: its file, a tiny run of two teachers, and its report."""

from __future__ import annotations

import json

import numpy as np
import pytest

pytest.importorskip("torch")

from teacher_student_env.experiments import load_experiment, run_experiment
from teacher_student_env.experiments.report import make_report
from teacher_student_env.experiments.student_runs import train_spec


def test_the_file_carries_currots_budget_and_the_target_evaluation():
    exp = load_experiment("point_mass_gate")
    assert exp.metric == "discounted_return" and exp.seeds == 5
    assert {"target", "random", "alp-gmm", "spdl"} <= set(exp.teachers)
    runs = exp.expand(1.0, teachers=["spdl"])
    tspec = train_spec(runs[0])
    assert tspec.total_steps == 200 * 4096 and tspec.eval_every == 5 * 4096
    assert tspec.student == "ppo" and tspec.student_params["return_gamma"] == 0.95
    assert tspec.test_set == {"kind": "target", "n": 100, "seed": 0, "gamma": 0.95}


def test_a_tiny_study_runs_and_reports(tmp_path):
    # 1 seed, 2,458 steps per run (less than one PPO rollout): the pipeline, not the learning
    run_experiment("point_mass_gate", tmp_path / "out", scale=0.003, teachers=["target", "random"],
                   seeds=1, evals=1, executor="inline", progress_every=0)
    rep = make_report(tmp_path / "out", figures=True)
    assert rep["n_runs"] == 2
    payload = json.loads(next((tmp_path / "out").rglob("gate/target/seed_0/result.json")).read_text())["payload"]
    assert payload["metric"] == "discounted_return"
    assert set(payload["curves"]) >= {"discounted_return", "success_rate"}
    assert len(payload["y"]) >= 2 and all(0 <= y < 20 for y in payload["y"])
    table = tmp_path / "out" / "vs_baselines.md"
    assert "p vs target (discounted_return)" in table.read_text()
    assert (tmp_path / "out" / "learning_curves.png").exists()
    # the figures' axes are the task space, and the test map shows the env's own success (a
    # mastery threshold on returns means nothing on the target distribution)
    assert payload["task_bounds"] == [[-4.0, 0.5], [4.0, 8.0]]
    tm = payload["test_map"]
    assert len(tm["successes"]) == len(tm["tasks"]) == 100
    assert all(isinstance(s, bool) for s in tm["successes"])
    assert (tmp_path / "out" / "snapshots_gate.png").exists()


def test_figures_read_the_task_space_of_older_results_from_the_env():
    from types import SimpleNamespace

    from teacher_student_env.experiments.figures import _bounds

    old = SimpleNamespace(payload={}, spec=SimpleNamespace(config={
        "env": {"id": "teacher_student_env/PointMassGate-v0", "kwargs": {}},
        "test_set": {"kind": "target", "n_tasks": 100}}))
    low, high = _bounds(old)
    np.testing.assert_array_equal(low, [-4.0, 0.5])
    np.testing.assert_array_equal(high, [4.0, 8.0])
    unknown = SimpleNamespace(payload={}, spec=SimpleNamespace(config={"env": {"id": "Nope-v9"}}))
    assert _bounds(unknown) is None
