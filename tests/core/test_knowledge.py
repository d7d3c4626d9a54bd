"""Teacher knowledge: env-declared defaults, knowledge-level conditions in experiment files,
and the comparison table against Random and ALP-GMM."""

from __future__ import annotations

import json

import numpy as np
import pytest

import baselines
from teacher_student_env.distributions import as_distribution
from teacher_student_env.experiments import Experiment, load_experiment, run_experiment
from teacher_student_env.experiments.analysis import baseline_comparison_table, load_results
from teacher_student_env.experiments.report import make_report
from teacher_student_env.experiments.spec import registry_name
from teacher_student_env.knowledge import point_mass_knowledge, toy_knowledge, walker_knowledge
from teacher_student_env.run.builder import teacher_params_for as teacher_params
from teacher_student_env.toy import ToyStudent


def test_declared_knowledge_is_plain_data_that_every_teacher_accepts():
    toy = ToyStudent(2, 10, 3).task_space
    from teacher_student_env import make_task_space

    stump = make_task_space([0.0, 0.0], [3.0, 6.0])
    pm = make_task_space([0.0, 0.0], [5.0, 6.0])
    for space, declared in [(toy, toy_knowledge(toy)), (stump, walker_knowledge(stump, [0.0, 6.0])),
                            (pm, point_mass_knowledge(pm))]:
        json.loads(json.dumps(declared))
        star = declared["*"]
        init = as_distribution(star["initial_distribution"], space)
        target = as_distribution(star["target_distribution"], space)
        np.testing.assert_allclose(target.mean(), (space.low + space.high) / 2)
        assert init.sample(100, np.random.default_rng(0)).shape == (100, space.shape[0])
        for name in ("adr", "spdl"):
            params = teacher_params(name, baselines.teacher_class(name), declared, {})
            t = baselines.make(name, space, **params)
            assert t.sample_tasks(3).shape == (3, space.shape[0])
    # the toy's initial distribution sits in the origin cube's corner on the relevant
    # dimensions and is the target's marginal on the irrelevant ones
    init = as_distribution(toy_knowledge(toy)["*"]["initial_distribution"], toy)
    np.testing.assert_allclose(init.mean(), [0, 0, 0.5, 0.5, 0.5])
    stump_adr = walker_knowledge(stump, [0.0, 6.0])["adr"]
    assert stump_adr == {"failure_threshold": 0.0, "success_threshold": 180.0}


def test_toy_runs_give_knowledge_under_the_conditions_kwargs():
    from teacher_student_env.experiments.toy_runs import toy_knowledge as run_knowledge

    exp = load_experiment("toy_teachers")
    student = ToyStudent(2, 10)

    def params(name, condition):
        return {**run_knowledge(name, student), **exp.kwargs_for(condition)}

    high = params("adr", "adr+high")
    assert high["success_threshold"] == 0.765 and high["failure_threshold"] == 0.0
    assert high["initial_distribution"]["kind"] == "gaussian_mixture"
    low = params("adr", "adr+low")
    assert low["initial_distribution"] is None and low["start"] == "random"
    assert params("spdl", "spdl+low")["target_distribution"] == "wide"
    assert "initial_distribution" not in params("setter-solver", "setter-solver+low")
    # teachers that take no knowledge get none
    assert run_knowledge("alp-gmm", student) == {} and run_knowledge("oracle", student) == {}
    # a profile on the walkers' return scale gets its own thresholds (raw returns)
    walker_scale = ToyStudent(2, 10, profile="walker-scale")
    k = run_knowledge("adr", walker_scale)
    assert k["success_threshold"] == pytest.approx(walker_scale.mastered_threshold)
    assert k["success_threshold"] > 200 and k["failure_threshold"] == -150.0
    assert registry_name("adr+high") == "adr" and registry_name("random") == "random"
    for t in exp.teachers:
        assert registry_name(t) in baselines.default_registry


