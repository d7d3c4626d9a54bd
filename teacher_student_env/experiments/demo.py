"""``make demo``: a miniature of the paper's main study in a few minutes on two cores.

1. A slice of the toy-space grid (Appendix A): the reference space and 20 cubes per
   dimension, the paper's four toy-space teachers, 3 seeds, 20,000 episodes each
   (``tse bench toy_space --scale 0.2 --seeds 3 --configs reference,cubes-20``).
2. A short Stump Tracks run: ALP-GMM and Random with the paper's SAC student on the default
   walker, one seed, a few thousand environment steps (far too few to master a track: the
   paper's students start progressing after about a million steps; this shows the pipeline,
   snapshots and test map included).

Both go through :func:`~teacher_student_env.experiments.run_experiment` into
``OUT/toy`` and ``OUT/stump_tracks`` (resumable: a second ``make demo`` skips what is done),
then :func:`~teacher_student_env.experiments.report.make_report` prints the tables and writes
the figures there.
"""

from __future__ import annotations

import time
from pathlib import Path
from typing import Any

__all__ = ["TOY_SLICE", "run_demo"]

#: The toy-space slice of the demo: (config ids, scale, seeds).
TOY_SLICE = (("reference", "cubes-20"), 0.2, 3)


def run_demo(
    out: str | Path = "demo_out",
    *,
    workers: int | None = 2,
    stump_steps: int = 3000,
    stump: bool = True,
    log: Any = None,
) -> dict[str, Any]:
    """Run the demo into ``out``; returns ``{"toy": report, "stump_tracks": report}``."""
    from .bench import run_experiment
    from .report import make_report
    from .spec import load_experiment

    out = Path(out)
    reports: dict[str, Any] = {}
    t0 = time.time()
    configs, scale, seeds = TOY_SLICE
    print(f"== toy space (Appendix A): {', '.join(configs)}; scale {scale}, {seeds} seeds ==",
          flush=True)
    run_experiment("toy_space", out / "toy", scale=scale, seeds=seeds, configs=configs,
                   workers=workers, log=log)
    reports["toy"] = make_report(out / "toy")
    print(reports["toy"]["text"], flush=True)
    if stump:
        exp = load_experiment("stump_tracks_walkers")
        full = exp.configs[0]["budget"]["total_steps"]
        print(f"\n== Stump Tracks, default walker, SAC student, {stump_steps} steps ==", flush=True)
        run_experiment(exp, out / "stump_tracks", scale=stump_steps / full, seeds=1,
                       teachers=["alp-gmm", "random"], configs=["default"], evals=2,
                       workers=workers, log=log)
        reports["stump_tracks"] = make_report(out / "stump_tracks")
        print(reports["stump_tracks"]["text"], flush=True)
    print(f"\ndemo finished in {time.time() - t0:.0f} s; figures and tables in {out}/", flush=True)
    return reports
