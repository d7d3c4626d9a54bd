"""What a resume's log check costs (issue 28): :func:`check_log_offset` on a synthetic
``episodes.jsonl`` of N toy-sized lines (about 145 bytes each), the whole log up to its
offset (every line counted, the last parsed), best of 3.

Usage::

    python -m benchmarks.resume_check [--lines 100000 1000000]
"""

from __future__ import annotations

import argparse
import json
import tempfile
import time
from collections.abc import Sequence
from pathlib import Path

from teacher_student_env.run.files import check_log_offset


def main(argv: Sequence[str] | None = None) -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--lines", type=int, nargs="+", default=[100_000, 1_000_000])
    args = parser.parse_args(argv)
    line = json.dumps({"episode": 1, "step": 1, "task": [0.123456789, 0.987654321],
                       "return": 0.5, "length": 1, "duration": 1e-4, "time": 1.0,
                       "eval_only": False}) + "\n"
    print("| lines | MB | check (s) |\n|---|---|---|")
    with tempfile.TemporaryDirectory() as tmp:
        path = Path(tmp) / "episodes.jsonl"
        for n in args.lines:
            path.write_text(line * n)
            size = path.stat().st_size
            best = float("inf")
            for _ in range(3):
                t0 = time.perf_counter()
                check_log_offset(path, size, lines=n)
                best = min(best, time.perf_counter() - t0)
            print(f"| {n:,} | {size / 1e6:.0f} | {best:.3f} |")


if __name__ == "__main__":
    main()
