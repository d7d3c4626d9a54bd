"""Issue 28 (items 12, 13): command arguments are validated before any work or write, and
the TensorBoard callback keeps bounded memory and writes its histograms without a test set."""

from __future__ import annotations

import json

import numpy as np
import pytest
from bench_helpers import tiny_toy_experiment

from teacher_student_env.cli import main


def _experiment_file(tmp_path):
    exp = tiny_toy_experiment(episodes=200, teachers=("random",))
    data = {"name": exp.name, "kind": exp.kind, "teachers": exp.teachers, "seeds": exp.seeds,
            "configs": exp.configs}
    path = tmp_path / "tiny_toy.json"
    path.write_text(json.dumps(data))
    return path


@pytest.mark.parametrize("executor,workers", [("local", "0"), ("inline", "0"), ("inline", "-3"),
                                              ("local", "-3"), ("ray", "0")])
def test_bench_bad_workers_refused_before_anything_is_written(tmp_path, capsys, executor, workers):
    path = _experiment_file(tmp_path)
    out = tmp_path / "out"
    assert main(["bench", str(path), "--out", str(out), "--executor", executor,
                 "--workers", workers]) == 2
    err = capsys.readouterr().err
    assert "--workers" in err and "[1, inf)" in err
    assert not out.exists()  # no experiment.json, no run directory


@pytest.mark.parametrize("args", [["--progress-every", "-1"], ["--progress-every", "nan"],
                                  ["--scale", "0"], ["--seeds", "0"], ["--evals", "-1"]])
def test_bench_other_bad_arguments_refused_before_anything_is_written(tmp_path, capsys, args):
    path = _experiment_file(tmp_path)
    out = tmp_path / "out"
    assert main(["bench", str(path), "--out", str(out), "--executor", "inline", *args]) == 2
    assert args[0] in capsys.readouterr().err
    assert not out.exists()


def test_run_experiment_inline_refuses_bad_workers(tmp_path):
    from teacher_student_env.experiments import run_experiment
    from teacher_student_env.experiments.executors import InlineExecutor

    exp = tiny_toy_experiment(episodes=200, teachers=("random",))
    for bad, err in ((-3, ValueError), (0, ValueError), (True, TypeError), (2.0, TypeError)):
        with pytest.raises(err, match="workers"):
            run_experiment(exp, tmp_path / "o", executor="inline", workers=bad)
        with pytest.raises(err, match="workers"):
            InlineExecutor(bad)
    assert not (tmp_path / "o").exists()


@pytest.mark.parametrize("fps", ["0", "-1", "nan", "inf", "101"])
def test_render_bad_fps_refused_before_any_episode(tmp_path, capsys, monkeypatch, fps):
    from teacher_student_env.commands import render

    def no_loading(*a, **k):
        raise AssertionError("the run was loaded before --fps was checked")

    monkeypatch.setattr(render, "load_trained_student", no_loading)
    assert main(["render", str(tmp_path), "--fps", fps]) == 2
    assert "--fps" in capsys.readouterr().err


# ---------------------------------------------------------------------- item 12: TensorBoard
def _histograms(tb_dir):
    from tensorboard.backend.event_processing.event_accumulator import EventAccumulator

    acc = EventAccumulator(str(tb_dir), size_guidance={"histograms": 0})
    acc.Reload()
    return {tag: [e.step for e in acc.Histograms(tag)] for tag in acc.Tags()["histograms"]}


def test_tensorboard_without_a_test_set_writes_histograms(tmp_path):
    pytest.importorskip("torch")
    pytest.importorskip("tensorboard")
    from _run_helpers import SPACE, MeanTeacher, ScriptedStudent

    from teacher_student_env.run import Run, train

    run = Run.from_objects(MeanTeacher(SPACE, seed=0), ScriptedStudent(seed=0), total_steps=140)
    assert run.test_set is None
    train(run, tmp_path / "tb", tensorboard=True, progress=False)
    hist = _histograms(tmp_path / "tb" / "tb")
    assert set(hist) == {"teacher/task_difficulty", "teacher/task_noise"}
    assert hist["teacher/task_difficulty"] == [140]  # at the run's end (20 episodes of 7 steps)


def test_tensorboard_task_buffer_is_bounded():
    pytest.importorskip("torch")
    pytest.importorskip("tensorboard")
    from _run_helpers import SPACE

    from teacher_student_env.run.callbacks import TensorBoard
    from teacher_student_env.run.context import EpisodeRecord

    class Writer:
        def __init__(self):
            self.histograms = []

        def add_scalar(self, *a):
            pass

        def add_histogram(self, tag, values, step):
            self.histograms.append((tag, len(values), step))

    class Ctx:
        teacher = type("T", (), {"task_space": SPACE})()
        steps = 0

    cb = TensorBoard(histogram_every=100)
    cb.writer = Writer()
    longest = 0
    for k in range(1, 1051):
        cb.on_episode_end(Ctx, EpisodeRecord(k, 7 * k, np.array([0.5, 0.5]), 1.0, 7, 0.0, 0.0))
        longest = max(longest, len(cb.tasks))
    assert longest < 100
    assert len(cb.writer.histograms) == 2 * 10
    assert all(n == 100 for _, n, _ in cb.writer.histograms)
    with pytest.raises(ValueError, match="histogram_every"):
        TensorBoard(histogram_every=0)


@pytest.mark.parametrize("args,words", [(["--tasks", "a,b"], "--tasks"),
                                        (["--tasks", '[["0.5", "3"]]'], "--tasks"),
                                        (["--n", "0"], "--n")])
def test_render_bad_tasks_refused_before_the_run_is_loaded(tmp_path, capsys, monkeypatch, args, words):
    from teacher_student_env.commands import render

    def no_loading(*a, **k):
        raise AssertionError("the run was loaded before the arguments were checked")

    monkeypatch.setattr(render, "load_trained_student", no_loading)
    assert main(["render", str(tmp_path), *args]) == 2
    assert words in capsys.readouterr().err


def test_render_parse_tasks_refuses_json_strings_and_bools():
    from teacher_student_env.commands.render import parse_tasks

    for bad in ('[["0.5", "3"]]', "[[true, 1]]", '["1", 2]'):
        with pytest.raises(TypeError, match="--tasks"):
            parse_tasks(bad)
    assert parse_tasks("[[1, 2.5]]") == [[1.0, 2.5]]
