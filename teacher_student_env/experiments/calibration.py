"""Fitting calibrated students (:mod:`teacher_student_env.calibrated`) to recorded streams.

:func:`fit_calibrated` replays the real task streams through the noise-free model (the tasks
each real student was given, in order) and fits the model's parameters by matching two curves
at once: every training episode's return (predicted before the episode's update) and the mean
evaluation return on the probe tasks at each evaluation. Both errors are divided by the
variance of their targets, so neither dominates by its units. The return noise is then the
RMS of the training residuals, and the episode length the streams' mean.

:func:`curve_errors` scores a fit on held-out streams: the RMS error of the predicted mean
evaluation curve against the real one, per stream.
"""

from __future__ import annotations

import dataclasses
import math
from collections.abc import Sequence
from dataclasses import dataclass
from typing import Any

import numpy as np

from ..calibrated import CalibratedParams, replay_streams
from .streams import LearningStream

__all__ = ["FitResult", "curve_errors", "fit_calibrated", "predicted_curves"]

#: the fitted parameters, their bounds (lower, upper) and the starting point
_FREE = ("learning_rate", "floor", "transfer_width", "forgetting", "return_low", "return_high", "offset")


@dataclass(frozen=True)
class FitResult:
    """The fitted parameters, the final loss (dimensionless: the two normalised MSEs summed),
    the two normalised errors, and the number of model replays the fit took."""

    params: CalibratedParams
    loss: float
    train_error: float
    eval_error: float
    replays: int


def _streams_inputs(streams: Sequence[LearningStream]):
    tasks = [s.tasks.astype(np.float64) for s in streams]
    learn = [~s.eval_only for s in streams]
    probes = [s.probe_tasks.astype(np.float64) for s in streams]
    eval_eps = [np.searchsorted(s.steps, s.eval_steps, side="right") for s in streams]
    return tasks, learn, probes, eval_eps


def _space(streams: Sequence[LearningStream]):
    from gymnasium import spaces

    first = streams[0]
    for s in streams[1:]:
        if (s.task_low, s.task_high, s.return_unit) != (first.task_low, first.task_high, first.return_unit):
            raise ValueError(f"streams {first.run_id} and {s.run_id} differ in task space or return unit")
    return spaces.Box(np.array(first.task_low), np.array(first.task_high), dtype=np.float64)


def predicted_curves(params: CalibratedParams, streams: Sequence[LearningStream], *,
                     max_anchors: int = 144) -> tuple[list[np.ndarray], list[np.ndarray]]:
    """Per stream, the model's expected training returns ((n_episodes,)) and mean evaluation
    returns at the stream's evaluations ((n_evals,)), on the stream's own tasks."""
    tasks, learn, probes, eval_eps = _streams_inputs(streams)
    return replay_streams(params, _space(streams), tasks, learn, probes, eval_eps, max_anchors=max_anchors)


def curve_errors(params: CalibratedParams, streams: Sequence[LearningStream], *,
                 max_anchors: int = 144) -> np.ndarray:
    """``(n_streams,)`` RMS error of the predicted mean evaluation curve (return units)."""
    _, pred = predicted_curves(params, streams, max_anchors=max_anchors)
    return np.array([math.sqrt(float(np.mean((p - s.eval_returns.mean(1)) ** 2)))
                     for p, s in zip(pred, streams)])


def fit_calibrated(streams: Sequence[LearningStream], *, max_replays: int = 400, max_anchors: int = 144,
                   seed: int = 0) -> FitResult:
    """Fit the model's parameters to ``streams`` (all of one testbed: same task space and return
    unit). Bounded Powell search over learning rate, floor, transfer width, forgetting, the two
    return levels, the offset and per-dimension easiness and curvature; at most
    ``max_replays`` replays of the streams (each about ``n_episodes x n_streams x M`` work)."""
    from scipy.optimize import minimize

    if not streams:
        raise ValueError("fit_calibrated needs at least one stream")
    space = _space(streams)
    d = int(space.shape[0])
    tasks, learn, probes, eval_eps = _streams_inputs(streams)
    train_y = [s.returns.astype(np.float64) for s in streams]
    eval_y = [s.eval_returns.mean(1).astype(np.float64) for s in streams]
    all_train = np.concatenate(train_y)
    all_eval = np.concatenate(eval_y)
    var_train = float(np.var(all_train)) or 1.0
    var_eval = float(np.var(all_eval)) or 1.0
    lo_r, hi_r = float(np.quantile(all_train, 0.01)), float(np.quantile(all_train, 0.99))
    span = max(hi_r - lo_r, 1e-6)
    bounds = [(1e-4, 0.5), (0.0, 1.0), (0.02, 1.0), (0.0, 0.01), (lo_r - span, hi_r), (lo_r, hi_r + span),
              (-10.0, 10.0)] + [(-20.0, 20.0)] * (2 * d)
    x0 = np.array([0.02, 0.05, 0.1, 0.0, lo_r, hi_r, -2.0] + [0.0] * (2 * d))
    length = max(1, round(float(np.mean(np.concatenate([s.lengths for s in streams])))))
    base = CalibratedParams(episode_length=length, return_unit=streams[0].return_unit)
    replays = 0

    def params_of(x: np.ndarray) -> CalibratedParams:
        free = dict(zip(_FREE, (float(v) for v in x[:7])))
        return dataclasses.replace(base, **free, easiness=tuple(x[7:7 + d]), curvature=tuple(x[7 + d:]))

    def errors(x: np.ndarray) -> tuple[float, float]:
        nonlocal replays
        replays += 1
        tp, ep = replay_streams(params_of(x), space, tasks, learn, probes, eval_eps, max_anchors=max_anchors)
        et = float(np.mean(np.concatenate([(p - y) ** 2 for p, y in zip(tp, train_y)]))) / var_train
        ee = float(np.mean(np.concatenate([(p - y) ** 2 for p, y in zip(ep, eval_y)]))) / var_eval
        return et, ee

    def loss(x: np.ndarray) -> float:
        x = np.clip(x, [b[0] for b in bounds], [b[1] for b in bounds])
        et, ee = errors(x)
        return et + ee

    res = minimize(loss, x0, method="Powell", bounds=bounds,
                   options={"maxfev": max_replays, "xtol": 1e-3, "ftol": 1e-4})
    x = np.clip(res.x, [b[0] for b in bounds], [b[1] for b in bounds])
    et, ee = errors(x)
    noise = math.sqrt(et * var_train)  # the RMS of the training residuals (et is their MSE / variance)
    return FitResult(dataclasses.replace(params_of(x), noise=noise), et + ee, et, ee, replays)


def describe(params: CalibratedParams) -> dict[str, Any]:
    """The fitted parameters as plain data, rounded for a table."""
    return {k: (round(v, 5) if isinstance(v, float) else v) for k, v in params.to_dict().items()}
