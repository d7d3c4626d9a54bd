"""``tse render RUN_DIR``: the trained student's episodes on chosen tasks as a GIF (or MP4),
with the returns ``tse evaluate`` counts, and clear errors where it cannot."""

from __future__ import annotations

import re

import numpy as np
import pytest

from teacher_student_env import video
from teacher_student_env.cli import main
from teacher_student_env.commands.render import load_trained_student, parse_tasks

PIL = pytest.importorskip("PIL.Image")


@pytest.fixture(scope="module")
def pm_run(tmp_path_factory):
    pytest.importorskip("torchrl")
    out = tmp_path_factory.mktemp("render") / "pm"
    assert main(["train", "--env", "point-mass", "--teacher", "random", "--out", str(out),
                 "--student-param", "hidden_sizes=[8]", "--student-param", "batch_size=8",
                 "--student-param", "random_steps=50", "--student-param", "update_after=8",
                 "--student-param", "buffer_size=1000", "--test-set", "uniform:4",
                 "--eval-every", "200", "--steps", "200", "--no-progress"]) == 0
    return out


def _returns(text: str) -> dict[int, float]:
    return {int(i): float(r) for i, r in re.findall(r"task (\d+): .*: return (-?[\d.]+) in", text)}


def test_render_test_tasks_with_the_evaluation_returns(pm_run, capsys):
    capsys.readouterr()
    assert main(["render", str(pm_run), "--n", "3", "--max-steps", "1000", "--every", "5"]) == 0
    text = capsys.readouterr().out
    shown = _returns(text)
    assert sorted(shown) == [0, 2, 3]  # spread over the 4 test tasks
    student, _, test_set, _ = load_trained_student(pm_run)
    expected = student.evaluate(test_set.tasks)
    for i, r in shown.items():
        assert r == pytest.approx(expected[i], abs=0.01)
    gif = PIL.open(pm_run / "render.gif")
    assert gif.format == "GIF" and gif.n_frames > 10
    assert "goal_distance=" in text


def test_render_chosen_tasks_into_a_named_file(pm_run, tmp_path, capsys):
    out = tmp_path / "mine.gif"
    assert main(["render", str(pm_run), "--tasks", "1,0.5;2,1", "--max-steps", "10",
                 "--out", str(out)]) == 0
    text = capsys.readouterr().out
    assert "goal_distance=1.00, drag=0.50" in text and "goal_distance=2.00, drag=1.00" in text
    assert "in 10 steps" in text
    assert PIL.open(out).n_frames >= 2


def test_render_errors(pm_run, tmp_path, capsys, monkeypatch):
    assert main(["render", str(pm_run), "--tasks", "99,99"]) == 2
    assert "--tasks" in capsys.readouterr().err
    assert main(["render", str(pm_run), "--out", str(tmp_path / "x.avi")]) == 2
    assert ".gif or .mp4" in capsys.readouterr().err
    monkeypatch.setattr(video, "mp4_writer", lambda: None)
    assert main(["render", str(pm_run), "--out", str(tmp_path / "x.mp4")]) == 2
    assert "needs ffmpeg" in capsys.readouterr().err
    assert not (tmp_path / "x.mp4").exists()
    toy = tmp_path / "toy"
    assert main(["train", "--env", "toy", "--teacher", "random", "--steps", "20", "--out",
                 str(toy), "--no-progress"]) == 0
    capsys.readouterr()
    assert main(["render", str(toy)]) == 2
    assert "toy-space run" in capsys.readouterr().err


def test_parse_tasks():
    assert parse_tasks("0.5,3;2,1") == parse_tasks("[[0.5, 3], [2, 1]]") == [[0.5, 3.0], [2.0, 1.0]]
    assert parse_tasks("[1, 2]") == [[1.0, 2.0]]
    with pytest.raises(ValueError, match="--tasks"):
        parse_tasks("a,b")


def test_write_animation_gif_and_refusals(tmp_path):
    frames = [np.full((20, 30, 3), 40 * i, dtype=np.uint8) for i in range(4)]
    path = video.write_animation(frames, tmp_path / "a.gif", fps=10)
    gif = PIL.open(path)
    assert gif.size == (30, 20) and gif.n_frames == 4 and gif.info["duration"] == 100
    with pytest.raises(ValueError, match="same shape"):
        video.write_animation(frames + [np.zeros((5, 5, 3), np.uint8)], tmp_path / "b.gif")
    with pytest.raises(ValueError, match=".gif or .mp4"):
        video.write_animation(frames, tmp_path / "c.png")
    assert not list(tmp_path.glob("*.part*"))
    captioned = video.caption(np.zeros((40, 120, 3), np.uint8), "hi\nthere")
    assert captioned.shape == (40, 120, 3) and captioned[:20, :20].max() == 255