def test_knowledge_levels_run_and_are_compared_with_random_and_alp_gmm(tmp_path):
    exp = Experiment.from_dict({
        "name": "tiny_levels", "kind": "toy",
        "teachers": ["random", "alp-gmm", "adr+low", "adr+high"], "seeds": 2,
        "defaults": {"toy": {"n_dims": 2, "irrelevant_dims": 0, "cubes_per_dim": 10},
                     "budget": {"episodes": 3000, "eval_every": 1000}},
        "teacher_kwargs": {"adr+low": {"initial_distribution": None, "start": "random"}},
        "configs": [{"id": "ref"}],
    })
    summary = run_experiment(exp, tmp_path, executor="inline", log=lambda m: None)
    assert summary.ok and summary["done"] == 8
    rs = load_results(tmp_path)
    rows = {r["teacher"]: r for r in baseline_comparison_table(rs)}
    assert set(rows) == {"random", "alp-gmm", "adr+low", "adr+high"}
    # ADR from the origin corner unlocks cubes; Random spreads 3000 tasks and unlocks none
    assert rows["adr+high"]["median percent_unlocked"] > rows["random"]["median percent_unlocked"]
    assert rows["random"]["median percent_unlocked"] == pytest.approx(1.0)
    assert 0.0 <= rows["adr+high"]["p vs random (percent_unlocked)"] <= 1.0
    assert rows["random"]["p vs random (percent_mastered)"] == ""
    assert "p vs alp-gmm (percent_mastered)" in rows["adr+low"]
    report = make_report(tmp_path, figures=False)
    assert (tmp_path / "vs_baselines.md").is_file()
    assert "adr+high" in report["text"]


def test_envs_declare_the_knowledge_through_teacher_defaults():
    from teacher_student_env.envs.point_mass import PointMassReachEnv
    from teacher_student_env.envs.walkers.hexagon_tracks import HexagonTracksEnv
    from teacher_student_env.envs.walkers.stump_tracks import StumpTracksEnv
    from teacher_student_env.spaces import make_task_space

    stump = make_task_space([0.0, 0.0], [3.0, 6.0])
    declared = StumpTracksEnv.teacher_defaults(stump)
    init = as_distribution(declared["*"]["initial_distribution"], stump)
    np.testing.assert_allclose(init.mean(), [0.0, 6.0])  # no stumps, widest spacing
    np.testing.assert_allclose(np.sqrt(np.diag(init.covariance())), [0.3, 0.6])
    assert declared["*"]["success_threshold"] == 230.0
    assert declared["*"]["return_bounds"] == (-150.0, 350.0)  # the run builder's entry stays
    assert declared["adr"] == {"failure_threshold": 0.0, "success_threshold": 180.0}
    assert declared["oracle"]["direction"] == [1.0, -1.0]
    hexa = make_task_space([0.0] * 12, [4.0] * 12)
    init = as_distribution(HexagonTracksEnv.teacher_defaults(hexa)["*"]["initial_distribution"], hexa)
    np.testing.assert_allclose(init.covariance(), 0.01 * np.eye(12))  # TeachMyAgent's
    pm = make_task_space([0.0, 0.0], [5.0, 6.0])
    init = as_distribution(PointMassReachEnv.teacher_defaults(pm)["*"]["initial_distribution"], pm)
    np.testing.assert_allclose(init.mean(), [0.0, 6.0])  # near goal, strong drag
    toy = ToyStudent(2, 10).task_space
    assert ToyStudent.teacher_defaults(toy)["*"]["success_threshold"] == 0.765
    # every knowledge-taking teacher builds from each env's declarations alone
    for space, source in [(stump, StumpTracksEnv), (pm, PointMassReachEnv), (toy, ToyStudent)]:
        declared = source.teacher_defaults(space)
        for name in ("adr", "spdl", "goal-gan", "setter-solver"):
            params = teacher_params(name, baselines.teacher_class(name), declared, {})
            assert "success_threshold" in params
            baselines.make(name, space, **params)


