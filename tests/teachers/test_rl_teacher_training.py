"""RL-teacher training from a config: families, exact resume, ``tse train-teacher`` (issue 30, item 5)."""

from __future__ import annotations

import json
import textwrap

import numpy as np
import pytest

pytest.importorskip("torchrl")

from gymnasium import spaces

import baselines
from baselines.rl_teacher_config import RLTeacherTrainingConfig, StudentFamily
from baselines.rl_teacher_students import (
    StudentGroup,
    draw_calibrated_params,
    make_calibrated_block,
)
from baselines.rl_teacher_training import RLTeacherTrainer, train_rl_teacher
from teacher_student_env.calibrated import POINT_MASS_GATE_FIT
from teacher_student_env.cli import main
from teacher_student_env.loop import VectorCTSLoop
from teacher_student_env.toy.teacher_env import VectorToyTeacherEnv

SMALL = {"num_students": 8, "budget_range": (20, 60), "rollout_len": 16, "minibatch_size": 64,
         "profile_pool": 8}


class LineStudents:
    """A user's vectorised student: competence on [0, 1] grows where it practises."""

    def __init__(self, num_students: int, seed: int, rate: float = 0.05) -> None:
        self.task_space = spaces.Box(0.0, 1.0, shape=(1,), dtype=np.float64)
        self.num_students, self.rate = num_students, rate
        self.rng = np.random.default_rng(seed)
        self.skill = np.zeros((num_students, 10))
        self.return_bounds = (0.0, 1.0)

    def run_episodes_batch(self, tasks):
        cell = np.minimum((np.asarray(tasks)[:, 0] * 10).astype(int), 9)
        rows = np.arange(self.num_students)
        ret = self.skill[rows, cell] + 0.01 * self.rng.standard_normal(self.num_students)
        self.skill[rows, cell] = np.minimum(1.0, self.skill[rows, cell] + self.rate)
        return ret

    def competence(self):
        return self.skill.mean(axis=1)

    def state_dict(self):
        return {"skill": self.skill.copy(), "rng": self.rng.bit_generator.state}

    def load_state_dict(self, state):
        self.skill = np.asarray(state["skill"]).copy()
        self.rng.bit_generator.state = state["rng"]


def make_line_students(*, num_students: int, seed: int, rate: float = 0.05) -> LineStudents:
    return LineStudents(num_students, seed, rate)


def _hash(policy) -> list[list[float]]:
    return [v.detach().numpy().ravel()[:8].tolist() for _, v in sorted(policy.state_dict().items())]


# ---------------------------------------------------------------------------- the config
def test_config_round_trips_and_refuses_bad_input(tmp_path):
    cfg = RLTeacherTrainingConfig(seed=2, students=(StudentFamily("calibrated", 3, block_size=8),
                                                    StudentFamily("toy", 1, 2, (5, 6))), **SMALL)
    assert RLTeacherTrainingConfig.from_dict(json.loads(json.dumps(cfg.to_dict()))) == cfg
    with pytest.raises(ValueError, match="unknown keys \\['totl_steps'\\]"):
        RLTeacherTrainingConfig.from_dict({"totl_steps": 3})
    with pytest.raises(ValueError, match="family must be one of"):
        StudentFamily("walkers")
    with pytest.raises(ValueError, match='reward "zpd" reads the toy'):
        StudentFamily("calibrated", reward="zpd")
    with pytest.raises(ValueError, match="irrelevant_dims applies to the toy"):
        StudentFamily("calibrated", irrelevant_dims=2)
    with pytest.raises(ValueError, match="block_size=3 must divide num_students=8"):
        RLTeacherTrainingConfig(students=(StudentFamily("calibrated", block_size=3),), **SMALL)
    with pytest.raises(ValueError, match="budget_range"):
        RLTeacherTrainingConfig(budget_range=(50, 20))
    with pytest.raises(ValueError, match="lr must be"):
        RLTeacherTrainingConfig(lr=float("nan"))
    bad = tmp_path / "bad.toml"
    bad.write_text("seed = [")
    with pytest.raises(ValueError, match="not valid TOML"):
        RLTeacherTrainingConfig.from_file(bad)
    # the calibrated family's default reward is "competence" when the config's is "zpd"
    assert StudentFamily("calibrated").reward_for("zpd") == "competence"
    assert StudentFamily("toy").reward_for("zpd") == "zpd"


