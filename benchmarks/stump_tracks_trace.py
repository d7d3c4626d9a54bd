"""What a teacher proposed over time in a Stump Tracks study (issue 30, item 4).

For each seed of one teacher in a ``tse bench stump_tracks_ppo`` results directory, reads the
run's training episodes (``train/episodes.jsonl``) and prints, per quarter of the run's
episodes, the median stump height and spacing of the proposed tasks (metres, the task
space's two dimensions), the median training return and how many training returns reached the
success threshold (above 230, undiscounted, as the test set counts a track mastered), then the final % of the test tracks mastered:

    python -m benchmarks.stump_tracks_trace study/st-floor --teacher rl-teacher-mastery-floor-0.5
"""

from __future__ import annotations

import argparse
import json
from pathlib import Path

import numpy as np

from teacher_student_env.run import read_jsonl

#: The walkers' success threshold (undiscounted episodic return), as the study's test set uses.
SUCCESS_RETURN = 230.0


def quarters(episodes: list[dict], parts: int = 4) -> list[dict[str, float]]:
    """Per consecutive part of the episodes (in order): median height, median spacing, median
    return and the count of returns above :data:`SUCCESS_RETURN`. Evaluation-only episodes are
    left out (they train nothing)."""
    rows = [e for e in episodes if not e.get("eval_only", False)]
    if not rows:
        raise ValueError("no training episodes")
    tasks = np.asarray([e["task"] for e in rows], dtype=np.float64)
    returns = np.asarray([e["return"] for e in rows], dtype=np.float64)
    out = []
    for idx in np.array_split(np.arange(len(rows)), parts):
        out.append({"height": float(np.median(tasks[idx, 0])), "spacing": float(np.median(tasks[idx, 1])),
                    "return": float(np.median(returns[idx])),
                    "successes": int((returns[idx] > SUCCESS_RETURN).sum())})
    return out


def main(argv: list[str] | None = None) -> None:
    p = argparse.ArgumentParser(description=__doc__.split("\n", 1)[0])
    p.add_argument("results", type=Path, help="a tse bench results directory")
    p.add_argument("--teacher", required=True)
    p.add_argument("--config", default="default")
    a = p.parse_args(argv)
    root = a.results / "runs" / a.config / a.teacher
    seeds = sorted(root.glob("seed_*"), key=lambda d: int(d.name.split("_")[1]))
    if not seeds:
        raise SystemExit(f"no runs of {a.teacher!r} under {root}")
    print(f"{a.teacher}: per quarter, median height / spacing (m), median return, returns > 230")
    for d in seeds:
        qs = quarters(read_jsonl(d / "train" / "episodes.jsonl"))
        final = json.loads((d / "result.json").read_text())["payload"]["final"] \
            if (d / "result.json").exists() else float("nan")
        cells = " | ".join(f"{q['height']:.1f}/{q['spacing']:.1f} {q['return']:.0f} ({q['successes']})" for q in qs)
        print(f"{d.name}: {cells} | final {final:.0f} %")


if __name__ == "__main__":
    main()
