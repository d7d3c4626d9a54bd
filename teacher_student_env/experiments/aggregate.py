"""Aggregate statistics that reviewers expect (Agarwal et al. 2021; Rutherford et al. 2024), on numpy/scipy.

Scores are arranged as a matrix ``(n_runs, n_tasks)``: ``scores[i, j]`` is run (seed) ``i``'s score on
task ``j``, where a "task" is whatever the study aggregates over (a skill profile, a test task, a
config). Every function here is deterministic given its ``seed``; none touches the global
``np.random``.

* :func:`iqm`: interquartile mean over all runs and tasks (the 25% trimmed mean, as
  ``scipy.stats.trim_mean(scores, 0.25, axis=None)``).
* :func:`aggregate_mean`, :func:`aggregate_median`: mean / median of the per-task mean scores.
* :func:`probability_of_improvement`: P(X > Y), per task the Mann-Whitney U statistic over
  ``n_x * n_y`` (ties count one half), averaged over tasks.
* :func:`performance_profile`: for each threshold tau, the fraction of runs scoring above tau,
  averaged over tasks (the "score distribution" of the rliable paper).
* :func:`stratified_bootstrap_ci`: percentile confidence interval of any of the statistics above,
  resampling runs with replacement independently within each task (the stratified bootstrap);
  for two-sample statistics, each sample is resampled independently.
* :func:`cvar`: the mean score over the worst ``alpha`` fraction of tasks, with SFL's two-seed
  protocol: one evaluation (``select_scores``) picks the worst tasks, an independent evaluation
  (``eval_scores``) scores them, so the selection's own noise does not bias the estimate low.
* :func:`ratio_to_reference`: per task, the mean score of a teacher over that of a reference
  teacher (Random, or Oracle where it exists).

Welch's t-test stays in :mod:`.analysis` (:func:`~.analysis.welch_p`).
"""

from __future__ import annotations

from collections.abc import Callable, Sequence

import numpy as np

__all__ = [
    "aggregate_mean",
    "aggregate_median",
    "cvar",
    "iqm",
    "performance_profile",
    "probability_of_improvement",
    "ratio_to_reference",
    "stratified_bootstrap_ci",
]

#: bootstrap replicates drawn per vectorised chunk (bounds memory to chunk * n_runs * n_tasks)
_CHUNK = 2_000


def _score_matrix(scores, name: str = "scores") -> np.ndarray:
    """``scores`` as a float64 ``(n_runs, n_tasks)`` matrix (a 1-D input is one task), checked."""
    if isinstance(scores, (str, bytes)):
        raise TypeError(f"{name} must be an array of numbers, got {type(scores).__name__}")
    a = np.asarray(scores)
    if a.dtype == bool or a.dtype.kind not in "iuf":
        raise TypeError(f"{name} must hold real numbers, got dtype {a.dtype}")
    a = a.astype(np.float64)
    if a.ndim == 1:
        a = a[:, None]
    if a.ndim != 2 or a.shape[0] < 1 or a.shape[1] < 1:
        raise ValueError(f"{name} must have shape (n_runs, n_tasks) with both >= 1, got {a.shape}")
    if not np.all(np.isfinite(a)):
        raise ValueError(f"{name} must be finite (no NaN or inf)")
    return a


def _trimmed_mean_last(a: np.ndarray, proportion: float) -> np.ndarray:
    """Trimmed mean over the last axis, cutting ``int(proportion * n)`` values at each end
    (scipy's ``trim_mean`` rule)."""
    n = a.shape[-1]
    cut = int(proportion * n)
    s = np.sort(a, axis=-1)
    return s[..., cut : n - cut].mean(axis=-1)


def _iqm_batched(scores: np.ndarray) -> np.ndarray:
    """IQM of ``(..., n_runs, n_tasks)``, reduced over the last two axes."""
    flat = scores.reshape(scores.shape[:-2] + (-1,))
    return _trimmed_mean_last(flat, 0.25)


def _mean_batched(scores: np.ndarray) -> np.ndarray:
    return scores.mean(axis=-2).mean(axis=-1)


def _median_batched(scores: np.ndarray) -> np.ndarray:
    return np.median(scores.mean(axis=-2), axis=-1)


