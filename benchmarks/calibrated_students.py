"""Calibrated students against real ones (issue 30, item 2): fit the model to some recorded
streams, then check it on held-out streams (curve error) and on the ranking of teachers it
predicts when each teacher teaches the model instead of PPO (closed loop, through the same
``tse bench`` pipeline as the real study: the point-mass experiment with the student replaced
by ``teacher_student_env.calibrated:make_calibrated_student``).

    python -m benchmarks.calibrated_students --streams benchmarks/data/point_mass_gate_ppo_streams.npz \\
        --train-seeds 0,1,2 --heldout-seeds 3,4 --closed-loop-seeds 3 --workers 2

Prints three tables (fit, held-out curve errors against two empirical predictors, predicted
against real ranking with Spearman's and Kendall's correlations) and writes the fitted
parameters as JSON (``--params-out``).
"""

from __future__ import annotations

import argparse
import dataclasses
import json
import math
import tempfile
import time
from pathlib import Path

import numpy as np
from scipy import stats

from teacher_student_env.calibrated import POINT_MASS_GATE_FIT, CalibratedParams
from teacher_student_env.experiments import Experiment, load_experiment, run_experiment
from teacher_student_env.experiments.analysis import load_results
from teacher_student_env.experiments.calibration import curve_errors, describe, fit_calibrated
from teacher_student_env.experiments.streams import load_streams

FACTORY = "teacher_student_env.calibrated:make_calibrated_student"


def _mean_curve(streams, n):
    curves = [s.eval_returns.mean(1)[:n] for s in streams if len(s.eval_steps) >= n]
    return np.mean(curves, axis=0) if curves else None


def _rmse(a, b):
    return math.sqrt(float(np.mean((np.asarray(a) - np.asarray(b)) ** 2)))