def test_keywords_and_config_train_the_same_policy():
    kw = dict(seed=3, total_steps=8 * 16 * 4, groups=((1, 0, (5, 8)), (2, 1, (4, 6))), **SMALL)
    p1, s1 = train_rl_teacher(log=None, **kw)
    cfg = RLTeacherTrainingConfig(
        seed=3, total_steps=8 * 16 * 4,
        students=(StudentFamily("toy", 1, 0, (5, 8)), StudentFamily("toy", 2, 1, (4, 6))), **SMALL)
    p2, s2 = train_rl_teacher(log=None, config=cfg)
    assert _hash(p1) == _hash(p2)
    assert s1["curve"] == s2["curve"] and s1["config"] == s2["config"]
    assert s1["config"]["groups"] == [[1, 0, [5, 8]], [2, 1, [4, 6]]]


# ---------------------------------------------------------------------------- exact resume
def test_a_saved_and_resumed_run_continues_exactly(tmp_path):
    cfg = RLTeacherTrainingConfig(
        seed=5, total_steps=8 * 16 * 8, random_task_ratio=0.1, students=(
            StudentFamily("profiles", 2, 0, (4, 6)),
            StudentFamily("calibrated", 2, block_size=4),
            StudentFamily("toy", 1, 1, (5,)),
            StudentFamily(f"{__name__}:make_line_students", 1, block_size=2, params={"rate": 0.1}),
        ), **SMALL)
    whole = RLTeacherTrainer(cfg, log=None, log_every=2)
    whole.run()
    part = RLTeacherTrainer(cfg, log=None, log_every=2)
    part.run(until=8 * 16 * 3)  # stops after iteration 3: mid-way through the round robin
    part.save(tmp_path)
    resumed = RLTeacherTrainer(cfg, log=None, log_every=2)
    resumed.load(tmp_path)
    assert resumed.steps == 8 * 16 * 3
    resumed.run()
    assert _hash(resumed.policy) == _hash(whole.policy)
    assert resumed.curve == whole.curve
    other = RLTeacherTrainer(cfg.replace(seed=6), log=None)
    with pytest.raises(ValueError, match="differs from this run's in \\['seed'\\]"):
        other.load(tmp_path)
    (tmp_path / "state.pt").write_bytes(b"not a torch file")
    with pytest.raises(ValueError, match="corrupt training state"):
        resumed.load(tmp_path)


def test_vector_toy_env_state_continues_exactly_and_alp_loops_refuse():
    def make():
        return VectorToyTeacherEnv(6, n_dims=2, cubes_per_dim=(4, 8), max_episodes=(5, 30),
                                   teacher_reward="return", history=4, clip_actions=True,
                                   profiles=["reference", "mirrored", "noisy"])

    rng = np.random.default_rng(0)
    a = make()
    a.reset(seed=1)
    for _ in range(40):
        a.step(rng.uniform(-1, 1, (6, 2)))
    b = make()
    b.reset(seed=9)
    b.load_state_dict(a.state_dict())
    for _ in range(60):  # through several resets (budgets of 5-30)
        act = rng.uniform(-1, 1, (6, 2))
        oa, ra, _, ta, ia = a.step(act)
        ob, rb, _, tb, ib = b.step(act)
        assert np.array_equal(oa, ob) and np.array_equal(ra, rb) and np.array_equal(ta, tb)
        assert list(ia["profile"]) == list(ib["profile"])
    with pytest.raises(ValueError, match='supports teacher_reward="return" only'):
        VectorCTSLoop(2, spaces.Box(0, 1, (1,)), capacity=5).state_dict()


# ---------------------------------------------------------------------------- families
def test_calibrated_draws_vary_around_the_base_and_spread_zero_is_the_base():
    rng = np.random.default_rng(0)
    assert draw_calibrated_params(rng, None, 2, 0.0) == POINT_MASS_GATE_FIT
    draws = [draw_calibrated_params(rng, None, 3, 1.0) for _ in range(50)]
    lr = np.array([p.learning_rate for p in draws])
    assert lr.min() >= POINT_MASS_GATE_FIT.learning_rate / 3 - 1e-12
    assert lr.max() <= POINT_MASS_GATE_FIT.learning_rate * 3 + 1e-12
    assert lr.std() > 0 and all(len(p.easiness) == 3 for p in draws)
    a = make_calibrated_block(num_students=4, seed=7)
    b = make_calibrated_block(num_students=4, seed=7)
    assert a.params == b.params  # the factory is a function of its seed


def test_student_group_replaces_finished_blocks_and_scales_returns():
    g = StudentGroup(lambda num_students, seed: LineStudents(num_students, seed), num_students=4,
                     block_size=2, window=3, budget_range=(5, 5), reward="return",
                     rng=np.random.default_rng(0), stagger=False)
    seeds = g.seeds.copy()
    for i in range(5):
        _, done = g.step(np.full((4, 1), 0.5))
        assert done.all() == (i == 4)
    assert not np.array_equal(g.seeds, seeds)  # new students after the budget
    assert g.obs()["valid"].sum() == 0  # their windows start empty
    assert len(g.finished) == 4
    with pytest.raises(TypeError, match="competence"):
        StudentGroup(lambda num_students, seed: _NoCompetence(num_students), num_students=2,
                     block_size=2, window=3, budget_range=(5, 5), reward="competence",
                     rng=np.random.default_rng(0))