def iqm(scores) -> float:
    """Interquartile mean of all scores: the mean of the middle 50% (25% cut from each end, as
    ``scipy.stats.trim_mean(scores, 0.25, axis=None)``). ``scores``: ``(n_runs, n_tasks)``."""
    return float(_iqm_batched(_score_matrix(scores)))


def aggregate_mean(scores) -> float:
    """Mean over tasks of the per-task mean score. ``scores``: ``(n_runs, n_tasks)``."""
    return float(_mean_batched(_score_matrix(scores)))


def aggregate_median(scores) -> float:
    """Median over tasks of the per-task mean score. ``scores``: ``(n_runs, n_tasks)``."""
    return float(_median_batched(_score_matrix(scores)))


def _poi_batched(x: np.ndarray, y: np.ndarray) -> np.ndarray:
    """P(X > Y) for ``x`` ``(..., n_x, n_tasks)`` and ``y`` ``(..., n_y, n_tasks)``."""
    gt = (x[..., :, None, :] > y[..., None, :, :]).mean(axis=(-3, -2))
    eq = (x[..., :, None, :] == y[..., None, :, :]).mean(axis=(-3, -2))
    return (gt + 0.5 * eq).mean(axis=-1)


def probability_of_improvement(scores_x, scores_y) -> float:
    """Probability that a run of X scores above a run of Y on a task, averaged over tasks.

    Per task, the Mann-Whitney U statistic of X against Y divided by ``n_x * n_y`` (a tie counts
    one half), so 0.5 means no difference and 1.0 that every run of X beats every run of Y.
    ``scores_x``: ``(n_x, n_tasks)``, ``scores_y``: ``(n_y, n_tasks)``, the same tasks in the same
    order.
    """
    x, y = _score_matrix(scores_x, "scores_x"), _score_matrix(scores_y, "scores_y")
    if x.shape[1] != y.shape[1]:
        raise ValueError(
            f"scores_x and scores_y must have the same number of tasks, got {x.shape[1]} and {y.shape[1]}"
        )
    return float(_poi_batched(x, y))


def _profile_batched(scores: np.ndarray, taus: np.ndarray) -> np.ndarray:
    above = scores[..., None] > taus  # (..., n_runs, n_tasks, n_taus)
    return above.mean(axis=-3).mean(axis=-2)


def performance_profile(scores, taus: Sequence[float]) -> np.ndarray:
    """Fraction of runs scoring strictly above each threshold, averaged over tasks.

    ``scores``: ``(n_runs, n_tasks)``; ``taus``: 1-D thresholds in the scores' unit. Returns an array
    of shape ``(len(taus),)`` with values in [0, 1], non-increasing in tau.
    """
    s = _score_matrix(scores)
    t = np.asarray(taus, dtype=np.float64)
    if t.ndim != 1 or t.size == 0 or not np.all(np.isfinite(t)):
        raise ValueError(f"taus must be a non-empty 1-D array of finite numbers, got shape {t.shape}")
    return _profile_batched(s, t)


_BATCHED: dict[Callable, Callable] = {
    iqm: _iqm_batched,
    aggregate_mean: _mean_batched,
    aggregate_median: _median_batched,
    probability_of_improvement: _poi_batched,
}


def _resample(scores: np.ndarray, reps: int, rng: np.random.Generator) -> np.ndarray:
    """``reps`` stratified resamples of ``(n_runs, n_tasks)``: runs drawn with replacement,
    independently per task. Shape ``(reps, n_runs, n_tasks)``."""
    n_runs, n_tasks = scores.shape
    idx = rng.integers(0, n_runs, size=(reps, n_runs, n_tasks))
    return scores[idx, np.arange(n_tasks)]