def closed_loop(params, teachers, seeds, workers, out=None):
    """Each teacher teaching the calibrated student on the point-mass experiment; returns
    {teacher: [final discounted return per seed]} and the wall time."""
    doc = json.loads(Path(load_experiment("point_mass_gate").source).read_text())
    doc["name"] = "point_mass_gate_calibrated"
    doc["defaults"]["student"] = {"factory": FACTORY, "kwargs": {"params": params.to_dict()}}
    doc.pop("cost", None)
    exp = Experiment.from_dict(doc)
    t0 = time.time()
    with tempfile.TemporaryDirectory() as tmp:
        root = Path(out) if out else Path(tmp) / "cl"
        summary = run_experiment(exp, root, teachers=teachers, seeds=seeds, workers=workers,
                                 progress_every=0, log=lambda m: None)
        if not summary.ok:
            raise SystemExit(f"closed-loop runs failed: {summary['failed']}")
        rs = load_results(root)
        finals = {t: [r.final for r in rs.select("gate", t)] for t in teachers}
    return finals, time.time() - t0


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--streams", default="benchmarks/data/point_mass_gate_ppo_streams.npz")
    ap.add_argument("--train-seeds", default="0,1,2")
    ap.add_argument("--heldout-seeds", default="3,4")
    ap.add_argument("--max-replays", type=int, default=400)
    ap.add_argument("--closed-loop-seeds", type=int, default=3)
    ap.add_argument("--closed-loop-teachers", default=None, help="default: every teacher of the streams")
    ap.add_argument("--workers", type=int, default=2)
    ap.add_argument("--params-out", default=None)
    ap.add_argument("--params", default="fit",
                    help="fit (default: fit on the training seeds), point-mass-fit (the shipped "
                         "POINT_MASS_GATE_FIT, no fit) or a JSON file of CalibratedParams")
    ap.add_argument("--return-model", choices=["linear", "pass_fail"], default=None,
                    help="replace the parameters' return model")
    ap.add_argument("--noise", type=float, default=None, help="replace the parameters' noise")
    ap.add_argument("--closed-loop-out", default=None, help="keep the closed-loop results directory")
    args = ap.parse_args()

    streams, prov = load_streams(args.streams)
    train_seeds = {int(s) for s in args.train_seeds.split(",")}
    held_seeds = {int(s) for s in args.heldout_seeds.split(",")}
    train = [s for s in streams if s.seed in train_seeds]
    held = [s for s in streams if s.seed in held_seeds]
    teachers = sorted({s.teacher for s in streams})
    print(f"{len(streams)} streams ({len(teachers)} teachers; commit {prov.get('commit')}); "
          f"fit on seeds {sorted(train_seeds)} ({len(train)} streams), held out {sorted(held_seeds)} ({len(held)})")

    if args.params == "fit":
        t0 = time.process_time()
        fit = fit_calibrated(train, max_replays=args.max_replays)
        fit_s = time.process_time() - t0
        print(f"\nfit: {fit.replays} replays in {fit_s:.0f} CPU s; loss {fit.loss:.3f} "
              f"(training returns {fit.train_error:.3f}, evaluation curves {fit.eval_error:.3f}, "
              "each an MSE over its targets' variance)")
        params = fit.params
    elif args.params == "point-mass-fit":
        params = POINT_MASS_GATE_FIT
        print("\nparameters: POINT_MASS_GATE_FIT (no fit)")
    else:
        params = CalibratedParams.from_dict(json.loads(Path(args.params).read_text()))
        print(f"\nparameters: {args.params} (no fit)")
    changes = {k: v for k, v in (("return_model", args.return_model), ("noise", args.noise)) if v is not None}
    if changes:
        params = dataclasses.replace(params, **changes)
        print(f"replaced: {changes}")
    print("| parameter | value |\n|---|---|")
    for k, v in describe(params).items():
        print(f"| {k} | {v} |")
    if args.params_out:
        Path(args.params_out).write_text(json.dumps(params.to_dict(), indent=1) + "\n")

    model_err = curve_errors(params, held)
    print("\nheld-out curve RMSE (mean evaluation return on the 100 probe gates, return units), per teacher:")
    print("| teacher | streams | model (given the stream's tasks) | teacher-blind mean curve | same teacher's training mean curve |")
    print("|---|---|---|---|---|")
    rows = []
    for t in teachers:
        hs = [(i, s) for i, s in enumerate(held) if s.teacher == t]
        if not hs:
            continue
        n = min(len(s.eval_steps) for _, s in hs)
        blind = _mean_curve(train, n)
        same = _mean_curve([s for s in train if s.teacher == t], n)
        m = np.mean([model_err[i] for i, _ in hs])
        b = np.mean([_rmse(blind, s.eval_returns.mean(1)[:n]) for _, s in hs])
        sm = np.mean([_rmse(same, s.eval_returns.mean(1)[:n]) for _, s in hs]) if same is not None else float("nan")
        rows.append((m, b, sm))
        print(f"| {t} | {len(hs)} | {m:.2f} | {b:.2f} | {sm:.2f} |")
    arr = np.array(rows)
    print(f"| all | {len(held)} | {arr[:, 0].mean():.2f} | {arr[:, 1].mean():.2f} | {np.nanmean(arr[:, 2]):.2f} |")

    cl_teachers = args.closed_loop_teachers.split(",") if args.closed_loop_teachers else teachers
    finals, wall = closed_loop(params, cl_teachers, args.closed_loop_seeds, args.workers, args.closed_loop_out)
    real = {t: np.mean([s.eval_returns[-1].mean() for s in streams if s.teacher == t]) for t in cl_teachers}
    pred = {t: float(np.mean(finals[t])) for t in cl_teachers}
    print(f"\nclosed loop: {len(cl_teachers)} teachers x {args.closed_loop_seeds} seeds teaching the fitted "
          f"model through tse bench's point-mass pipeline in {wall:.0f} s wall ({args.workers} workers)")
    print("| teacher | real final (mean over seeds, PPO) | rank | predicted final (calibrated model) | rank |")
    print("|---|---|---|---|---|")
    rr = stats.rankdata([-real[t] for t in cl_teachers])
    pr = stats.rankdata([-pred[t] for t in cl_teachers])
    for t, a, b in sorted(zip(cl_teachers, rr, pr), key=lambda x: x[1]):
        print(f"| {t} | {real[t]:.2f} | {a:g} | {pred[t]:.2f} | {b:g} |")
    rho = stats.spearmanr([real[t] for t in cl_teachers], [pred[t] for t in cl_teachers]).statistic
    tau = stats.kendalltau([real[t] for t in cl_teachers], [pred[t] for t in cl_teachers]).statistic
    print(f"\nrank correlation, predicted vs real: Spearman {rho:.2f}, Kendall {tau:.2f} ({len(cl_teachers)} teachers)")


if __name__ == "__main__":
    main()
