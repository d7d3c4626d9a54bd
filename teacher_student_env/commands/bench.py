"""``tse bench EXPERIMENT``: run the paper's experiments (or yours) at a scale, resumably.

Examples::

    tse bench toy_space --scale 0.1 --out runs/toy            # a miniature of Appendix A
    tse bench stump_tracks_walkers --scale 0.01 --out runs/st --teachers alp-gmm,random
    tse bench unfeasibility --out /shared/unf --executor ray --address auto   # full budget
    tse bench toy_space --teachers mine,random --import my_teachers.py --out runs/mine
    tse bench --list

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
    parser.epilog = __doc__.split("Examples::", 1)[1]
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
    parser.add_argument("--import", dest="imports", action="append", default=[],
                        metavar="MODULE_OR_FILE",
                        help="a module or .py file that registers your teacher (repeatable; "
                             "imported here and in every worker)")
    parser.add_argument("--progress-every", type=float, default=30.0, metavar="SECONDS",
                        help="log the steps, rate and time left of the runs in flight this often "
                             "(default 30; 0: only one line per finished run)")
    parser.add_argument("--device", default="cpu",
                        help="the students' torch device: cpu (default) or cuda (a run may resume "
                             "on another device)")
    parser.add_argument("--dry-run", action="store_true",
                        help="print what would run (done, partial, missing) and exit")


def run(args: argparse.Namespace) -> int:
    from teacher_student_env.experiments import list_experiments, load_experiment, run_experiment

    if args.list or not args.experiment:
        for name in list_experiments():
            exp = load_experiment(name)
            n = len(exp.expand(1.0))
            print(f"{name:24s} {exp.kind:8s} {n:5d} runs at scale 1  {exp.paper}")
        return 0 if args.list else 2
    exp = load_experiment(args.experiment)
    out = args.out or f"runs/{exp.name}-s{args.scale:g}"
    if args.dry_run:
        from teacher_student_env.experiments.bench import plan
        from teacher_student_env.experiments.runner import import_user_modules

        import_user_modules(args.imports)
        specs = exp.expand(args.scale, teachers=args.teachers, seeds=args.seeds,
                           configs=args.configs, evals=args.evals)
        groups = plan(specs, out)
        for status, items in groups.items():
            for s in items:
                print(f"{status:8s} {s.run_id}  budget {s.budget}")
        print(", ".join(f"{k} {len(v)}" for k, v in groups.items()) + f" (of {len(specs)}) in {out}")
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
    print(f"{summary['done']}/{summary['total']} runs done in {out}; tables and figures: tse plot {out}")
    return 0
