"""``tse report DIR [DIR ...] --teacher NAME``: a report card of one teacher against the others.

Example (a new teacher against the shipped reference records, a few minutes on 2 cores)::

    tse bench skill_profiles --teachers mine --import my.py --compare reference --out runs/sp
    tse bench toy_teachers --teachers mine --import my.py --compare reference --out runs/tt
    tse report runs/sp runs/tt --teacher mine --out runs/card     # runs/card/report.md

See :mod:`teacher_student_env.experiments.report_card`.
"""

from __future__ import annotations

import argparse

HELP = "write a report card (Markdown, figures) of one teacher over tse bench results directories"


def add_arguments(parser: argparse.ArgumentParser) -> None:
    parser.formatter_class = argparse.RawDescriptionHelpFormatter
    parser.epilog = __doc__.split("Example", 1)[1]
    parser.add_argument("dirs", nargs="+", help="tse bench results directories (one per testbed)")
    parser.add_argument("--teacher", required=True, help="the teacher the card is about")
    parser.add_argument("--out", default=None, help="directory of report.md (default: the first DIR)")
    parser.add_argument("--no-figures", action="store_true", help="no figures (no matplotlib needed)")


def run(args: argparse.Namespace) -> int:
    from teacher_student_env.experiments.report_card import make_report_card

    card = make_report_card(args.dirs, args.teacher, out=args.out, figures=not args.no_figures)
    print(card["text"])
    print(f"written: {card['path']}")
    return 0
