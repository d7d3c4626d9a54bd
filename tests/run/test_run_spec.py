"""RunSpec (validation, JSON round trip), the builder's seeding rule and env-declared presets."""

from __future__ import annotations

import json

import numpy as np
import pytest

from teacher_student_env.run import RunSpec, build_run, component_seeds, teacher_params_for


def test_spec_round_trips_through_json_and_fills_defaults():
    spec = RunSpec(env="teacher_student_env/StumpTracks-v0", total_steps=1000, teacher="ALP_GMM",
                   teacher_params={"fit_rate": 100, "return_bounds": (-150, 350)},
                   task_bounds=[[0, 4], [0, 6]], test_set="grid:3")
    assert spec.env == "stump-tracks" and spec.walker == "default" and spec.backend == "box2d"
    assert spec.teacher == "alp-gmm" and spec.student == "sac"
    assert spec.test_set == {"kind": "grid", "per_dim": 3}
    back = RunSpec.from_dict(json.loads(json.dumps(spec.to_dict())))
    assert back == spec and back.teacher_params["return_bounds"] == [-150, 350]
    toy = RunSpec(env="toy", total_steps=10)
    assert toy.student == "toy" and toy.test_set == {"kind": "cubes"}
    assert toy.resolved_checkpoint_every == 1 and toy.replace(eval_every=4).resolved_checkpoint_every == 4


@pytest.mark.parametrize(("kwargs", "exc", "words"), [
    ({"total_steps": 0}, ValueError, "total_steps"),
    ({"total_steps": 1.5}, TypeError, "total_steps"),
    ({"total_steps": 10, "seed": -1}, ValueError, "seed"),
    ({"total_steps": 10, "env": "point-mass", "walker": "short"}, ValueError, "walker"),
    ({"total_steps": 10, "env": "toy", "student": "sac"}, ValueError, "student 'toy'"),
    ({"total_steps": 10, "env": "nope"}, ValueError, "env must be one of"),
    ({"total_steps": 10, "test_set": "uniform:x"}, ValueError, "whole number"),
    ({"total_steps": 10, "test_set": "cubes"}, ValueError, "for env .toy. only"),
    ({"total_steps": 10, "threshold": float("nan")}, ValueError, "threshold"),
    ({"total_steps": 10, "task_bounds": [[0, 1, 2]]}, ValueError, "task_bounds"),
    ({"total_steps": 10, "teacher_params": {"fit_rate": object()}}, TypeError, "teacher_params"),
    ({"total_steps": 10, "eval_every": 0}, ValueError, "eval_every"),
])
def test_spec_rejects_bad_fields_naming_them(kwargs, exc, words):
    with pytest.raises(exc, match=words):
        RunSpec(**kwargs)


def test_from_dict_names_unknown_fields():
    with pytest.raises(ValueError, match="bogus"):
        RunSpec.from_dict({"total_steps": 5, "bogus": 1})


def test_one_seeding_rule_for_every_component():
    seeds = component_seeds(0)
    assert set(seeds) == {"teacher", "student"} and seeds["teacher"] != seeds["student"]
    assert component_seeds(0) == seeds and component_seeds(1) != seeds
    run = build_run(RunSpec(env="toy", teacher="random", total_steps=10, seed=3))
    assert run.teacher.seed == component_seeds(3)["teacher"]
    assert run.student.seed == component_seeds(3)["student"]


