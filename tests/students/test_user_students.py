"""Students of your own through every entry point (``--student module:factory``, experiment
files' ``"student": {"factory": ...}``), and the shipped TD3 factory."""

from __future__ import annotations

import json
import textwrap

import pytest

from teacher_student_env.cli import main

STUDENT_FILE = textwrap.dedent('''
    import numpy as np

    from teacher_student_env.envs.parametric import get_task_space


    class ConstantStudent:
        """Plays every episode with one constant action (no learning): cheap and exact."""

        def __init__(self, env_factory, seed, action):
            self.env = env_factory()
            self.task_space = get_task_space(self.env)
            self.action = np.full(self.env.action_space.shape, action, dtype=np.float32)
            self.seed, self.episodes, self.last_episode_length = seed, 0, 0

        def _play(self, task):
            self.env.reset(seed=self.seed + self.episodes, options={"task": task})
            total, n, done = 0.0, 0, False
            while not done:
                _, r, term, trunc, _ = self.env.step(self.action)
                total, n, done = total + float(r), n + 1, term or trunc
            return total, n

        def run_episode(self, task):
            total, self.last_episode_length = self._play(task)
            self.episodes += 1
            return total

        def evaluate(self, tasks):
            return np.array([self._play(t)[0] for t in tasks])

        def state_dict(self):
            return {"episodes": self.episodes}

        def load_state_dict(self, state):
            self.episodes = int(state["episodes"])


    def make_student(env_factory, *, seed, action=0.0):
        return ConstantStudent(env_factory, seed, action)


    def not_a_student(env_factory, *, seed):
        return object()
''')


@pytest.fixture
def student_file(tmp_path):
    path = tmp_path / "my_students.py"
    path.write_text(STUDENT_FILE)
    return path


def test_train_and_evaluate_a_factory_student_from_the_cli(tmp_path, student_file, capsys):
    out = tmp_path / "run"
    rc = main(["train", "--env", "point-mass", "--teacher", "random",
               "--student", f"{student_file}:make_student", "--student-param", "action=0.5",
               "--steps", "250", "--test-set", "uniform:4", "--out", str(out), "--no-progress"])
    assert rc == 0
    spec = json.loads((out / "config.json").read_text())["spec"]
    assert spec["student"] == f"{student_file}:make_student"
    assert spec["student_params"] == {"action": 0.5}
    capsys.readouterr()
    assert main(["evaluate", str(out), "--import", str(student_file)]) == 0
    assert "test tasks: mean return" in capsys.readouterr().out


def test_bad_student_factories_fail_loudly(tmp_path, student_file, capsys):
    from teacher_student_env.run import RunSpec, build_run

    spec = RunSpec(env="point-mass", total_steps=10, student=f"{student_file}:nothing_here")
    with pytest.raises(ValueError, match="nothing_here"):
        build_run(spec)
    with pytest.raises(TypeError, match="lacks"):
        build_run(spec.replace(student=f"{student_file}:not_a_student"))
    with pytest.raises(ValueError, match="no module named"):
        build_run(spec.replace(student="no_such_module_here:make"))
    with pytest.raises(ValueError, match="unknown_param"):
        build_run(spec.replace(student=f"{student_file}:make_student",
                               student_params={"unknown_param": 1}))


def test_evaluate_on_a_run_of_python_objects_gives_cli_advice(tmp_path, capsys):
    from _run_helpers import scripted

    from teacher_student_env.run import train

    out = tmp_path / "objects"
    train(scripted(30), out, progress=False)
    assert main(["evaluate", str(out)]) == 2
    err = capsys.readouterr().err
    # it said "pass teacher= and student= to load_run": advice for Python, given to a CLI user
    assert "tse train --student module:factory" in err and "load_run(" in err


def test_bench_student_flag_and_experiment_file_factories(tmp_path, student_file, capsys):
    from teacher_student_env.commands.bench import set_student
    from teacher_student_env.experiments import load_experiment
    from teacher_student_env.experiments.student_runs import train_spec

    exp = load_experiment("point_mass_gate")
    set_student(exp, f"{student_file}:make_student")
    runs = exp.expand(0.01, teachers=["random"], seeds=1)
    assert train_spec(runs[0]).student == f"{student_file}:make_student"
    with pytest.raises(ValueError, match="student experiments"):
        set_student(load_experiment("toy_space"), "sac")
    # an experiment file with a student factory and its kwargs, run by tse bench
    data = json.loads(json.dumps({
        "name": "mine", "kind": "student", "teachers": ["random"], "seeds": 1,
        "defaults": {"env": {"id": "teacher_student_env/PointMassReach-v0", "kwargs": {}},
                     "student": {"factory": f"{student_file}:make_student",
                                 "kwargs": {"action": 0.25}},
                     "test_set": {"kind": "uniform", "n_tasks": 3, "seed": 0},
                     "budget": {"total_steps": 200, "eval_every": 100}},
        "configs": [{"id": "reach"}]}))
    path = tmp_path / "mine.json"
    path.write_text(json.dumps(data))
    rc = main(["bench", str(path), "--executor", "inline", "--out", str(tmp_path / "b"),
               "--progress-every", "0"])
    assert rc == 0, capsys.readouterr()
    assert "1/1 runs done" in capsys.readouterr().out


def test_shipped_td3_factory_is_importable_from_the_package():
    pytest.importorskip("torchrl")
    from teacher_student_env.run import RunSpec, build_run

    spec = RunSpec(env="point-mass", total_steps=50,
                   student="teacher_student_env.students.td3:make_td3_student",
                   student_params={"hidden_sizes": [16, 16], "batch_size": 16,
                                   "random_steps": 20, "update_after": 20, "buffer_size": 500})
    run = build_run(spec)
    assert type(run.student).__name__ == "TorchRLStudent"
    run.student.run_episode(run.student.task_space.sample())
