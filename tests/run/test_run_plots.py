"""``tse plot RUN_DIR`` on one ``tse train`` run: learning curve and the curriculum over time,
with the GMM teacher's Gaussians from its checkpoints and the task space's dimension names."""

from __future__ import annotations

import numpy as np
import pytest

from teacher_student_env.cli import main
from teacher_student_env.experiments.figures import dim_names_of
from teacher_student_env.experiments.run_plots import (
    curriculum_figure,
    is_run_dir,
    learning_curve_figure,
    read_run,
)

pytest.importorskip("matplotlib")
PNG_MAGIC = b"\x89PNG\r\n\x1a\n"


@pytest.fixture(scope="module")
def toy_run(tmp_path_factory):
    out = tmp_path_factory.mktemp("run") / "toy"
    assert main(["train", "--env", "toy", "--teacher", "alp-gmm", "--steps", "1200",
                 "--eval-every", "400", "--out", str(out), "--no-progress"]) == 0
    return out


def test_plot_on_a_training_run_writes_both_figures(toy_run, capsys):
    assert is_run_dir(toy_run) and not is_run_dir(toy_run / "checkpoints")
    assert main(["plot", str(toy_run)]) == 0
    text = capsys.readouterr().out
    assert "1,200 steps, 1,200 episodes, 4 evaluations" in text
    assert "alp-gmm teaching ToyStudent, seed 0" in text
    for name in ("learning_curve.png", "curriculum.png"):
        assert (toy_run / name).read_bytes()[:8] == PNG_MAGIC
        assert name in text


def test_curriculum_draws_the_gaussians_of_the_checkpointed_teacher(toy_run):
    from matplotlib.collections import PathCollection
    from matplotlib.patches import Ellipse

    run = read_run(toy_run)
    assert run.notes == []
    assert run.snapshots and all("means" in snap for _, snap in run.snapshots)
    assert run.dim_names[:2] == ["x0", "x1"]
    fig = curriculum_figure(run, panels=4)
    axes = [ax for ax in fig.axes if ax.get_label() != "<colorbar>"][:4]
    assert [ax.get_xlabel() for ax in axes] == ["x0"] * 4 and axes[0].get_ylabel() == "x1"
    # the last stretch holds the last checkpoint: its mixture is drawn, one ellipse a component
    n_components = len(run.snapshots[-1][1]["means"])
    ellipses = [p for p in axes[-1].patches if isinstance(p, Ellipse)]
    assert len(ellipses) == n_components >= 2
    assert not [p for p in axes[0].patches if isinstance(p, Ellipse)]  # no checkpoint there
    # every sampled task is drawn once, coloured by its return
    points = sum(len(c.get_offsets()) for ax in axes for c in ax.collections
                 if isinstance(c, PathCollection))
    assert points == 1200
    alp_fig = curriculum_figure(run, panels=2, colour="alp")
    from teacher_student_env.alp import NearestNeighbourALP

    tasks = [e["task"] for e in run.episodes]
    alp = NearestNeighbourALP(2).add_many(tasks, [e["return"] for e in run.episodes])
    first = alp_fig.axes[0].collections[0].get_array()
    assert np.allclose(np.asarray(first), np.asarray(alp)[: len(first)])
    with pytest.raises(ValueError, match="colour"):
        curriculum_figure(run, colour="rainbow")
    curve = learning_curve_figure(run)
    assert curve.axes[0].get_xlabel() == "environment steps"
    assert [int(x) for x in curve.axes[0].lines[0].get_xdata()] == [0, 400, 800, 1200]


def test_plot_refuses_a_directory_that_is_neither(tmp_path, capsys):
    assert main(["plot", str(tmp_path)]) == 2
    assert "neither a tse bench results directory" in capsys.readouterr().err


def test_dimension_names_come_from_the_task_space():
    assert dim_names_of({"env": {"id": "teacher_student_env/StumpTracks-v0"}}) == [
        "stump_height", "stump_spacing"]
    assert dim_names_of({"env": {"id": "teacher_student_env/PointMassReach-v0"}}) == [
        "goal_distance", "drag"]
    assert dim_names_of({"toy": {"n_dims": 2, "irrelevant_dims": 1}}) == ["x0", "x1", "irrelevant0"]
    assert dim_names_of({"env": {"id": "no/such-v0"}}) == ["p0", "p1"]
