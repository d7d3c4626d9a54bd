"""The ``tse`` command line: a thin dispatcher over one module per subcommand.

Each name in :data:`SUBCOMMANDS` is a module ``teacher_student_env.commands.<name>`` with

* ``HELP``: a one-line description;
* ``add_arguments(parser)``: declare the subcommand's arguments on an ``argparse`` parser;
* ``run(args) -> int``: do the work, return the exit status.

Adding a subcommand (e.g. ``bench`` or ``plot``) = adding that module and its name here.
Modules import heavy dependencies inside ``run`` so that ``tse --help`` stays fast.
"""

from __future__ import annotations

import argparse
import importlib
import os
import sys
from collections.abc import Sequence

__all__ = ["SUBCOMMANDS", "build_parser", "main"]

#: Subcommand modules under ``teacher_student_env.commands`` (one registration line each).
SUBCOMMANDS: tuple[str, ...] = (
    "train",
    "train-teacher",  # baselines.rl_teacher_training (the RL teacher)
    "evaluate",
    "bench", "plot", "report",  # teacher_student_env.experiments (the benchmark suite)
    "render",
    "demo",
)


def build_parser() -> argparse.ArgumentParser:
    """The ``tse`` parser with every registered subcommand."""
    parser = argparse.ArgumentParser(
        prog="tse", description="Continuous Teacher-Student curriculum learning (teacher_student_env)."
    )
    sub = parser.add_subparsers(dest="command", metavar="COMMAND", required=True)
    for name in SUBCOMMANDS:
        module = importlib.import_module(f"teacher_student_env.commands.{name.replace('-', '_')}")
        p = sub.add_parser(name, help=module.HELP, description=module.HELP)
        module.add_arguments(p)
        p.set_defaults(_run=module.run)
    return parser


def main(argv: Sequence[str] | None = None) -> int:
    """Entry point of ``tse``; returns the exit status. Errors print one line: status 2 for
    a refused input (TypeError, ValueError, a missing file) or a run directory that another
    process holds (``RunLocked``), 1 for a failure of the system (any other OSError: a full
    disk, a read-only directory), 130 when interrupted (Ctrl-C)."""
    parser = build_parser()
    args = parser.parse_args(argv)
    try:
        return int(args._run(args) or 0)
    except BrokenPipeError:  # `tse bench --list | head`: the reader left; stop quietly
        devnull = os.open(os.devnull, os.O_WRONLY)
        os.dup2(devnull, sys.stdout.fileno())  # no second error when Python flushes stdout
        return 0
    except (TypeError, ValueError, FileNotFoundError) as exc:
        print(f"tse {args.command}: error: {exc}", file=sys.stderr)
        return 2
    except RuntimeError as exc:
        from teacher_student_env.run.lock import RunLocked  # (not at import: tse --help is fast)

        if not isinstance(exc, RunLocked):
            raise
        print(f"tse {args.command}: error: {exc}", file=sys.stderr)
        return 2
    except OSError as exc:
        print(f"tse {args.command}: error: {exc}", file=sys.stderr)
        return 1
    except KeyboardInterrupt:
        print(f"tse {args.command}: interrupted", file=sys.stderr)
        return 130


if __name__ == "__main__":  # pragma: no cover
    sys.exit(main())
