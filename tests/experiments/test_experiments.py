"""Experiment files: they load, carry the paper's budgets, expand with a scale factor, and a
user's registered teacher is a condition like any other."""

from __future__ import annotations

import json
import os
import textwrap

import pytest
from bench_helpers import tiny_toy_experiment

from teacher_student_env.experiments import (
    Experiment,
    RunDir,
    list_experiments,
    load_experiment,
    run_experiment,
)
from teacher_student_env.experiments.spec import scale_seeds

PAPER_TEACHERS = {"random", "oracle", "riac", "covar-gmm", "alp-gmm"}


def test_every_study_of_the_paper_has_a_file_with_its_full_budget():
    assert {"stump_tracks_walkers", "unfeasibility", "hexagon_tracks", "toy_space"} <= set(
        list_experiments()
    )
    stump = load_experiment("stump_tracks_walkers")
    assert set(stump.teachers) == PAPER_TEACHERS
    assert stump.config_ids == ["short", "default", "quadruped"]
    runs = stump.expand(1.0)
    assert len(runs) == 3 * 5 * 32
    assert {r.budget["total_steps"] for r in runs} == {20_000_000}
    assert {r.config["env"]["kwargs"]["walker"] for r in runs} == {"short", "default", "quadruped"}

    hexa = load_experiment("hexagon_tracks")
    runs = hexa.expand(1.0)
    assert {r.budget["total_steps"] for r in runs} == {80_000_000}
    assert {r.config["env"]["kwargs"]["walker"] for r in runs} == {"quadruped"}
    assert len(runs[0].config["env"]["kwargs"]["task_bounds"]) == 12
    assert len({r.seed for r in runs}) == 32


def test_unfeasibility_widens_the_training_space_but_keeps_the_test_set():
    exp = load_experiment("unfeasibility")
    runs = exp.expand(1.0)
    heights = {r.config_id: r.config["env"]["kwargs"]["task_bounds"][0] for r in runs}
    assert heights == {"height-0-3": [0.0, 3.0], "height-0-4": [0.0, 4.0], "height-0-5": [0.0, 5.0]}
    assert {json.dumps(r.config["test_set"]) for r in runs} == {
        json.dumps({"bounds": [[0.0, 3.0], [0.0, 6.0]], "n_tasks": 50, "seed": 0})
    }
    assert exp.extra["reference_config"] == "height-0-3"


def test_toy_grid_is_appendix_a():
    exp = load_experiment("toy_space")
    toy = {c["id"]: c["toy"] for c in exp.configs}
    relevant = {t["n_dims"]: t["cubes_per_dim"] for t in toy.values() if t["irrelevant_dims"] == 0
                and t["cubes_per_dim"] <= 10}
    assert relevant == {2: 10, 3: 6, 4: 5, 6: 4}
    assert sorted(t["irrelevant_dims"] for t in toy.values() if t["irrelevant_dims"]) == [10, 20, 50]
    assert sorted(t["cubes_per_dim"] for t in toy.values() if t["cubes_per_dim"] > 10) == [20, 50, 100]
    assert exp.seeds == 20
    runs = exp.expand(1.0)
    assert max(r.budget["episodes"] for r in runs) == 1_000_000
    # every space can be fully unlocked within its budget: 75 episodes per cube at the least
    for r in runs:
        cubes = r.config["toy"]["cubes_per_dim"] ** r.config["toy"]["n_dims"]
        assert 75 * cubes <= r.budget["episodes"], r.config_id


def test_scale_shrinks_steps_episodes_snapshots_and_seeds():
    exp = load_experiment("stump_tracks_walkers")
    small = exp.expand(0.01)
    assert {r.budget["total_steps"] for r in small} == {200_000}
    assert {r.budget["eval_every"] for r in small} == {5_000}
    assert len({r.seed for r in small}) == 2  # at least two seeds: a standard error exists
    assert small[0].snapshot_episodes == tuple(sorted({round(e * 0.01) for e in
                                                       exp.configs[0]["snapshot_episodes"]}))
    assert len({r.seed for r in exp.expand(0.25)}) == 8
    assert len({r.seed for r in exp.expand(0.01, seeds=5)}) == 5
    toy = load_experiment("toy_space").expand(0.001)
    assert min(r.budget["episodes"] for r in toy) == 100
    assert all(r.budget["eval_every"] <= r.budget["episodes"] for r in toy)
    assert scale_seeds(1, 0.01) == 1
    for bad in (0, -1, 1.5, float("nan")):
        with pytest.raises(ValueError, match="scale"):
            exp.expand(bad)


def test_runs_are_condition_and_seed_with_distinct_fingerprints():
    runs = load_experiment("unfeasibility").expand(0.1, teachers=["alp-gmm"], configs=["height-0-4"])
    assert {r.condition_id for r in runs} == {"height-0-4/alp-gmm"}
    assert [r.run_id for r in runs] == [f"height-0-4/alp-gmm/seed_{k}" for k in range(len(runs))]
    assert len({r.fingerprint() for r in runs}) == len(runs)
    same = load_experiment("unfeasibility").expand(0.1, teachers=["ALP_GMM"], configs=["height-0-4"])
    assert [r.run_id for r in same] == [r.run_id for r in runs]  # the registry's spelling
    other = load_experiment("unfeasibility").expand(0.2, teachers=["alp-gmm"], configs=["height-0-4"])
    assert runs[0].fingerprint() != other[0].fingerprint()  # another budget is another run


