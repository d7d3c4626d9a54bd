"""PAIRED: the shared teacher contract, the regret and the adversary's mechanism, the
antagonist the run builder makes and the steps it costs the budget."""

from __future__ import annotations

import numpy as np
import pytest
from _teacher_contract import (
    check_bad_inputs,
    check_batched,
    check_bounds,
    check_reproducible,
    check_round_trip,
)

import baselines
from baselines import PAIRED, RandomTeacher
from teacher_student_env import make_task_space


class Antagonist:
    """A stateless second student: return ``f(task)``, ``length`` steps an episode."""

    def __init__(self, f=lambda t: float(t[0]), length: int = 3) -> None:
        self.f, self.last_episode_length, self.tasks = f, length, []

    def run_episode(self, task):
        self.tasks.append(np.array(task))
        return self.f(task)


def paired(space, seed=None, **kw):
    t = PAIRED(space, seed=seed, **kw)
    t.set_antagonist(Antagonist())
    return t


def test_paired_contract():
    check_bounds(paired, 300)
    check_reproducible(paired, 200)
    check_round_trip(paired, 137, 120)
    check_batched(paired, 300, [1, 9, 10, 55, 3, 122, 100])
    check_bad_inputs(paired, 55, other=RandomTeacher, truncate=("mean", "adam_m"))


def test_paired_registered_and_checks_its_arguments():
    space = make_task_space([0.0, 0.0], [1.0, 1.0])
    t = baselines.make("paired", space)
    assert isinstance(t, PAIRED) and t.antagonist is None
    for kw, word in [({"lr": 0.0}, "lr"), ({"update_interval": 1}, "update_interval"),
                     ({"entropy_coef": -1.0}, "entropy_coef"), ({"init_log_std": 5.0}, "init_log_std")]:
        with pytest.raises(ValueError, match=word):
            PAIRED(space, **kw)
    with pytest.raises(TypeError, match="antagonist"):
        t.set_antagonist(object())
    wrong = Antagonist()
    wrong.task_space = make_task_space([0.0], [1.0])
    with pytest.raises(ValueError, match="antagonist task space"):
        t.set_antagonist(wrong)


def test_paired_without_an_antagonist_refuses_to_learn():
    space = make_task_space([0.0], [1.0])
    t = PAIRED(space, seed=0)
    t.sample_task()  # proposing needs no antagonist
    before = t.state_dict()
    with pytest.raises(RuntimeError, match="set_antagonist"):
        t.update(np.array([0.5]), 0.0)
    assert t.state_dict()["algorithm"]["batch_regret"].size == 0 and t.n_updates == 0
    assert t.state_dict()["rng"] == before["rng"]


def test_the_regret_is_antagonist_minus_protagonist_in_one_unit_and_steps_are_counted():
    space = make_task_space([0.0], [10.0])
    ant = Antagonist(lambda t: 30.0, length=7)
    t = PAIRED(space, seed=0, return_bounds=(0.0, 100.0))
    t.set_antagonist(ant)
    t.update(np.array([2.0]), 10.0)
    assert t.last_regret == pytest.approx(0.3 - 0.1)  # both scaled by return_bounds
    np.testing.assert_array_equal(ant.tasks[0], [2.0])  # the antagonist played the same task
    t.update(np.array([3.0]), 50.0)
    assert t.last_regret == pytest.approx(-0.2)
    assert t.antagonist_episodes == 2
    assert t.pop_extra_steps() == 14 and t.pop_extra_steps() == 0