def test_preset_merge_order():
    from baselines.oracle import OracleTeacher
    from baselines.random_teacher import RandomTeacher

    declared = {"*": {"return_bounds": [0, 1], "success_threshold": 5.0},
                "oracle": {"success_threshold": 2.0, "return_bounds": None}}
    # "*" filtered by the signature: the random teacher takes return_bounds, not success_threshold
    assert teacher_params_for("random", RandomTeacher, declared, {}) == {"return_bounds": (0, 1)}
    # the teacher's own entry beats "*"; the user's params beat both
    assert teacher_params_for("oracle", OracleTeacher, declared, {"success_threshold": 3.0}) == {
        "return_bounds": None, "success_threshold": 3.0}
    # the names before issue 31 (an env's reward_bounds, the Oracle's threshold) still work
    old = {"*": {"reward_bounds": [0, 1]}, "oracle": {"threshold": 2.0, "reward_bounds": None}}
    with pytest.warns(DeprecationWarning, match="'threshold' is deprecated; use 'success_threshold'"):
        assert teacher_params_for("oracle", OracleTeacher, old, {"threshold": 3.0}) == {
            "return_bounds": None, "success_threshold": 3.0}
    with pytest.raises(ValueError, match="both 'threshold' and 'success_threshold'"):
        teacher_params_for("oracle", OracleTeacher, declared, {"threshold": 3.0, "success_threshold": 1.0})


def test_toy_presets_reach_the_teacher():
    run = build_run(RunSpec(env="toy", teacher="oracle", total_steps=10))
    assert run.teacher.success_threshold == 0.5 and run.teacher.return_bounds == (0.0, 1.0)
    assert run.threshold == 0.765 and len(run.test_set) == 100


def test_walker_scale_toy_declares_walker_bounds_and_threshold():
    """The declaration is the built student's: under ``walker-scale`` (returns mapped to
    -150..350) teachers get those bounds and the walkers' threshold, not the toy's [0, 1]."""
    from teacher_student_env.experiments.toy_runs import ToyConfig, run_one, toy_knowledge
    from teacher_student_env.toy import ToyStudent

    spec = RunSpec(env="toy", teacher="alp-gmm", total_steps=10,
                   student_params={"profile": "walker-scale"})
    run = build_run(spec)
    assert run.teacher_params["return_bounds"] == (-150.0, 350.0)
    assert run.student.teacher_defaults(run.student.task_space)["*"]["success_threshold"] == 232.5
    assert run.threshold == pytest.approx(232.5) == run.student.mastered_threshold
    oracle = build_run(spec.replace(teacher="oracle"))
    assert oracle.teacher.return_bounds is None and oracle.teacher.success_threshold == pytest.approx(230.0)
    # the class form (no profile) is the paper's toy; so is an instance without rescaling
    space = run.student.task_space
    assert ToyStudent.teacher_defaults(space)["*"]["return_bounds"] == (0.0, 1.0)
    assert ToyStudent(profile="mirrored", seed=1).teacher_defaults(space)["oracle"] == {"success_threshold": 0.5}
    # the experiment path (tse bench toy runs) reads the same declaration
    declared = run.student.teacher_defaults(space)
    adr = toy_knowledge("adr", run.student)
    assert adr["success_threshold"] == declared["*"]["success_threshold"] == 232.5
    assert adr["failure_threshold"] == declared["adr"]["failure_threshold"] == -150.0
    records = []
    run_one("oracle", 0, ToyConfig(profile="walker-scale", episodes=10), record_every=10,
            factory=None, on_record=records.append)
    assert records


def _cli_spec(tmp_path, *flags):
    from teacher_student_env.cli import build_parser
    from teacher_student_env.commands.train import spec_from_args

    return spec_from_args(build_parser().parse_args(
        ["train", "--steps", "1000", "--out", str(tmp_path / "x"), *flags]))


