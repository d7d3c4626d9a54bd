"""The paper's figures from a results directory, as PNG (matplotlib, imported lazily).

* :func:`plot_learning_curves`: % mastered vs environment steps, mean and standard error over
  seeds, one panel per config (Figures 3, 5 left, 10);
* :func:`plot_toy_medians`: median % unlocked vs episodes with every run faint, one panel per
  config, panels in rows by group (Appendix A, Figure 6);
* :func:`plot_final_boxplots`: final performance per teacher, one panel per config (Figures 9, 11);
* :func:`plot_snapshots`: tasks sampled after chosen episode counts coloured by ALP, with the
  GMM teachers' ellipses, RIAC's regions, Oracle's window (Figures 2 a-c, 7, 8), drawn from
  each teacher's documented ``snapshot()`` (keys ``means``/``covariances``/``weights``,
  ``regions``, ``window``);
* :func:`plot_test_map`: the test set's tasks, mastered (green) or not (red) at the end of a
  run (Figures 2 d, 5 right).

Task spaces of more than two dimensions are shown on their first two dimensions; axes carry
the task space's dimension names (:func:`dim_names_of`: ``stump_height``, ``x0``, ...).
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from pathlib import Path
from typing import Any

import numpy as np

from ..serialization import from_plain
from .analysis import ResultSet, aligned_curves, final_values, mean_sem

__all__ = [
    "COLOURS",
    "dim_names_of",
    "plot_final_boxplots",
    "plot_learning_curves",
    "plot_snapshots",
    "plot_test_map",
    "plot_toy_medians",
    "representative_run",
]

#: Teacher colours: the paper's (Random grey, Oracle black, RIAC orange, Covar-GMM green,
#: ALP-GMM blue), then one distinct colour for each other registered teacher, so a figure of
#: all of them never repeats a colour; other (user) teachers get :data:`USER_COLOURS` in turn.
COLOURS = {
    "random": "grey",
    "oracle": "black",
    "riac": "tab:orange",
    "covar-gmm": "tab:green",
    "alp-gmm": "tab:blue",
    "target": "tab:brown",
    "spdl": "tab:red",
    "currot": "tab:purple",
    "adr": "tab:pink",
    "goal-gan": "tab:olive",
    "setter-solver": "tab:cyan",
    "robust-plr": "gold",
    "plr": "darkgoldenrod",
    "accel": "navy",
    "sfl": "magenta",
    "rl-teacher": "teal",
    "rl-teacher-v1": "darkslategrey",
    "rl-teacher-v2": "cadetblue",
    "rl-teacher-mastery": "lightseagreen",
    "cell-lp": "saddlebrown",
    "acl": "slateblue",
    "vds": "mediumvioletred",
    "paired": "darkkhaki",
}

#: Colours of teachers not in :data:`COLOURS` (yours), the first unknown teacher first: dark,
#: saturated and unlike the built-in ones (they were the light half of tab20, so the user's
#: own teacher, often listed first, was the palest line of the figure).
USER_COLOURS = ("crimson", "darkorange", "forestgreen", "royalblue", "darkviolet",
                "saddlebrown", "deeppink", "olive", "dodgerblue", "indigo")


def _plt():
    try:
        import matplotlib
    except ImportError:  # pragma: no cover - depends on the installation
        raise ImportError(
            "figures need matplotlib: pip install 'teacher-student-env[plot]'"
        ) from None
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    return plt


def _colour(teacher: str, i: int, teachers: Sequence[str] | None = None) -> str:
    """The teacher's colour (:data:`COLOURS`); otherwise, with the figure's ``teachers``, the
    colour of its rank among the unknown ones there (:data:`USER_COLOURS`), else the ``i``-th."""
    base = teacher.removesuffix("@ref")  # a reference record's runs keep their teacher's colour
    if base in COLOURS:
        return COLOURS[base]
    name, _, label = base.partition("+")  # a knowledge level ("adr+high"): the teacher's colour,
    if label and name in COLOURS:         # darker at the lower level ("+low")
        if label != "low":
            return COLOURS[name]
        from matplotlib.colors import to_hex, to_rgb

        return to_hex(tuple(0.55 * c for c in to_rgb(COLOURS[name])))
    if teachers is not None and teacher in teachers:
        i = [t for t in teachers if t not in COLOURS].index(teacher)
    return USER_COLOURS[i % len(USER_COLOURS)]


def _grid(n: int, max_cols: int = 3) -> tuple[int, int]:
    cols = min(n, max_cols)
    return math.ceil(n / cols), cols


def _eng(ax) -> None:
    from matplotlib.ticker import EngFormatter

    ax.xaxis.set_major_formatter(EngFormatter())


def _xlabel(rs: ResultSet) -> str:
    return "environment steps" if rs.x_name == "env_steps" else "episodes"


def _metric_label(rs: ResultSet) -> str:
    return {"percent_mastered": "% mastered test tasks", "percent_unlocked": "% unlocked cubes",
            "discounted_return": "discounted return on the target",
            "success_rate": "success rate on the target"}.get(rs.metric, rs.metric)


def plot_learning_curves(rs: ResultSet, path: str | Path) -> Path:
    """Mean and standard error over seeds of the metric per teacher; a panel per config. The
    band is ``extra["band_sems"]`` standard errors wide on each side (default 1)."""
    plt = _plt()
    k = float(rs.experiment.get("extra", {}).get("band_sems", 1))
    cids = rs.config_ids
    rows, cols = _grid(len(cids))
    many = len(rs.teachers) > 6  # bands lighter, a larger panel, the legend beside it
    w, h = (7.2, 4.8) if many else (4.8, 3.8)
    fig, axes = plt.subplots(rows, cols, figsize=(w * cols, h * rows), squeeze=False)
    for ax, cid in zip(axes.flat, cids):
        for i, t in enumerate(rs.teachers):
            runs = rs.select(cid, t)
            if not runs:
                continue
            x, Y = aligned_curves(runs)
            m, se = mean_sem(Y)
            c = _colour(t, i, rs.teachers)
            ax.plot(x, m, color=c, linewidth=2, label=f"{t} (n={len(runs)})")
            ax.fill_between(x, m - k * se, m + k * se, color=c, alpha=0.12 if many else 0.25,
                            linewidth=0)
        ax.set_title(cid)
        ax.set_xlabel(_xlabel(rs))
        _eng(ax)
        band = "s.e." if k == 1 else f"{k:g} s.e."
        ax.set_ylabel(f"{_metric_label(rs)} (mean ± {band})")
        ax.set_ylim(bottom=0)
        ax.grid(alpha=0.3)
        if many:
            ax.legend(fontsize=7, loc="upper left", bbox_to_anchor=(1.01, 1.0))
        else:
            ax.legend(fontsize=7)
    for ax in list(axes.flat)[len(cids):]:
        ax.set_visible(False)
    fig.suptitle(f"{rs.experiment.get('name', '')}: learning curves")
    return _save(fig, path, plt)


def plot_toy_medians(rs: ResultSet, path: str | Path) -> Path:
    """Median over seeds (bold) and every run (faint) per teacher; panels in rows by group."""
    plt = _plt()
    cids = rs.config_ids
    groups: dict[str, list[str]] = {}
    for cid in cids:
        groups.setdefault(rs.group_of(cid), []).append(cid)
    if max(len(v) for v in groups.values()) == 1:  # one config per group: a single row
        groups = {"": [m for v in groups.values() for m in v]}
    n_rows = len(groups)
    n_cols = max(len(v) for v in groups.values())
    fig, axes = plt.subplots(n_rows, n_cols, figsize=(4.4 * n_cols, 3.5 * n_rows), squeeze=False)
    for r, (group, members) in enumerate(groups.items()):
        for c in range(n_cols):
            ax = axes[r][c]
            if c >= len(members):
                ax.set_visible(False)
                continue
            cid = members[c]
            for i, t in enumerate(rs.teachers):
                runs = rs.select(cid, t)
                if not runs:
                    continue
                x, Y = aligned_curves(runs)
                col = _colour(t, i, rs.teachers)
                for row in Y:
                    ax.plot(x, row, color=col, alpha=0.15, linewidth=0.7)
                ax.plot(x, np.median(Y, axis=0), color=col, linewidth=2.2, label=f"{t} (n={len(runs)})")
            ax.set_title(cid if group in ("", cid) else f"{group}: {cid}", fontsize=9)
            ax.set_xlabel(_xlabel(rs))
            _eng(ax)
            ax.set_ylim(0, 100)
            ax.grid(alpha=0.3)
            if c == 0:
                ax.set_ylabel(f"{_metric_label(rs)} (median)")
    # one legend for the figure, beside the panels: inside one (lower right) it covered the
    # curves that end low, Random's and ALP-GMM's
    handles, labels = [], []
    for ax in axes.flat:
        for h, lab in zip(*ax.get_legend_handles_labels()):
            if lab not in labels:
                handles.append(h)
                labels.append(lab)
    fig.suptitle("toy space (Appendix A): median, each run faint")
    fig.tight_layout()
    fig.legend(handles, labels, fontsize=8, loc="center left", bbox_to_anchor=(1.0, 0.5),
               frameon=False)
    return _save(fig, path, plt, tight=False)


def plot_final_boxplots(rs: ResultSet, path: str | Path) -> Path:
    """Box plots of the final metric per teacher (median line, quartile box, 1.5 IQR
    whiskers, outliers); a panel per config."""
    plt = _plt()
    cids = rs.config_ids
    rows, cols = _grid(len(cids))
    fig, axes = plt.subplots(rows, cols, figsize=(4.8 * cols, 3.8 * rows), squeeze=False)
    for ax, cid in zip(axes.flat, cids):
        teachers = [t for t in rs.teachers if final_values(rs, cid, t).size]
        data = [final_values(rs, cid, t) for t in teachers]
        bp = ax.boxplot(data, whis=1.5, patch_artist=True, medianprops={"color": "black", "linewidth": 2})  # gold vanished on orange
        ax.set_xticks(range(1, len(teachers) + 1), teachers, rotation=30, fontsize=8)
        for patch, t in zip(bp["boxes"], teachers):
            patch.set_facecolor(_colour(t, rs.teachers.index(t), rs.teachers))
            patch.set_alpha(0.5)
        ax.set_title(cid)
        ax.set_ylabel(f"final {_metric_label(rs)}")
        ax.grid(alpha=0.3, axis="y")
    for ax in list(axes.flat)[len(cids):]:
        ax.set_visible(False)
    fig.suptitle(f"{rs.experiment.get('name', '')}: final performance")
    return _save(fig, path, plt)


def plot_performance_profiles(rs: ResultSet, path: str | Path, *, reps: int = 2000) -> Path | None:
    """Performance profiles (Agarwal et al. 2021): for each teacher, the fraction of its runs
    (seeds x the configs every teacher ran) whose final metric exceeds tau, against tau, with a
    stratified bootstrap 95% band. None when no config is common to all teachers."""
    from .aggregate import performance_profile, stratified_bootstrap_ci
    from .analysis import teacher_scores

    _, scores = teacher_scores(rs)
    if not scores:
        return None
    plt = _plt()
    top = max(float(m.max()) for m in scores.values())
    taus = np.linspace(0.0, max(top, 1e-9), 101)
    fig, ax = plt.subplots(figsize=(7.5, 4.5))
    for i, (t, m) in enumerate(scores.items()):
        est, lo, hi = stratified_bootstrap_ci(performance_profile, m, taus=taus, reps=reps, seed=0)
        c = _colour(t, i, list(scores))
        ax.plot(taus, est, color=c, label=t, linestyle="--" if t.endswith("@ref") else "-")
        ax.fill_between(taus, lo, hi, color=c, alpha=0.12, linewidth=0)
    ax.set_xlabel(f"final {_metric_label(rs)} (tau)")
    ax.set_ylabel("fraction of runs > tau")
    ax.set_ylim(-0.02, 1.02)
    ax.grid(alpha=0.3)
    ax.legend(loc="center left", bbox_to_anchor=(1.01, 0.5), fontsize=8, frameon=False)
    ax.set_title(f"{rs.experiment.get('name', '')}: performance profiles (runs over seeds x configs)")
    return _save(fig, path, plt)


def representative_run(rs: ResultSet, config_id: str, teacher: str):
    """The run whose final metric is the median of its condition (lowest seed on ties)."""
    runs = rs.select(config_id, teacher)
    if not runs:
        return None
    finals = np.asarray([r.final for r in runs])
    target = np.sort(finals)[(len(finals) - 1) // 2]
    return runs[int(np.flatnonzero(finals == target)[0])]


def _bounds(run) -> tuple[np.ndarray, np.ndarray] | None:
    """The task space of a run: as recorded in its result (``task_bounds``), else the env's
    ``task_bounds`` argument, else the toy space, else the test set's bounds, else the task
    space of the env its config names (built once to read it)."""
    rec = getattr(run, "payload", {}).get("task_bounds")
    if rec is not None:
        arr = np.asarray(rec, dtype=np.float64)
        return arr[0], arr[1]
    cfg = run.spec.config
    b = cfg.get("env", {}).get("kwargs", {}).get("task_bounds")
    toy = cfg.get("toy")
    if toy is None and cfg.get("student", {}).get("name") == "toy":
        toy = {"n_dims": 2, **cfg["student"].get("kwargs", {})}
    if b is None and toy is not None:
        d = int(toy["n_dims"]) + int(toy.get("irrelevant_dims", 0))
        return np.zeros(d), np.ones(d)
    if b is None:
        b = cfg.get("test_set", {}).get("bounds")
    if b is None:
        return _env_task_bounds(cfg.get("env"))
    arr = np.asarray(b, dtype=np.float64)
    return arr[:, 0], arr[:, 1]


def _env_task_bounds(env_cfg: Any) -> tuple[np.ndarray, np.ndarray] | None:
    """``(low, high)`` of the task space of the env ``{"id", "kwargs"}`` (None if it cannot be
    built here: results written before ``task_bounds`` was recorded)."""
    if not isinstance(env_cfg, dict) or not env_cfg.get("id"):
        return None
    import gymnasium as gym

    import teacher_student_env  # noqa: F401  (registers the library's ids)
    from teacher_student_env.envs.parametric import get_task_space

    try:
        env = gym.make(env_cfg["id"], **(env_cfg.get("kwargs") or {}))
    except (gym.error.Error, ImportError, TypeError, ValueError):
        return None
    try:
        space = get_task_space(env)
        return (np.asarray(space.low, dtype=np.float64), np.asarray(space.high, dtype=np.float64))
    except (TypeError, ValueError, AttributeError):
        return None
    finally:
        env.close()


def dim_names_of(config: dict[str, Any], d: int = 2) -> list[str]:
    """The task-space dimension names of a run's config (at least ``d`` of them).

    In order: the config's own ``dim_names``; the toy space's (``x0, x1, ...`` then
    ``irrelevant0, ...``); the ``dim_names`` its gymnasium env class declares (read from the
    registered entry point, no env is built and no physics engine imported); else
    ``p0, p1, ...`` (as :func:`teacher_student_env.spaces.dim_names`).
    """
    names = config.get("dim_names")
    toy = config.get("toy")
    if toy is None and config.get("student", {}).get("name") == "toy":
        toy = {"n_dims": 2, **config["student"].get("kwargs", {})}
    if not names and toy is not None:
        n, irr = int(toy.get("n_dims", 2)), int(toy.get("irrelevant_dims", 0))
        names = [f"x{i}" for i in range(n)] + [f"irrelevant{i}" for i in range(irr)]
    env_id = (config.get("env") or {}).get("id") if isinstance(config.get("env"), dict) else None
    if not names and env_id:
        names = _env_dim_names(env_id)
    names = list(names or [])
    return names + [f"p{i}" for i in range(len(names), d)]


def _env_dim_names(env_id: str) -> list[str]:
    import importlib

    import gymnasium as gym

    import teacher_student_env  # noqa: F401  (registers the library's ids)

    try:
        entry = gym.spec(env_id).entry_point
    except gym.error.Error:
        return []
    if isinstance(entry, str):
        module, _, attr = entry.partition(":")
        try:
            entry = getattr(importlib.import_module(module), attr)
        except (ImportError, AttributeError):
            return []
    return [str(n) for n in getattr(entry, "dim_names", ()) or ()]


def _draw_teacher_state(ax, snap: dict[str, Any], lo: np.ndarray, hi: np.ndarray) -> None:
    """Ellipses, regions or window of a teacher snapshot, on dimensions 0 and 1."""
    from matplotlib.patches import Ellipse, Rectangle

    space = snap.get("space", "task")  # GMMs may live on the normalised [-1, 1]^d space

    def to_task(points: np.ndarray) -> np.ndarray:
        if space == "normalised":
            return lo[:2] + (points + 1.0) * 0.5 * (hi[:2] - lo[:2])
        return points

    if snap.get("means") is not None and snap.get("covariances") is not None:
        means = np.asarray(snap["means"], dtype=np.float64)
        covs = np.asarray(snap["covariances"], dtype=np.float64)
        weights = np.asarray(snap.get("weights", np.ones(len(means))), dtype=np.float64)
        scale = (hi[:2] - lo[:2]) / 2.0 if space == "normalised" else np.ones(2)
        for mu, cov, w in zip(means, covs, weights):
            c2 = cov[:2, :2] * np.outer(scale, scale)
            vals, vecs = np.linalg.eigh(c2)
            vals = np.clip(vals, 1e-12, None)
            angle = math.degrees(math.atan2(vecs[1, -1], vecs[0, -1]))
            centre = to_task(mu[None, :2])[0]
            ax.add_patch(
                Ellipse(centre, 2 * 2 * math.sqrt(vals[-1]), 2 * 2 * math.sqrt(vals[0]), angle=angle,
                        fill=False, edgecolor="tab:red", linewidth=0.6 + 3 * float(w))
            )
    if "regions" in snap:
        for reg in snap["regions"]:
            if not reg.get("leaf", True):  # RIAC keeps its split tree; draw the leaves
                continue
            low = np.asarray(reg.get("low", reg.get("bounds", [[0, 0], [0, 0]])[0]), dtype=np.float64)
            high = np.asarray(reg.get("high", reg.get("bounds", [[0, 0], [0, 0]])[1]), dtype=np.float64)
            ax.add_patch(
                Rectangle(low[:2], *(high[:2] - low[:2]), fill=False, edgecolor="black", linewidth=0.8)
            )
    if "window_low" in snap or "window" in snap:
        w = snap.get("window")
        if "window_low" in snap:
            low, high = snap["window_low"], snap["window_high"]
        elif isinstance(w, dict):
            low, high = w["low"], w["high"]
        else:
            low, high = w[0], w[1]
        low = np.asarray(low, dtype=np.float64)
        high = np.asarray(high, dtype=np.float64)
        ax.add_patch(
            Rectangle(low[:2], *(high[:2] - low[:2]), fill=False, edgecolor="tab:blue", linewidth=2)
        )


def plot_snapshots(rs: ResultSet, path: str | Path, config_id: str, teachers: Sequence[str] | None = None) -> Path | None:
    """One row per teacher (its representative run), one column per snapshot episode count:
    the next tasks sampled, coloured by ALP, over the teacher's state. None if no snapshots."""
    plt = _plt()
    rows = []
    for t in teachers or rs.teachers:
        run = representative_run(rs, config_id, t)
        if run is not None and run.payload.get("snapshots"):
            rows.append((t, run))
    if not rows:
        return None
    n_cols = max(len(run.payload["snapshots"]) for _, run in rows)
    vmax = max(
        [max(s.get("alp") or [0.0]) for _, run in rows for s in run.payload["snapshots"]] + [1e-9]
    )
    fig, axes = plt.subplots(len(rows), n_cols, figsize=(max(3.4 * n_cols, 6.0), 3.0 * len(rows)),
                             squeeze=False)
    for r, (t, run) in enumerate(rows):
        b = _bounds(run)
        for c in range(n_cols):
            ax = axes[r][c]
            snaps = run.payload["snapshots"]
            if c >= len(snaps):
                ax.set_visible(False)
                continue
            s = snaps[c]
            tasks = np.asarray(s.get("tasks", []), dtype=np.float64).reshape(-1, b[0].size if b else 2)
            alp = np.asarray(s.get("alp", []), dtype=np.float64)
            if tasks.size:
                sc = ax.scatter(tasks[:, 0], tasks[:, 1], c=alp, cmap="viridis", s=8, vmin=0,
                                vmax=vmax)
                if c == n_cols - 1 or c == len(snaps) - 1:
                    fig.colorbar(sc, ax=ax, fraction=0.046, label="ALP")
            if b is not None:
                _draw_teacher_state(ax, from_plain(s.get("snapshot", {})), b[0], b[1])
                ax.set_xlim(b[0][0], b[1][0])
                ax.set_ylim(b[0][1], b[1][1])
            ax.set_title(f"{t}, seed {run.spec.seed}: after {s['episode']} episodes", fontsize=8)
            names = dim_names_of(run.spec.config)
            ax.set_xlabel(names[0], fontsize=8)
            ax.set_ylabel(names[1], fontsize=8)
    fig.suptitle(f"{config_id}: teacher snapshots (next tasks coloured by ALP)")
    return _save(fig, path, plt)