def test_the_adversary_moves_to_where_only_the_antagonist_succeeds():
    """The protagonist fails everywhere; the antagonist succeeds on tasks above 0.7: the regret
    is highest there and the adversary's tasks move there."""
    space = make_task_space([0.0, 0.0], [1.0, 1.0])
    t = PAIRED(space, seed=0)
    t.set_antagonist(Antagonist(lambda task: float(task[0] > 0.7)))
    first = t.sample_tasks(500)
    for _ in range(1600):
        task = t.sample_task()
        t.update(task, 0.0)
    later = t.sample_tasks(500)
    assert np.mean(first[:, 0] > 0.7) < 0.35
    assert np.mean(later[:, 0] > 0.7) > 0.9
    # the dimension the regret ignores is not pushed to a face
    assert 0.1 < np.mean(later[:, 1]) < 0.9


# ------------------------------------------------------------------------------ run builder, driver
def _episodes(out):
    import json

    return [json.loads(line) for line in (out / "episodes.jsonl").read_text().splitlines()]


def test_the_builder_gives_paired_a_second_student_and_the_driver_counts_its_steps(tmp_path):
    from teacher_student_env.run import RunSpec, build_run, train
    from teacher_student_env.run.builder import antagonist_seed
    from teacher_student_env.toy import ToyStudent

    spec = RunSpec(env="toy", teacher="paired", total_steps=120, eval_every=60, checkpoint_every=40)
    run = build_run(spec)
    ant = run.teacher.antagonist
    assert isinstance(ant, ToyStudent) and type(ant) is type(run.student) and ant is not run.student
    assert ant.seed == antagonist_seed(spec.seed) != run.student.seed
    np.testing.assert_array_equal(ant.task_space.high, run.student.task_space.high)
    result = train(run, tmp_path / "a", progress=False)
    # the toy student plays one step an episode: each episode costs the protagonist's step and
    # the antagonist's
    assert result.steps == 120 and result.episodes == 60
    assert [e["step"] for e in _episodes(tmp_path / "a")] == list(range(2, 121, 2))
    assert run.teacher.antagonist_episodes == 60
    assert sorted(p.name for p in (tmp_path / "a" / "checkpoints" / "ckpt-000000000120").iterdir()) == [
        "antagonist.json", "loop.json", "student.json", "teacher.json"]
    # a resumed run continues exactly (the antagonist is restored from its checkpoint file)
    train(spec.replace(total_steps=40), tmp_path / "b", progress=False)
    train(spec, tmp_path / "b", resume=True, progress=False)
    strip = [{k: v for k, v in e.items() if k not in ("duration", "time")} for e in _episodes(tmp_path / "a")]
    again = [{k: v for k, v in e.items() if k not in ("duration", "time")} for e in _episodes(tmp_path / "b")]
    assert again == strip


def test_a_checkpoint_without_the_antagonist_file_is_refused(tmp_path):
    from teacher_student_env.run import RunSpec, train

    spec = RunSpec(env="toy", teacher="paired", total_steps=40, checkpoint_every=20, test_set=None)
    train(spec.replace(total_steps=20), tmp_path / "r", progress=False)
    (tmp_path / "r" / "checkpoints" / "ckpt-000000000020" / "antagonist.json").unlink()
    with pytest.raises(ValueError, match="antagonist"):
        train(spec, tmp_path / "r", resume=True, progress=False)


@pytest.mark.parametrize("loop", ["episode", "chunked"])
def test_the_toy_runner_gives_paired_an_antagonist_whose_episodes_spend_the_budget(loop):
    from teacher_student_env.experiments.toy_runs import ToyConfig, run_one

    made = []

    def factory(name, space, seed, **kw):
        made.append(baselines.make(name, space, seed=seed, **kw))
        return made[-1]

    records = run_one("paired", 0, ToyConfig(episodes=400), record_every=100, loop=loop, factory=factory)
    assert [r["episode"] for r in records] == [0, 100, 200, 300, 400]
    (teacher,) = made
    assert teacher.antagonist is not None and teacher.antagonist_episodes == teacher.n_updates == 200
    # the other teachers' loop is unchanged: one budget episode per episode
    assert [r["episode"] for r in run_one("random", 0, ToyConfig(episodes=400), record_every=100,
                                          loop=loop)] == [0, 100, 200, 300, 400]