@pytest.mark.parametrize(
    ("patch", "match"),
    [
        ({"kind": "cluster"}, "kind"),
        ({"seeds": 0}, "seeds"),
        ({"teachers": []}, "teachers"),
        ({"configs": [{"id": "a"}, {"id": "a"}]}, "twice"),
        ({"configs": [{"id": "a/b"}]}, "config id"),
        ({"defaults": {"toy": {}, "budget": {"episodes": 10}}}, "eval_every"),
    ],
)
def test_bad_experiment_definitions_are_rejected_with_the_field(patch, match):
    base = {
        "name": "x", "kind": "toy", "teachers": ["random"], "seeds": 1,
        "defaults": {"toy": {}, "budget": {"episodes": 10, "eval_every": 5}},
        "configs": [{"id": "a"}],
    }
    with pytest.raises(ValueError, match=match):
        Experiment.from_dict({**base, **patch})


def test_unknown_experiment_and_teacher_are_clear_errors(tmp_path):
    with pytest.raises(ValueError, match="unknown experiment"):
        load_experiment("no_such_study")
    with pytest.raises(ValueError, match="unknown teacher"):
        run_experiment(tiny_toy_experiment(), tmp_path, teachers=["no-such-teacher"], executor="inline")


USER_TEACHER = textwrap.dedent(
    '''
    import json, os
    import numpy as np
    import baselines
    from threadpoolctl import threadpool_info
    from teacher_student_env import Teacher

    # where this module is imported (driver and pool workers), record the thread settings
    with open(os.path.join(os.path.dirname(__file__), f"threads-{os.getpid()}.json"), "w") as fh:
        json.dump({"omp": os.environ.get("OMP_NUM_THREADS"),
                   "pools": [p["num_threads"] for p in threadpool_info()]}, fh)

    class CornerTeacher(Teacher):
        """Samples only the lowest tenth of every dimension (a user's own teacher)."""
        name = "corner-test"

        def _sample(self):
            lo, hi = self.task_space.low, self.task_space.high
            return lo + 0.1 * (hi - lo) * self.rng.random(lo.shape[0])

    baselines.register("corner-test", CornerTeacher, overwrite=True)
    '''
)


def test_a_user_registered_teacher_is_a_condition_in_pool_workers(tmp_path, monkeypatch):
    monkeypatch.setenv("OMP_NUM_THREADS", "2")  # the workers must get 1 all the same
    module = tmp_path / "my_teachers.py"
    module.write_text(USER_TEACHER)
    exp = tiny_toy_experiment(episodes=2000)
    summary = run_experiment(exp, tmp_path / "out", teachers=["corner-test", "random"], seeds=1,
                             configs=["ref"], executor="local", workers=2,
                             imports=[str(module)], log=lambda m: None)
    assert summary.ok and summary["done"] == 2
    runs = {s.teacher: RunDir(tmp_path / "out", s).read_result() for s in
            exp.expand(1.0, teachers=["corner-test", "random"], seeds=1, configs=["ref"])}
    # the corner teacher keeps sampling the origin cube and unlocks its neighbours; random
    # spreads 2000 tasks over 100 cubes and cannot reach 75 in any of them
    assert runs["corner-test"]["final"] > runs["random"]["final"]
    assert runs["random"]["final"] == pytest.approx(1.0)
    # the workers (not this process) ran with one BLAS/OpenMP thread each
    workers = [json.loads(p.read_text()) for p in tmp_path.glob("threads-*.json")
               if p.name != f"threads-{os.getpid()}.json"]
    assert workers and all(w["omp"] == "1" and set(w["pools"]) <= {1} for w in workers)


def test_experiments_ship_inside_the_package_and_names_ignore_the_cwd(tmp_path, monkeypatch):
    """Names resolve to the package's files wherever the process runs; a path loads a file."""
    from pathlib import Path

    import teacher_student_env
    from teacher_student_env.experiments.spec import experiment_files

    pkg = Path(teacher_student_env.__file__).resolve().parent
    files = experiment_files()
    assert set(files) == set(list_experiments())
    for f in files.values():
        assert Path(str(f)).resolve().parent == pkg / "experiments" / "files"
    decoy = tmp_path / "benchmarks" / "experiments"
    decoy.mkdir(parents=True)
    (decoy / "decoy.json").write_text("{}")
    monkeypatch.chdir(tmp_path)
    assert "decoy" not in list_experiments()
    assert load_experiment("toy_space").name == "toy_space"
    mine = json.loads(files["toy_space"].read_text())
    mine["name"] = "my_toy"
    (tmp_path / "my_toy.json").write_text(json.dumps(mine))
    assert load_experiment("my_toy.json").name == "my_toy"
    with pytest.raises(ValueError, match="does not exist"):
        load_experiment("missing.json")
