"""The shipped reference records: they load, carry their provenance, hold every teacher of
their study, re-run identically (a sample of toy runs exactly; a point-mass prefix within
``POINT_MASS_TOL``), and docs/leaderboard.md is the page they generate."""

from __future__ import annotations

import dataclasses
from pathlib import Path

import numpy as np
import pytest

from teacher_student_env.experiments.kinds import run
from teacher_student_env.experiments.reference import (
    leaderboard_markdown,
    load_record,
    shipped_records,
)
from teacher_student_env.experiments.spec import BenchRun, load_experiment
from teacher_student_env.experiments.store import RunDir

LEADERBOARD = Path(__file__).resolve().parents[2] / "docs" / "leaderboard.md"
#: toy runs re-run per record (spread over teachers and configs; each takes about a second)
SAMPLE = 4
#: a point-mass prefix (PPO in torch) re-run on the record's machine type and torch version
#: reproduces it exactly; across CPUs torch's kernels may round differently (docs/benchmarks.md)
POINT_MASS_TOL = 1e-6


def test_records_ship():
    assert {"skill_profiles", "toy_teachers", "point_mass_gate", "stump_tracks_ppo"} <= set(shipped_records())


@pytest.mark.parametrize("name", ["skill_profiles", "toy_teachers", "stump_tracks_ppo"])
def test_record_holds_the_whole_study(name):
    """Every teacher the experiment file lists, on every config and seed, at full budget; rows
    added later (a teacher run beside the study, ``reference write --add-to``) are built-in
    teachers on the same configs and seeds."""
    from baselines.registry import BUILTIN_TEACHERS, TeacherRegistry

    record = load_record(name)
    assert record["provenance"]["scale"] == 1.0
    exp = load_experiment(name)
    # "registry" means the built-in teachers here (other tests register teachers of their own)
    builtin = TeacherRegistry(BUILTIN_TEACHERS).names()
    teachers = [t for n in exp.teachers for t in (builtin if n == "registry" else [n])]
    want = {(s.config_id, s.teacher, s.seed) for s in exp.expand(teachers=teachers)}
    have = {(r["spec"]["config_id"], r["spec"]["teacher"], r["spec"]["seed"]) for r in record["runs"]}
    assert want <= have
    cells = {(c, s) for c, _, s in want}
    for c, t, s in have - want:
        assert (c, s) in cells and t in builtin, (c, t, s)


def test_skill_profiles_record_holds_every_registered_teacher():
    from baselines.registry import BUILTIN_TEACHERS, TeacherRegistry

    teachers = {r["spec"]["teacher"] for r in load_record("skill_profiles")["runs"]}
    assert set(TeacherRegistry(BUILTIN_TEACHERS).names()) <= teachers


@pytest.mark.parametrize("name", shipped_records())
def test_record_loads_with_provenance(name):
    record = load_record(name)
    prov = record["provenance"]
    assert record["experiment"] == name
    assert prov["commit"] and prov["experiment_file_sha256"] and prov["command"].startswith("tse bench")
    assert prov["libraries"]["numpy"] and prov["machine"]["cpus"]


@pytest.mark.parametrize("name", [n for n in shipped_records() if load_record(n)["runs"][0]["spec"]["kind"] == "toy"])
def test_toy_record_runs_reproduce_exactly(name, tmp_path):
    """Toy runs are deterministic in numpy: a sample of the record's runs, re-run now, gives the
    recorded curves, finals and mastered cubes exactly (the neural teachers, whose torch kernels
    may differ across machines, are left out of the sample)."""
    runs = [r for r in load_record(name)["runs"]
            if r["spec"]["teacher"].split("+")[0] not in ("goal-gan", "setter-solver", "rl-teacher",
                                                         "rl-teacher-v1", "rl-teacher-v2",
                                                         "rl-teacher-mastery")]
    picks = np.random.default_rng(0).choice(len(runs), size=min(SAMPLE, len(runs)), replace=False)
    for i in sorted(picks):
        spec = BenchRun.from_dict(runs[i]["spec"])
        payload, _ = run(spec, RunDir(tmp_path, spec))
        want = runs[i]["payload"]
        for key in ("x", "y", "final", "curves", "mastered_cubes"):
            assert payload[key] == want[key], (spec.run_id, key)


@pytest.mark.slow
def test_point_mass_prefix_reproduces_the_record(tmp_path):
    """Random's seed-0 run of the point-mass record, re-run for its first evaluation period
    (20,480 PPO steps, about 15 s): the evaluations at steps 0 and about 20k are the recorded
    ones. Random's tasks do not depend on the budget, so a prefix is a prefix of the run."""
    runs = [r for r in load_record("point_mass_gate")["runs"]
            if r["spec"]["teacher"] == "random" and r["spec"]["seed"] == 0]
    assert runs, "the point-mass record has no Random seed-0 run"
    spec = BenchRun.from_dict(runs[0]["spec"])
    budget = dict(spec.budget, total_steps=spec.budget["eval_every"])
    spec = dataclasses.replace(spec, budget=budget)
    payload, _ = run(spec, RunDir(tmp_path, spec))
    want = runs[0]["payload"]
    n = len(payload["y"])
    assert n == 2 and payload["x"] == want["x"][:n]
    np.testing.assert_allclose(payload["y"], want["y"][:n], rtol=0, atol=POINT_MASS_TOL)


@pytest.mark.slow
def test_stump_tracks_step_zero_evaluation_reproduces_the_record(tmp_path):
    """Random's seed-0 run of the Stump Tracks record, re-run for one PPO rollout (2,048 steps of
    16 walker envs, about 15 s): its step-0 evaluation (the initial policy on the paper's 50
    test tracks, paper fidelity) is the recorded one. It checks the walker envs, the test set,
    the student's initialisation and the evaluation, not the training."""
    runs = [r for r in load_record("stump_tracks_ppo")["runs"]
            if r["spec"]["teacher"] == "random" and r["spec"]["seed"] == 0]
    assert runs, "the Stump Tracks record has no Random seed-0 run"
    spec = BenchRun.from_dict(runs[0]["spec"])
    spec = dataclasses.replace(spec, budget=dict(spec.budget, total_steps=2048))
    payload, _ = run(spec, RunDir(tmp_path, spec))
    want = runs[0]["payload"]
    assert payload["x"][0] == want["x"][0] == 0
    np.testing.assert_allclose(payload["mean_return"][0], want["mean_return"][0], rtol=0,
                               atol=POINT_MASS_TOL)


def test_leaderboard_is_current():
    assert LEADERBOARD.read_text() == leaderboard_markdown() + "\n", (
        "docs/leaderboard.md is stale: python -m teacher_student_env.experiments.reference "
        "leaderboard --out docs/leaderboard.md")