def stratified_bootstrap_ci(
    statistic: Callable,
    *samples,
    reps: int = 50_000,
    confidence: float = 0.95,
    seed: int = 0,
    taus: Sequence[float] | None = None,
) -> tuple[np.ndarray | float, np.ndarray | float, np.ndarray | float]:
    """Point estimate and percentile confidence interval of ``statistic`` over score matrices.

    ``statistic`` is :func:`iqm`, :func:`aggregate_mean`, :func:`aggregate_median`,
    :func:`probability_of_improvement` (two samples) or :func:`performance_profile` (pass
    ``taus``). Each sample ``(n_runs, n_tasks)`` is resampled independently, runs with replacement
    within each task. ``reps`` (default 50,000, as rliable) replicates; ``confidence`` in (0, 1).
    Returns ``(estimate, low, high)``: floats, or arrays of shape ``(len(taus),)`` for a profile.
    """
    from ..checks import check_float, check_int, check_seed

    reps = check_int("reps", reps, 1)
    confidence = check_float("confidence", confidence, 0.0, 1.0, lo_open=True, hi_open=True)
    seed = check_seed(seed, allow_none=False)
    known = (*_BATCHED, performance_profile)
    if statistic not in known:
        raise ValueError(
            "statistic must be one of iqm, aggregate_mean, aggregate_median, "
            f"probability_of_improvement, performance_profile; got {statistic!r}"
        )
    n_samples = 2 if statistic is probability_of_improvement else 1
    if len(samples) != n_samples:
        raise ValueError(f"{statistic.__name__} takes {n_samples} score matrices, got {len(samples)}")
    if (taus is None) == (statistic is performance_profile):
        raise ValueError("taus= is needed by performance_profile and taken by no other statistic")
    if statistic is performance_profile:
        t = np.asarray(taus, dtype=np.float64)
        estimate = performance_profile(samples[0], t)

        def batched(s):
            return _profile_batched(s, t)
    else:
        estimate = statistic(*samples)
        batched = _BATCHED[statistic]
    mats = [_score_matrix(s, f"samples[{k}]") for k, s in enumerate(samples)]
    rng = np.random.default_rng(seed)
    values = []
    done = 0
    while done < reps:
        n = min(_CHUNK, reps - done)
        values.append(batched(*[_resample(m, n, rng) for m in mats]))
        done += n
    dist = np.concatenate(values, axis=0)
    tail = 100.0 * (1.0 - confidence) / 2.0
    low, high = np.percentile(dist, [tail, 100.0 - tail], axis=0)
    if np.ndim(estimate) == 0:
        return float(estimate), float(low), float(high)
    return np.asarray(estimate), low, high


def cvar(select_scores, eval_scores, alpha: float = 0.1) -> float:
    """Mean score over the worst ``alpha`` fraction of tasks (CVaR), with SFL's two-seed protocol.

    ``select_scores`` and ``eval_scores``: 1-D, one score per task (the same tasks in the same order),
    from two independent evaluations (different evaluation seeds) of the same agent. The
    ``ceil(alpha * n_tasks)`` tasks with the lowest ``select_scores`` are chosen (ties broken by task
    index), and the mean of ``eval_scores`` over them is returned. Passing the same array twice gives
    the plain (optimistically low) single-seed CVaR. ``alpha`` in (0, 1].
    """
    from ..checks import check_float

    alpha = check_float("alpha", alpha, 0.0, 1.0, lo_open=True)
    sel = _score_matrix(select_scores, "select_scores")
    ev = _score_matrix(eval_scores, "eval_scores")
    if sel.shape[1] != 1 or ev.shape[1] != 1:
        raise ValueError("select_scores and eval_scores must be 1-D: one score per task")
    sel, ev = sel[:, 0], ev[:, 0]
    if sel.shape != ev.shape:
        raise ValueError(
            f"select_scores and eval_scores must score the same tasks, got {sel.size} and {ev.size}"
        )
    k = max(1, int(np.ceil(alpha * sel.size - 1e-12)))
    worst = np.argsort(sel, kind="stable")[:k]
    return float(ev[worst].mean())


def ratio_to_reference(scores, reference_scores) -> np.ndarray:
    """Per task, the mean score of a teacher over the reference teacher's mean score.

    ``scores`` ``(n_runs, n_tasks)``, ``reference_scores`` ``(n_ref_runs, n_tasks)``, the same tasks.
    Returns ``(n_tasks,)``; a task where the reference's mean is 0 gives ``inf`` if the teacher's
    mean is positive and ``nan`` if it is 0 too (said, not hidden).
    """
    s = _score_matrix(scores, "scores")
    r = _score_matrix(reference_scores, "reference_scores")
    if s.shape[1] != r.shape[1]:
        raise ValueError(
            f"scores and reference_scores must have the same number of tasks, got {s.shape[1]} and {r.shape[1]}"
        )
    num, den = s.mean(axis=0), r.mean(axis=0)
    with np.errstate(divide="ignore", invalid="ignore"):
        return num / den
