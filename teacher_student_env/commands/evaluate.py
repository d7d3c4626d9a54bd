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
    p.add_argument("--import", dest="imports", action="append", default=[],
                   metavar="MODULE_OR_FILE",
                   help="a module or .py file the run needs (your teacher's registration, your "
                        "student factory's module; repeatable), as given to tse train")


def run(args: argparse.Namespace) -> int:
    from teacher_student_env.evaluation import evaluate
    from teacher_student_env.run import build_run, load_run, parse_test_set
    from teacher_student_env.run.user_modules import import_user_modules
    from teacher_student_env.serialization import check_writable, save_json

    import_user_modules(args.imports)
    loaded = load_run(args.run_dir)
    check_writable(Path(args.run_dir))  # before a long evaluation, not after it
    spec = loaded.spec
    if spec.env is None:  # Run.from_objects: nothing in the run directory can rebuild it
        raise ValueError(
            f"{args.run_dir} was trained on Python objects of your own (Run.from_objects), "
            "which tse cannot rebuild. Either evaluate it in Python, with "
            "load_run(run_dir, teacher=..., student=...), or train it with tse train --student "
            "module:factory (plus --teacher NAME --import FILE for your teacher), so that "
            "tse evaluate RUN_DIR --import FILE can rebuild it")
    if args.device is not None:
        spec = spec.replace(device=args.device)
        loaded = load_run(args.run_dir, **_built(spec))
    if loaded.checkpoint is None:
        raise ValueError(f"{args.run_dir} has no checkpoint yet")
    student = loaded.student
    if args.test_set is not None:
        test_set = build_run(spec.replace(test_set=parse_test_set(args.test_set, spec.env))).test_set
        if test_set is None:
            raise ValueError("--test-set none leaves nothing to evaluate")
    else:
        test_set = loaded.test_set
        if test_set is None:
            raise ValueError(f"{args.run_dir} has no test set: give --test-set")
    threshold = args.threshold if args.threshold is not None else loaded.config["threshold"]
    ev = evaluate(student, test_set, threshold=threshold)
    ckpt = loaded.checkpoint  # the one loaded (a newer one if training pruned the first)
    step = int(ckpt.name.split("-")[-1])
    record = {"step": step, "checkpoint": ckpt.name, "n_tasks": len(test_set), **ev.to_dict()}
    save_json(Path(args.run_dir) / f"evaluation-{ckpt.name}.json", record)
    if args.json:
        print(json.dumps(record))
        return 0
    config = loaded.config
    print(f"run {args.run_dir}: {spec.teacher} teacher, {config['student']['class']} student, "
          f"seed {spec.seed}")
    if loaded.evals:
        print(f"{'step':>10}  {'mean return':>12}  {'% mastered':>10}")
        for e in loaded.evals:
            print(f"{e['step']:>10}  {e['mean_return']:>12.2f}  {e['percent_mastered']:>10.1f}")
    print(f"checkpoint {ckpt.name} (step {step}) on {len(test_set)} test tasks: "
          f"mean return {ev.mean_return:.2f}, {ev.percent_mastered:.1f}% mastered "
          f"(return > {threshold:g})")
    return 0


def _built(spec) -> dict:
    from teacher_student_env.run import build_run

    run = build_run(spec)
    return {"teacher": run.teacher, "student": run.student}
