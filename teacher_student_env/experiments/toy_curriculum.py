"""A toy-space curriculum as it moves: snapshots of a teacher's samples over time (the demo's
picture of Appendix A, after the paper's Figure 2).

:func:`record_curriculum` plays one teacher with a fresh 2-D
:class:`~teacher_student_env.toy.ToyStudent` (the faithful per-episode loop) and keeps, at each
episode count of ``at``: the tasks of the ``window`` episodes before it with their ALP (the
absolute return difference to the nearest earlier task, :class:`~teacher_student_env.alp.
NearestNeighbourALP`), the teacher's :meth:`~teacher_student_env.teacher.Teacher.snapshot`,
the student's unlocked and mastered cubes and its ``percent_unlocked``.
:func:`curriculum_figure` draws one row per teacher: the cube grid (unlocked cubes shaded,
mastered ones darker), the recent tasks coloured by ALP and the teacher's state over them
(ALP-GMM's Gaussians as ellipses), and a last panel with % unlocked against episodes.
"""

from __future__ import annotations

from collections.abc import Sequence
from typing import Any

import numpy as np

from ..alp import NearestNeighbourALP
from ..threads import single_threaded
from ..toy import ToyStudent
from .toy_runs import make_baseline

__all__ = ["curriculum_figure", "record_curriculum"]


def record_curriculum(
    teacher: str,
    *,
    seed: int = 0,
    cubes_per_dim: int = 10,
    at: Sequence[int] = (1000, 4000, 10000, 20000),
    window: int = 250,
    curve_every: int = 250,
    teacher_kwargs: dict[str, Any] | None = None,
) -> dict[str, Any]:
    """Play ``teacher`` (a baselines name) on the 2-D toy space for ``max(at)`` episodes.

    Returns ``{"teacher", "seed", "cubes_per_dim", "snapshots": [{"episode", "tasks" (w, 2),
    "alp" (w,), "teacher" (its snapshot), "unlocked" / "mastered" (cubes_per_dim,
    cubes_per_dim) bool, indexed [x0 bin, x1 bin], "percent_unlocked"}], "curve": {"episode",
    "percent_unlocked"}}``.
    """
    at = sorted({int(a) for a in at})
    if not at or at[0] < 1:
        raise ValueError(f"at must hold episode counts >= 1; got {at}")
    student = ToyStudent(2, cubes_per_dim, seed=seed)
    t = make_baseline(teacher, student.task_space, seed, **(teacher_kwargs or {}))
    n = at[-1]
    tasks = np.empty((n, 2))
    returns = np.empty(n)
    centres = (np.arange(cubes_per_dim) + 0.5) / cubes_per_dim
    grid = np.stack(np.meshgrid(centres, centres, indexing="ij"), axis=-1).reshape(-1, 2)
    snaps: list[dict[str, Any]] = []
    curve_x, curve_y = [0], [student.percent_unlocked()]
    with single_threaded():
        for ep in range(n):
            task = t.sample_task()
            r = student.run_episode(task)
            t.update(task, r)
            tasks[ep], returns[ep] = task, r
            done = ep + 1
            if done % curve_every == 0 or done == n:
                curve_x.append(done)
                curve_y.append(student.percent_unlocked())
            if done in at:
                lo = max(0, done - window)
                alp = NearestNeighbourALP(2).add_many(tasks[:done], returns[:done])
                snaps.append({
                    "episode": done,
                    "tasks": tasks[lo:done].copy(),
                    "alp": np.asarray(alp[lo:done], dtype=np.float64),
                    "teacher": t.snapshot(),
                    "unlocked": student.is_unlocked(grid).reshape(cubes_per_dim, cubes_per_dim),
                    "mastered": (student.counts(grid) > 75).reshape(cubes_per_dim, cubes_per_dim),
                    "percent_unlocked": student.percent_unlocked(),
                })
    return {"teacher": teacher, "seed": seed, "cubes_per_dim": cubes_per_dim, "snapshots": snaps,
            "curve": {"episode": curve_x, "percent_unlocked": curve_y}}


def curriculum_figure(records: Sequence[dict[str, Any]]):
    """One row per record of :func:`record_curriculum`; returns the matplotlib figure."""
    from matplotlib.colors import ListedColormap

    from .figures import COLOURS, _draw_teacher_state, _plt

    plt = _plt()
    n_cols = max(len(r["snapshots"]) for r in records) + 1
    fig, axes = plt.subplots(len(records), n_cols, figsize=(2.9 * n_cols, 2.9 * len(records)),
                             squeeze=False, layout="constrained")
    vmax = max([float(np.max(s["alp"], initial=0.0)) for r in records for s in r["snapshots"]]
               + [1e-9])
    cubes = ListedColormap([(1, 1, 1), (0.80, 0.92, 0.80), (0.55, 0.80, 0.55)])
    sc = None
    for row, rec in zip(axes, records):
        k = rec["cubes_per_dim"]
        for ax, s in zip(row, rec["snapshots"]):
            state = s["unlocked"].astype(int) + s["mastered"].astype(int)
            ax.imshow(state.T, origin="lower", extent=(0, 1, 0, 1), cmap=cubes, vmin=0, vmax=2)
            for g in np.linspace(0, 1, k + 1):
                ax.axhline(g, color="0.85", linewidth=0.4)
                ax.axvline(g, color="0.85", linewidth=0.4)
            sc = ax.scatter(s["tasks"][:, 0], s["tasks"][:, 1], c=s["alp"], cmap="viridis", s=7,
                            vmin=0, vmax=vmax)
            _draw_teacher_state(ax, s["teacher"], np.zeros(2), np.ones(2))
            ax.set_xlim(0, 1)
            ax.set_ylim(0, 1)
            ax.set_title(f"{rec['teacher']}: episode {s['episode']:,}\n"
                         f"{s['percent_unlocked']:.0f}% unlocked", fontsize=8)
            ax.set_xlabel("x0", fontsize=8)
            ax.set_ylabel("x1", fontsize=8)
            ax.tick_params(labelsize=7)
        for ax in row[len(rec["snapshots"]):-1]:
            ax.set_visible(False)
    curve_ax = axes[0][-1]
    for i, rec in enumerate(records):
        c = rec["curve"]
        curve_ax.plot(c["episode"], c["percent_unlocked"], linewidth=2,
                      color=COLOURS.get(rec["teacher"], f"C{i}"), label=rec["teacher"])
    curve_ax.set_xlabel("episodes", fontsize=8)
    curve_ax.set_ylabel("% unlocked cubes", fontsize=8)
    curve_ax.set_ylim(0, 100)
    curve_ax.grid(alpha=0.3)
    curve_ax.legend(fontsize=7)
    curve_ax.tick_params(labelsize=7)
    for row in axes[1:]:
        row[-1].axis("off")
    if sc is not None:
        # the colourbar goes under the curve, in the column's free cell (beside the last
        # snapshot column it was squeezed between the panels and read as the curve's scale)
        if len(axes) > 1:
            cax = axes[1][-1].inset_axes((0.05, 0.55, 0.9, 0.09))
        else:
            cax = curve_ax.inset_axes((0.05, -0.55, 0.9, 0.07))
        cb = fig.colorbar(sc, cax=cax, orientation="horizontal")
        cb.set_label("ALP of the task (snapshot panels)", fontsize=8)
        cb.ax.tick_params(labelsize=7)
    fig.suptitle("the curriculum on the toy space: the last 250 tasks before each snapshot, "
                 "coloured by ALP; unlocked cubes green (mastered darker); ALP-GMM's Gaussians red",
                 fontsize=9)
    return fig