def test_the_run_builder_gives_spdl_the_students_value_when_it_has_one():
    pytest.importorskip("torch")
    from teacher_student_env.run import RunSpec, build_run

    toy = build_run(RunSpec(env="toy", teacher="spdl", total_steps=10))
    assert toy.teacher.value_fn is None  # the toy student has no critic: Monte Carlo
    assert toy.teacher.success_threshold == 0.765
    small = {"hidden_sizes": [8, 8], "buffer_size": 100}
    sac = build_run(RunSpec(env="point-mass", teacher="spdl", student="sac", total_steps=10,
                            student_params=small))
    assert sac.teacher.value_fn == sac.student.value
    assert sac.teacher.value_unit == "discounted(gamma=0.99)"
    # the point mass's threshold (50) is an undiscounted return: SPDL keeps the observed
    # returns (declared use_value_fn=False), and a request for the critic is refused
    tasks = sac.teacher.sample_tasks(40)
    sac.teacher.update_many(tasks, np.zeros(40))
    assert sac.teacher.value_source == "monte_carlo"
    with pytest.raises(ValueError, match=r"discounted\(gamma=0.99\).*undiscounted"):
        build_run(RunSpec(env="point-mass", teacher="spdl", student="sac", total_steps=10,
                          student_params=small, teacher_params={"use_value_fn": True}))
    # in the critic's unit the critic is used
    disc = build_run(RunSpec(env="point-mass", teacher="spdl", student="sac", total_steps=10,
                             student_params=small,
                             teacher_params={"use_value_fn": True, "success_threshold": 5.0,
                                             "success_threshold_unit": "discounted(gamma=0.99)"}))
    disc.teacher.update_many(disc.teacher.sample_tasks(40), np.zeros(40))
    assert disc.teacher.value_source == "value_fn"


def test_oracle_needs_an_expert_curriculum_from_the_env_or_the_user():
    """The Oracle's threshold (230) is a walker return: on an env that declares no expert
    curriculum (the point-mass gate's discounted returns reach about 15) a spec-built Oracle
    would never move its window. It is refused, naming what is missing, unless given."""
    import gymnasium as gym

    from teacher_student_env.run import RunSpec
    from teacher_student_env.run.builder import build_run

    gate = gym.make("teacher_student_env/PointMassGate-v0").unwrapped
    with pytest.raises(ValueError, match=r"'oracle' needs \['success_threshold'\] from the env"):
        baselines.make("oracle", knowledge=gate)
    with pytest.raises(ValueError, match="declares no 'oracle' entry"):
        build_run(RunSpec(env="point-mass-gate", teacher="oracle", student="ppo", total_steps=100))
    assert baselines.make("oracle", knowledge=gate, success_threshold=4.0).success_threshold == 4.0
    # the envs that declare one keep building it
    from teacher_student_env.envs.point_mass import PointMassReachEnv

    reach = baselines.make("oracle", knowledge=PointMassReachEnv())
    assert reach.success_threshold == PointMassReachEnv.mastered_threshold


def test_toy_runs_give_every_teacher_the_knowledge_its_spec_declares():
    """Issue 31 regression: CURROT and SPDL declare their knowledge in a base class now (no
    restated signature); the toy runs' knowledge must follow the MRO, not the class's own
    ``__init__`` (they once gave CURROT none, and ``tse bench`` refused it)."""
    from baselines.registry import BUILTIN_TEACHERS
    from teacher_student_env.experiments.toy_runs import toy_knowledge
    from teacher_student_env.toy import ToyStudent

    student = ToyStudent(2, 10)
    toy_names = {"success_threshold", "failure_threshold", "initial_distribution", "target_distribution"}
    for s in BUILTIN_TEACHERS:
        if s.extra == "torch":
            pytest.importorskip("torch")
        expected = set() if s.name == "oracle" else set(s.knowledge) & toy_names
        assert set(toy_knowledge(s.name, student)) & toy_names == expected, s.name
