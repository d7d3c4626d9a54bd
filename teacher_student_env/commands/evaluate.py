"""``tse evaluate RUN_DIR``: the run's learning curve and a fresh evaluation of its last
checkpoint on the run's test set (or another one with ``--test-set``)."""

from __future__ import annotations

import argparse
import json
from pathlib import Path

HELP = "evaluate a run's last checkpoint on its test set and print its learning curve"


def add_arguments(p: argparse.ArgumentParser) -> None:
    p.add_argument("run_dir", type=Path, help="a directory written by tse train")
    p.add_argument("--test-set", default=None, help="uniform:N or grid:K instead of the run's")
    p.add_argument("--threshold", type=float, default=None, help="mastery threshold (default: the run's)")
    p.add_argument("--device", default=None, help="student device (default: the run's)")
    p.add_argument("--json", action="store_true", help="print the evaluation as JSON")


def run(args: argparse.Namespace) -> int:
    from teacher_student_env.evaluation import evaluate
    from teacher_student_env.run import latest_checkpoint, load_run, load_student_state
    from teacher_student_env.serialization import save_json

    from ._setup import build_student, build_test_set

    data = load_run(args.run_dir)
    config = data["config"]
    spec = (config.get("extra") or {}).get("spec")
    if spec is None:
        raise ValueError(f"{args.run_dir} was not written by tse train (no spec in config.json)")
    if args.device is not None:
        spec["device"] = args.device
    ckpt = latest_checkpoint(args.run_dir)
    if ckpt is None:
        raise ValueError(f"{args.run_dir} has no checkpoint yet")
    student = build_student(spec)
    files = sorted(ckpt.glob("student.*"))
    if not files:
        raise ValueError(f"{ckpt} holds no student file")
    envelope = load_student_state(files[0])
    if envelope.get("run_id") != config.get("run_id"):
        raise ValueError(f"{files[0]} belongs to another run")
    student.load_state_dict(envelope["state"])
    if args.test_set is not None:
        spec["test_set"] = args.test_set
        test_set = build_test_set(spec, student)
    else:
        test_set = data["test_set"] or build_test_set(spec, student)
    threshold = args.threshold if args.threshold is not None else config.get("threshold", 230.0)
    ev = evaluate(student, test_set, threshold=threshold)
    record = {"step": envelope.get("step"), "checkpoint": ckpt.name, "n_tasks": len(test_set),
              **ev.to_dict()}
    save_json(Path(args.run_dir) / f"evaluation-{ckpt.name}.json", record)
    if args.json:
        print(json.dumps(record))
        return 0
    print(f"run {args.run_dir}: {config['teacher'].get('name', config['teacher']['class'])} "
          f"teacher, {config['student']['class']} student, seed {config.get('seed')}")
    if data["evals"]:
        print(f"{'step':>10}  {'mean return':>12}  {'% mastered':>10}")
        for e in data["evals"]:
            print(f"{e['step']:>10}  {e['mean_return']:>12.2f}  {e['percent_mastered']:>10.1f}")
    print(f"checkpoint {ckpt.name} (step {envelope.get('step')}) on {len(test_set)} test tasks: "
          f"mean return {ev.mean_return:.2f}, {ev.percent_mastered:.1f}% mastered "
          f"(return > {threshold:g})")
    return 0
