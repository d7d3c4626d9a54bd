"""Test sets and the % mastered protocol."""

from __future__ import annotations

import json

import numpy as np
import pytest

from teacher_student_env import make_task_space
from teacher_student_env.evaluation import Evaluation, TestSet, evaluate

SPACE = make_task_space([0.0, 0.0], [3.0, 6.0], names=["height", "spacing"])


class Scripted:
    """Return 300 on tasks with height < 1.5, else 100; counts its calls and changes nothing."""

    def __init__(self):
        self.task_space = SPACE
        self.calls = 0
        self.skill = 1.0

    def run_episode(self, task):  # pragma: no cover - not used by evaluate
        self.skill += 1.0
        return 0.0

    def evaluate(self, tasks):
        self.calls += 1
        return np.where(np.asarray(tasks)[:, 0] < 1.5, 300.0, 100.0)

    def state_dict(self):
        return {"skill": self.skill}

    def load_state_dict(self, state):
        self.skill = state["skill"]


def test_uniform_is_seeded_and_inside():
    a = TestSet.uniform(SPACE, n=50, seed=3)
    b = TestSet.uniform(SPACE, n=50, seed=3)
    c = TestSet.uniform(SPACE, n=50, seed=4)
    assert a.tasks.shape == (50, 2) and len(a) == 50
    assert a == b and a != c
    assert np.all(a.tasks >= SPACE.low) and np.all(a.tasks <= SPACE.high)
    assert a.tasks[:, 1].max() > 3.0  # spans the second dimension's range, not [0, 1]


def test_grid_layout():
    g = TestSet.grid(SPACE, per_dim=10)
    assert g.tasks.shape == (100, 2)
    np.testing.assert_allclose(g.tasks[0], [0.0, 0.0])
    np.testing.assert_allclose(g.tasks[-1], [3.0, 6.0])
    np.testing.assert_allclose(g.tasks[1], [0.0, 6.0 / 9])  # last dimension varies fastest
    assert len(np.unique(g.tasks[:, 0])) == 10
    one = TestSet.grid(SPACE, per_dim=1)
    np.testing.assert_allclose(one.tasks, [[1.5, 3.0]])


@pytest.mark.parametrize("bad", [0, -1, 2.5, True])
def test_bad_sizes(bad):
    error = ValueError if isinstance(bad, int) and not isinstance(bad, bool) else TypeError
    with pytest.raises(error, match="n must be"):
        TestSet.uniform(SPACE, n=bad, seed=0)
    with pytest.raises(error, match="per_dim must be"):
        TestSet.grid(SPACE, per_dim=bad)


def test_tasks_are_validated_and_frozen():
    with pytest.raises(ValueError, match="outside the task space"):
        TestSet(SPACE, np.array([[4.0, 0.0]]))
    t = TestSet.uniform(SPACE, n=3, seed=0)
    with pytest.raises(ValueError):
        t.tasks[0, 0] = 1.0


def test_save_load_plain_json(tmp_path):
    t = TestSet.uniform(SPACE, n=7, seed=1)
    path = tmp_path / "ts.json"
    t.save(path)
    data = json.loads(path.read_text())  # plain JSON
    assert data["kind"] == "uniform" and data["params"] == {"n": 7, "seed": 1}
    back = TestSet.load(path)
    assert back == t and np.array_equal(back.tasks, t.tasks)  # exact floats
    assert back.task_space.dim_names == ("height", "spacing")
    (tmp_path / "bad.json").write_text(json.dumps({"tasks": [[0, 0]]}))
    with pytest.raises(ValueError, match="not a TestSet"):
        TestSet.load(tmp_path / "bad.json")


def test_percent_mastered_of_a_scripted_student():
    student = Scripted()
    grid = TestSet.grid(SPACE, per_dim=10)  # heights 0, 1/3, ..., 3: 5 of 10 below 1.5
    ev = evaluate(student, grid)
    assert isinstance(ev, Evaluation)
    assert ev.percent_mastered == 50.0
    assert ev.returns.shape == (100,)
    assert ev.mean_return == pytest.approx(200.0)
    # threshold is a parameter, and "mastered" means strictly above it
    assert evaluate(student, grid, threshold=50.0).percent_mastered == 100.0
    assert evaluate(student, grid, threshold=300.0).percent_mastered == 0.0
    assert ev.to_dict()["percent_mastered"] == 50.0
    # evaluation does not change the student
    assert student.state_dict() == {"skill": 1.0} and student.calls == 3


def test_evaluate_refusals():
    student = Scripted()
    other = TestSet.uniform(make_task_space([0.0], [1.0]), n=3, seed=0)
    with pytest.raises(ValueError, match="shape"):
        evaluate(student, other)
    with pytest.raises(TypeError, match="TestSet"):
        evaluate(student, np.zeros((3, 2)))

    class Broken(Scripted):
        def evaluate(self, tasks):
            return np.zeros(2)

    with pytest.raises(ValueError, match=r"Broken\.evaluate's returns must have shape \(4,\)"):
        evaluate(Broken(), TestSet.grid(SPACE, per_dim=2))


def test_sac_evaluation_leaves_student_unchanged():
    torch = pytest.importorskip("torch")
    pytest.importorskip("torchrl")
    from teacher_student_env.students import SACStudent

    s = SACStudent("teacher_student_env/PointMassReach-v0", seed=0, hidden_sizes=(16,),
                   batch_size=16, random_steps=20, update_after=16, update_every=4, buffer_size=1000)
    s.run_episode(np.array([1.0, 1.0]))
    before = s.state_dict()
    ts = TestSet.uniform(s.task_space, n=4, seed=0)
    e1, e2 = evaluate(s, ts, threshold=50.0), evaluate(s, ts, threshold=50.0)
    np.testing.assert_array_equal(e1.returns, e2.returns)
    after = s.state_dict()
    for k, v in before["modules"]["loss_module"].items():
        assert torch.equal(v, after["modules"]["loss_module"][k])
    assert before["rng"] == after["rng"] and torch.equal(before["torch_rng"], after["torch_rng"])
    assert before["counters"] == after["counters"]
    assert before["buffer"]["size"] == after["buffer"]["size"] == 100


def test_a_discounted_evaluation_masters_on_discounted_returns_and_logs_successes():
    # On the point mass the threshold (4.0, SPDL's delta) is a discounted return: an episode
    # whose undiscounted return is 15 but discounted return 2.6 (the policy that waits above
    # the wall) is not mastered.
    tasks = np.zeros((3, 2))
    ev = Evaluation(tasks=tasks, returns=np.array([15.0, 15.0, 40.0]), threshold=4.0,
                    discounted_returns=np.array([2.6, 4.5, 9.0]),
                    successes=np.array([False, True, True]), gamma=0.95)
    np.testing.assert_array_equal(ev.mastered, [False, True, True])
    assert ev.percent_mastered == pytest.approx(200 / 3)
    d = ev.to_dict()
    assert d["successes"] == [False, True, True] and d["success_rate"] == pytest.approx(2 / 3)
    plain = Evaluation(tasks=tasks, returns=np.array([15.0, 3.0, 40.0]), threshold=4.0)
    np.testing.assert_array_equal(plain.mastered, [True, False, True])