def test_walker_oracle_built_by_the_cli_moves_in_the_paper_direction(tmp_path):
    pytest.importorskip("torchrl")
    pytest.importorskip("Box2D")
    spec = _cli_spec(tmp_path, "--teacher", "oracle", "--student-param", "hidden_sizes=[8]",
                     "--student-param", "buffer_size=100")
    run = build_run(spec)
    oracle = run.teacher
    assert run.threshold == 230.0
    # raw returns against the paper's threshold, the paper's expert direction
    assert oracle.return_bounds is None and oracle.success_threshold == 230.0
    assert oracle.direction == (1.0, -1.0)
    low0, _ = oracle.window()
    np.testing.assert_allclose(low0, [0.0, 5.0])  # low stumps, far apart: [0, 0.5] x [5, 6]
    for _ in range(oracle.memory):  # a block of returns above 230
        oracle.update(oracle.sample_task(), 240.0)
    low1, _ = oracle.window()
    np.testing.assert_allclose(low1 - low0, [3.0 / 30, -6.0 / 30])  # higher stumps, closer
    assert run.teacher_params["return_bounds"] is None
    # every other teacher gets the walkers' return scaling from the env; yours beat the presets
    import baselines
    from teacher_student_env.envs.walkers.stump_tracks import StumpTracksEnv

    declared = StumpTracksEnv.teacher_defaults(run.student.task_space)
    alp = teacher_params_for("alp-gmm", baselines.teacher_class("alp-gmm"), declared, {})
    assert alp == {"return_bounds": (-150.0, 350.0)}
    mine = teacher_params_for("oracle", type(oracle), declared, {"direction": [1, 1]})
    assert mine["direction"] == [1, 1] and mine["success_threshold"] == 230.0


def test_bench_walker_runs_get_the_env_presets_not_hard_coded_ones():
    import baselines
    from teacher_student_env.envs.walkers.stump_tracks import StumpTracksEnv
    from teacher_student_env.experiments import load_experiment
    from teacher_student_env.experiments.student_runs import train_spec

    specs = {s.teacher: s for s in load_experiment("stump_tracks_walkers").expand(0.001, seeds=1,
                                                                                  configs=["short"])}
    oracle = train_spec(specs["oracle"])
    assert oracle.env == "stump-tracks" and oracle.walker == "short" and oracle.teacher_params == {}
    assert oracle.test_set == {"kind": "uniform", "n": 50, "seed": 0, "bounds": [[0.0, 3.0], [0.0, 6.0]]}
    space = StumpTracksEnv(walker="short").task_space
    params = teacher_params_for("oracle", baselines.teacher_class("oracle"),
                                StumpTracksEnv.teacher_defaults(space), oracle.teacher_params)
    assert params == {"return_bounds": None, "success_threshold": 230.0, "direction": [1.0, -1.0]}


def test_star_presets_skip_what_a_users_constructor_does_not_take():
    # a user's teacher whose __init__ takes no return_bounds (nor **kwargs): the env's "*"
    # return_bounds must not be passed to it (it was: TypeError from tse train --teacher mine)
    from teacher_student_env import Teacher

    class Plain(Teacher):
        def __init__(self, task_space, *, seed=None, step: float = 0.1):
            super().__init__(task_space, seed=seed)
            self.step = step

    class Forwarding(Teacher):
        def __init__(self, task_space, *, seed=None, step: float = 0.1, **kw):
            super().__init__(task_space, seed=seed, **kw)
            self.step = step

    declared = {"*": {"return_bounds": [0, 1], "success_threshold": 5.0}}
    assert teacher_params_for("plain", Plain, declared, {}) == {}
    assert teacher_params_for("fwd", Forwarding, declared, {}) == {"return_bounds": (0, 1)}


def test_from_objects_takes_the_students_threshold_not_the_walkers():
    # Run.from_objects(teacher, ToyStudent(...)) evaluated against 230 (the walkers'):
    # 0% mastered forever, silently
    import gymnasium as gym

    import baselines
    from teacher_student_env.run import Run
    from teacher_student_env.toy import ToyStudent

    toy = ToyStudent(n_dims=2, cubes_per_dim=10, seed=0)
    teacher = baselines.make("random", toy.task_space, seed=0)
    assert Run.from_objects(teacher, toy, total_steps=10).threshold == 0.765

    class EnvStudent:  # a student holding its env, as TorchRLStudent/SACStudent do
        env = gym.make("teacher_student_env/PointMassReach-v0")

    assert Run.from_objects(teacher, EnvStudent(), total_steps=10).threshold == 50.0
    assert Run.from_objects(teacher, object(), total_steps=10).threshold == 230.0
    assert Run.from_objects(teacher, toy, total_steps=10, threshold=0.5).threshold == 0.5
