"""Are the failed returns bimodal? A check of the "floor only when failures have two modes"
idea for ``rl-teacher-mastery`` (issue 30).

For each run, the failed training returns (below the success threshold), scaled by the
teacher's ``return_bounds``, are split in two by Otsu's method (the cut that maximises the
between-class variance, on 1,000 bins), and the split's separation ``eta`` = between-class
variance / total variance is printed (in [0, 1]: 2/pi = 0.64 for one Gaussian, near 1 for two
well-separated modes), with the cut and the median (the session-13 floor). Runs read: the point
mass (a ``tse bench point_mass_gate`` results directory; discounted returns, bounds 0-20,
threshold 4), the walkers (a ``stump_tracks_ppo`` directory; bounds -150-350, threshold 230),
and toy skill profiles played here by ``rl-teacher-mastery`` (5,000 episodes, 2-D, 5 cubes):

    python -m benchmarks.rl_teacher_failure_modes --point-mass DIR --teacher NAME --walker DIR --walker-teacher NAME
"""

from __future__ import annotations

import argparse
from collections.abc import Sequence
from pathlib import Path

import numpy as np

from teacher_student_env.run import read_jsonl


def otsu_separation(x: np.ndarray, bins: int = 1000) -> tuple[float, float]:
    """``(eta, cut)`` of Otsu's two-class split of ``x`` (1-D): eta = between-class variance /
    total variance in [0, 1] (0 for a constant sample), cut the upper edge of the lower class (with a gap between the modes, the first cut in it)."""
    x = np.asarray(x, dtype=np.float64)
    if x.size < 2 or x.var() == 0.0:
        return 0.0, float(x[0]) if x.size else float("nan")
    h, edges = np.histogram(x, bins=bins)
    centres = 0.5 * (edges[1:] + edges[:-1])
    n = np.cumsum(h)[:-1].astype(np.float64)
    total = float(h.sum())
    s = np.cumsum(h * centres)[:-1]
    mean = float((h * centres).sum()) / total
    w0 = n / total
    ok = (n > 0) & (n < total)
    mu0 = np.where(ok, s / np.maximum(n, 1.0), 0.0)
    mu1 = np.where(ok, (mean * total - s) / np.maximum(total - n, 1.0), 0.0)
    between = np.where(ok, w0 * (1.0 - w0) * (mu0 - mu1) ** 2, 0.0)
    k = int(np.argmax(between))
    # the between-class variance of binned values, against the binned total variance
    binned = float((h * (centres - mean) ** 2).sum()) / total
    return float(between[k] / binned) if binned > 0 else 0.0, float(edges[k + 1])


def failed_scaled(returns: Sequence[float], bounds: tuple[float, float], threshold: float) -> np.ndarray:
    """The returns below ``threshold``, scaled by ``bounds`` onto [0, 1]."""
    r = np.asarray(returns, dtype=np.float64)
    lo, hi = bounds
    return (r[r < threshold] - lo) / (hi - lo)


def _runs(root: Path, teacher: str) -> list[tuple[str, list[float]]]:
    out = []
    for d in sorted((root / "runs").glob(f"*/{teacher}/seed_*")):
        eps = read_jsonl(d / "train" / "episodes.jsonl")
        out.append((d.name, [e["return"] for e in eps if not e.get("eval_only", False)]))
    if not out:
        raise SystemExit(f"no runs of {teacher!r} under {root}/runs")
    return out


def _toy(profile: str, seed: int, episodes: int = 5000) -> tuple[list[float], tuple[float, float], float]:
    import baselines
    from teacher_student_env.toy import ToyStudent

    student = ToyStudent(2, 5, 0, seed=seed, profile=profile)
    bounds = tuple(float(v) for v in student.profile.return_range)
    threshold = float(student.mastered_threshold)
    teacher = baselines.make("rl-teacher-mastery", student.task_space, seed=seed, return_bounds=bounds,
                             success_threshold=threshold, max_episodes=episodes)
    returns = []
    for _ in range(episodes):
        task = teacher.sample_task()
        r = student.run_episode(task)
        teacher.update(task, r)
        returns.append(r)
    return returns, bounds, threshold


def main(argv: Sequence[str] | None = None) -> None:
    p = argparse.ArgumentParser(description=__doc__.split("\n", 1)[0])
    p.add_argument("--point-mass", type=Path, default=None)
    p.add_argument("--teacher", default="rl-teacher-mastery")
    p.add_argument("--walker", type=Path, default=None)
    p.add_argument("--walker-teacher", default="rl-teacher-mastery")
    p.add_argument("--profiles", default="noisy,reference", help="toy skill profiles to play (comma-separated)")
    p.add_argument("--toy-seeds", type=int, default=3)
    a = p.parse_args(argv)
    rows = []
    if a.point_mass is not None:
        rows += [(f"point mass {s}", failed_scaled(r, (0.0, 20.0), 4.0)) for s, r in _runs(a.point_mass, a.teacher)]
    if a.walker is not None:
        rows += [(f"walker {s}", failed_scaled(r, (-150.0, 350.0), 230.0)) for s, r in _runs(a.walker, a.walker_teacher)]
    for prof in filter(None, a.profiles.split(",")):
        for seed in range(a.toy_seeds):
            r, bounds, threshold = _toy(prof, seed)
            rows.append((f"toy {prof} seed {seed}", failed_scaled(r, bounds, threshold)))
    print("| run | failed episodes | eta | Otsu cut (scaled) | median failure (scaled) |")
    print("|---|---|---|---|---|")
    for name, f in rows:
        eta, cut = otsu_separation(f)
        print(f"| {name} | {f.size:,} | {eta:.2f} | {cut:.3f} | {np.median(f):.3f} |")


if __name__ == "__main__":
    main()