class _NoCompetence:
    def __init__(self, n):
        self.task_space, self.num_students, self.return_bounds = spaces.Box(0, 1, (1,)), n, (0, 1)

    def run_episodes_batch(self, tasks):
        return np.zeros(self.num_students)


# ---------------------------------------------------------------------------- the command
def _write_config(path, students_py):
    path.write_text(textwrap.dedent(f"""\
        seed = 1
        total_steps = 2048
        num_students = 8
        budget_range = [20, 60]
        rollout_len = 16
        minibatch_size = 64
        profile_pool = 8

        [[students]]
        family = "profiles"
        n_dims = 2
        cubes = [4, 6]

        [[students]]
        family = "{students_py}:make_line_students"
        n_dims = 1
        block_size = 4
        params = {{ rate = 0.2 }}
        """))


def test_tse_train_teacher_pauses_resumes_exactly_and_loads_as_a_teacher(tmp_path, monkeypatch, capsys):
    monkeypatch.chdir(tmp_path)
    students_py = tmp_path / "my_students.py"
    students_py.write_text(textwrap.dedent('''\
        import numpy as np
        from gymnasium import spaces
        ''') + "\n" + "\n".join(_source_of_line_students()))
    cfg = tmp_path / "t.toml"
    _write_config(cfg, "my_students.py")
    assert main(["train-teacher", str(cfg), "--out", "a", "--save-every", "3", "--log-every", "4",
                 "--stop-after", "1000", "--no-progress"]) == 0
    assert "paused: 1,024/2,048" in capsys.readouterr().out
    assert not (tmp_path / "a" / "summary.json").exists()
    assert main(["train-teacher", "--out", "a", "--resume", "--save-every", "3", "--log-every", "4",
                 "--no-progress"]) == 0
    assert main(["train-teacher", str(cfg), "--out", "b", "--save-every", "0", "--log-every", "4",
                 "--no-progress"]) == 0
    a, b = tmp_path / "a", tmp_path / "b"
    assert (a / "teacher.pt").read_bytes() == (b / "teacher.pt").read_bytes()
    assert (a / "progress.jsonl").read_text() == (b / "progress.jsonl").read_text()
    assert len((a / "progress.jsonl").read_text().splitlines()) == 4
    assert json.loads((a / "summary.json").read_text())["steps_done"] == 2048
    # refused: a run directory in use without --resume, a resume with another config
    capsys.readouterr()
    assert main(["train-teacher", str(cfg), "--out", "a", "--no-progress"]) == 2
    assert "already holds a run" in capsys.readouterr().err
    assert main(["train-teacher", str(cfg), "--out", "a", "--resume", "--set", "seed=2"]) == 2
    assert "differs from the run's in ['seed']" in capsys.readouterr().err
    # the result is a teacher
    teacher = baselines.make("rl-teacher", spaces.Box(np.array([-4.0, 0.5]), np.array([4.0, 8.0])),
                             checkpoint=str(a / "teacher.pt"), seed=0)
    task = teacher.sample_task()
    assert task.shape == (2,) and -4.0 <= task[0] <= 4.0


def _source_of_line_students():
    import inspect

    return [inspect.getsource(LineStudents), inspect.getsource(make_line_students)]


def test_the_shipped_training_configs_parse():
    from pathlib import Path

    files = sorted((Path(__file__).resolve().parents[2] / "benchmarks" / "rl_teacher_configs").glob("*.toml"))
    assert files
    for f in files:
        cfg = RLTeacherTrainingConfig.from_file(f)
        assert cfg.students and cfg.total_steps >= 1


def test_train_rl_teacher_takes_a_config_or_its_fields_never_both():
    """Issue 31: train_rl_teacher's training keywords are RLTeacherTrainingConfig's fields
    (an unknown one is named); a config and keywords together are refused instead of the
    keywords being ignored without a word."""
    from baselines.rl_teacher_config import RLTeacherTrainingConfig
    from baselines.rl_teacher_training import train_rl_teacher

    with pytest.raises(TypeError, match="total_stpes"):
        train_rl_teacher(total_stpes=10, log=None)
    with pytest.raises(TypeError, match="not both.*lr"):
        train_rl_teacher(RLTeacherTrainingConfig(total_steps=10), lr=1e-3, log=None)
    with pytest.raises(TypeError, match="not both.*profiles"):
        train_rl_teacher(RLTeacherTrainingConfig(total_steps=10), profiles="mixture", log=None)
