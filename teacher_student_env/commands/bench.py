"""``tse bench EXPERIMENT``: run the paper's experiments (or yours) at a scale, resumably.

Examples (costs: CPU and wall time on the project's 2-core machine, idle)::

    tse bench --list                       # the experiments and their runs at scale 1
    tse bench toy_space --dry-run          # what a command will run and cost, before it runs
    tse bench toy_space --scale 0.2 --seeds 3 --configs reference,cubes-20 --out runs/toy
        # the demo's slice of Appendix A: 24 runs, about a CPU minute
    tse bench toy_space --teachers mine,alp-gmm,random --import my_teachers.py \\
        --configs reference --seeds 5 --out runs/mine
        # your teacher against two baselines: 15 runs of 100,000 episodes, 2-3 CPU minutes
    tse bench point_mass_gate_quick --workers 2 --out runs/pmg-quick
        # CURROT against Random on the point mass: 6 PPO runs, about 8 CPU min, 4-5 min wall
    tse bench skill_profiles --workers 2 --out runs/sp
        # every teacher on 16 simulated students: about 1,500 runs, 12-20 min wall
    tse bench skill_profiles --teachers mine --import my_teachers.py --compare reference
        # your teacher alone, the shipped reference runs beside it: 80 runs, about a CPU minute
    tse bench stump_tracks_walkers --scale 0.01 --teachers alp-gmm,random --out runs/st
        # 12 SAC runs of 200,000 steps: about 5 CPU hours
    tse bench unfeasibility --out /shared/unf --executor ray --address auto
        # the paper's full budget: thousands of CPU hours, for a cluster

The first line of every tse bench (and of --dry-run) gives the runs to do, their total
episodes or steps and the estimated CPU and wall time at --workers, from the rates the
experiment file ships and the ones tse bench measures on this machine as runs finish.

Finished runs are skipped, interrupted ones resumed, corrupt results redone, runs locked by
another ``tse bench`` on the same directory left to it. Then ``tse plot DIR``.
"""

from __future__ import annotations

import argparse

HELP = "run an experiment of the paper (toy space, Stump/Hexagon Tracks) at a scale"


def _csv(text: str) -> list[str]:
    """A comma-separated list of names; refused when it names nothing (``--teachers ,``
    would otherwise mean "every teacher of the experiment")."""
    items = [t.strip() for t in text.split(",") if t.strip()]
    if not items:
        raise argparse.ArgumentTypeError(f"expected comma-separated names; got {text!r}")
    return items


def add_arguments(parser: argparse.ArgumentParser) -> None:
    parser.formatter_class = argparse.RawDescriptionHelpFormatter
    parser.epilog = __doc__.split("::\n", 1)[1]
    parser.add_argument("experiment", nargs="?",
                        help="experiment name (tse bench --list) or the path of a JSON file")
    parser.add_argument("--list", action="store_true", help="list the known experiments and exit")
    parser.add_argument("--scale", type=float, default=1.0,
                        help="shrink steps, episodes and seeds by this factor in (0, 1] (default 1: "
                             "the paper's budget)")
    parser.add_argument("--out", help="results directory (default runs/<experiment>-s<scale>)")
    parser.add_argument("--executor", choices=("local", "ray", "inline"), default="local",
                        help="local process pool (default), Ray tasks, or inline (this process)")
    parser.add_argument("--address", default=None,
                        help="Ray cluster address (e.g. auto or ray://head:10001); default: a "
                             "local Ray")
    parser.add_argument("--workers", type=int, default=None,
                        help="parallel runs (default: the number of cores)")
    parser.add_argument("--teachers", type=_csv, default=None,
                        help="comma-separated teacher names replacing the experiment's "
                             "(any registered name, yours included)")
    parser.add_argument("--seeds", type=int, default=None,
                        help="seeds per condition (default: the experiment's, scaled)")
    parser.add_argument("--configs", type=_csv, default=None,
                        help="comma-separated config ids to run (default: all)")
    parser.add_argument("--evals", type=int, default=None,
                        help="evaluations per run (default: the experiment's schedule, scaled)")
    parser.add_argument("--student", default=None, metavar="NAME_OR_FACTORY",
                        help="the student of every config of a student experiment: sac, ppo, or "
                             "your own factory module:callable or file.py:callable (called as "
                             "callable(env_factory, seed=..., **kwargs); kwargs from the "
                             "experiment file's student entry are dropped)")
    parser.add_argument("--import", dest="imports", action="append", default=[],
                        metavar="MODULE_OR_FILE",
                        help="a module or .py file that registers your teacher or holds your "
                             "student factory (repeatable; imported here and in every worker)")
    parser.add_argument("--progress-every", type=float, default=30.0, metavar="SECONDS",
                        help="log the steps, rate and time left of the runs in flight this often "
                             "(default 30; 0: only one line per finished run)")
    parser.add_argument("--compare", metavar="RECORD", default=None,
                        help="put a reference record's runs beside yours (as '<teacher>@ref'): "
                             "'reference' (the record shipped for this experiment) or a record's "
                             "path; refused before any run when its conditions (scale, seeds, "
                             "configs) differ from this run's")
    parser.add_argument("--device", default="cpu",
                        help="the students' torch device: cpu (default) or cuda (a run may resume "
                             "on another device)")
    parser.add_argument("--dry-run", action="store_true",
                        help="print what would run (done, partial, missing) and exit")