def plot_test_map(rs: ResultSet, path: str | Path, config_id: str, teachers: Sequence[str] | None = None) -> Path | None:
    """The test set's tasks, green where the representative run of each teacher masters them
    at the end (return above the threshold), red otherwise. None without test maps."""
    plt = _plt()
    rows = []
    for t in teachers or rs.teachers:
        run = representative_run(rs, config_id, t)
        tm = run.payload.get("test_map") if run is not None else None
        if not tm:
            continue
        if run.spec.config.get("test_set", {}).get("kind") == "target" and "successes" not in tm:
            continue  # returns on a target distribution against a mastery threshold: no meaning
        rows.append((t, run))
    if not rows:
        return None
    fig, axes = plt.subplots(1, len(rows), figsize=(3.6 * len(rows), 3.3), squeeze=False)
    for ax, (t, run) in zip(axes[0], rows):
        tm = run.payload["test_map"]
        tasks = np.asarray(tm["tasks"], dtype=np.float64)
        if "successes" in tm:  # the env's own success (the point mass's gate passed)
            ok = np.asarray(tm["successes"], dtype=bool)
            yes, no = "success", "failure"
        else:
            returns = np.asarray(tm["returns"], dtype=np.float64)
            ok = returns > float(tm.get("threshold", 230.0))
            yes, no = "mastered", "not mastered"
        ax.scatter(tasks[~ok, 0], tasks[~ok, 1], c="tab:red", s=18, label=no)
        ax.scatter(tasks[ok, 0], tasks[ok, 1], c="tab:green", s=18, label=yes)
        ax.set_title(f"{t}, seed {run.spec.seed}: {100 * ok.mean():.0f}% {yes}", fontsize=8)
        b = tm.get("bounds")
        if b is not None:
            b = np.asarray(b, dtype=np.float64)
            ax.set_xlim(b[0][0], b[0][1])
            ax.set_ylim(b[1][0], b[1][1])
        elif (tb := _bounds(run)) is not None:
            ax.set_xlim(tb[0][0], tb[1][0])
            ax.set_ylim(tb[0][1], tb[1][1])
        names = tm.get("dim_names") or dim_names_of(run.spec.config)
        ax.set_xlabel(names[0])
        ax.set_ylabel(names[1])
    axes[0][0].legend(fontsize=7)
    fig.suptitle(f"{config_id}: test set at the end of training")
    return _save(fig, path, plt)


def _save(fig, path: str | Path, plt, tight: bool = True) -> Path:
    """Write ``fig`` as a PNG (110 dpi; ``bbox_inches="tight"`` so that a legend placed beside
    the panels is kept) and close it."""
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    if tight:
        fig.tight_layout()
    fig.savefig(path, dpi=110, bbox_inches="tight")
    plt.close(fig)
    return path
