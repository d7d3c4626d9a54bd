"""``tse plot DIR``: the paper's tables and figures from a ``tse bench`` results directory.

Writes into DIR: learning curves (mean ± standard error, or medians with each run faint for
the toy space), box plots of the final performance, teacher snapshots and test-set maps (PNG),
the final-performance and Welch's t-test tables and, for the unfeasibility study, Table 1
(Markdown and CSV). Runs with a missing or corrupt result are left out and listed.
"""

from __future__ import annotations

import argparse

HELP = "write the tables (Markdown, CSV) and figures (PNG) of a tse bench directory"


def add_arguments(parser: argparse.ArgumentParser) -> None:
    parser.add_argument("dir", help="a results directory written by tse bench")
    parser.add_argument("--no-figures", action="store_true",
                        help="tables only (no matplotlib needed)")


def run(args: argparse.Namespace) -> int:
    from pathlib import Path

    from teacher_student_env.experiments.report import make_report

    root = Path(args.dir)
    if not (root / "experiment.json").exists() and not (root / "runs").is_dir():
        raise ValueError(f"{root} is not a tse bench results directory (no experiment.json)")
    report = make_report(root, figures=not args.no_figures)
    print(report["text"])
    return 0 if report["n_runs"] else 1