def set_student(exp, student: str) -> None:
    """Every config of the student experiment ``exp`` gets ``student`` (a built-in name or a
    ``module:callable`` factory), without the file's student kwargs (they were the other
    student's)."""
    if exp.kind != "student":
        raise ValueError(f"--student applies to student experiments; {exp.name} is a {exp.kind} "
                         "experiment (its students are the toy's)")
    entry = {"factory": student} if ":" in student else {"name": student}
    for cfg in exp.configs:
        cfg["student"] = dict(entry)


def check_arguments(args: argparse.Namespace) -> None:
    """Every numeric argument, checked before anything is loaded, run or written (TypeError or
    ValueError naming the option and its allowed range)."""
    from teacher_student_env.checks import check_float, check_int

    check_float("--scale", args.scale, 0.0, 1.0, lo_open=True)
    if args.workers is not None:  # every executor, the inline one included
        check_int("--workers", args.workers, 1)
    if args.seeds is not None:
        check_int("--seeds", args.seeds, 1)
    if args.evals is not None:
        check_int("--evals", args.evals, 1)
    check_float("--progress-every", args.progress_every, 0.0)


def run(args: argparse.Namespace) -> int:
    from teacher_student_env.experiments import list_experiments, load_experiment, run_experiment

    if not args.list:
        check_arguments(args)
    if args.list or not args.experiment:
        for name in list_experiments():
            exp = load_experiment(name)
            n = exp.count_runs(1.0)  # builds no teacher: --list starts in under a second
            print(f"{name:24s} {exp.kind:8s} {n:5d} runs at scale 1  {exp.paper}")
        return 0 if args.list else 2
    exp = load_experiment(args.experiment)
    if args.student is not None:
        set_student(exp, args.student)
    out = args.out or f"runs/{exp.name}-s{args.scale:g}"
    record = None
    if args.compare is not None:
        from teacher_student_env.experiments.reference import check_comparable, load_record
        from teacher_student_env.experiments.runner import import_user_modules

        import_user_modules(args.imports)
        record = load_record(exp.name if args.compare == "reference" else args.compare)
        compared = exp.expand(args.scale, teachers=args.teachers, seeds=args.seeds,
                              configs=args.configs, evals=args.evals)
        check_comparable(record, compared)  # before any work: a mixed comparison is refused
    if args.dry_run:
        from teacher_student_env.experiments.bench import check_teachers, plan
        from teacher_student_env.experiments.runner import import_user_modules

        import_user_modules(args.imports)
        specs = exp.expand(args.scale, teachers=args.teachers, seeds=args.seeds,
                           configs=args.configs, evals=args.evals)
        check_teachers({s.teacher for s in specs})  # refused as the run itself would refuse it
        from teacher_student_env.experiments.cost import estimate, format_estimate

        groups = plan(specs, out)
        for status, items in groups.items():
            for s in items:
                print(f"{status:8s} {s.run_id}  budget {s.budget}")
        print(", ".join(f"{k} {len(v)}" for k, v in groups.items()) + f" (of {len(specs)}) in {out}")
        todo = groups["partial"] + groups["corrupt"] + groups["missing"]
        workers = 1 if args.executor == "inline" else args.workers
        print(format_estimate(estimate(exp, todo, workers), "to run"))
        if len(todo) < len(specs):
            print(format_estimate(estimate(exp, specs, workers), "in all"))
        return 0
    summary = run_experiment(
        exp,
        out,
        scale=args.scale,
        executor=args.executor,
        workers=args.workers,
        address=args.address,
        teachers=args.teachers,
        seeds=args.seeds,
        configs=args.configs,
        evals=args.evals,
        imports=args.imports,
        progress_every=args.progress_every,
        device=args.device,
    )
    if summary["failed"]:
        for run_id, msg in summary["failed"].items():
            print(f"failed: {run_id}: {msg}")
        return 1
    if record is not None:
        from teacher_student_env.experiments.reference import import_reference_runs

        n_ref = import_reference_runs(record, out, compared)
        print(f"{n_ref} reference runs of {record['experiment']} (commit "
              f"{record['provenance'].get('commit')}) added beside yours as '<teacher>@ref'")
    print(f"{summary['done']}/{summary['total']} runs done in {out}; tables and figures: tse plot {out}")
    return 0
