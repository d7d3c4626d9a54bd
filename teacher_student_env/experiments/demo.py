"""``tse demo`` / ``make demo``: what the library does, in pictures and numbers, in a few minutes
on two cores. Everything goes into ``OUT`` (default ``demo_out/``):

1. **The tasks** (a second): ``stump_tracks_grid.png``, Stump Tracks across the task space (mean
   stump height 0, 1.5, 3 x spacing 0.5, 2.5, 6, the default walker at its spawn point), and
   ``walkers.png``, the short, default and quadrupedal walkers.
2. **A curriculum that moves** (under a minute): ALP-GMM and Random, seed 0, each teaching a
   fresh toy student on the 2-D toy space of Appendix A (10 x 10 cubes) for 20,000 episodes;
   ``toy_curriculum.png`` shows after 1,000, 4,000, 10,000 and 20,000 episodes the last 250
   tasks each teacher sampled, coloured by ALP, over the cubes unlocked so far, with
   ALP-GMM's Gaussians, and % unlocked against episodes (see
   :mod:`~teacher_student_env.experiments.toy_curriculum`).
3. **The benchmark, in miniature** (a minute or two): a slice of the toy-space study through
   the benchmark suite, ``tse bench toy_space --scale 0.2 --seeds 3 --configs
   reference,cubes-20`` (Random, RIAC, Covar-GMM, ALP-GMM, 3 seeds each, 20,000 episodes on the
   reference space and on 20 cubes per dimension), into ``OUT/toy``, then ``tse plot``'s
   tables and figures there (``toy_space.png``, ``final_boxplots.png``,
   ``final_performance.md``, ...).
   Resumable: a second run skips what is done.

``stump_steps > 0`` adds a short Stump Tracks run (ALP-GMM and Random with the SAC student on
the default walker, one seed) into ``OUT/stump_tracks``: far too few steps to master a track
(the paper's students start progressing after about a million steps), it shows the pipeline.
"""

from __future__ import annotations

import textwrap
import time
from pathlib import Path
from typing import Any

__all__ = ["CURRICULUM", "TOY_READING", "TOY_SLICE", "run_demo"]

#: The toy-space slice of part 3: (config ids, scale, seeds).
TOY_SLICE = (("reference", "cubes-20"), 0.2, 3)
#: Printed under part 3's tables: why ALP-GMM, the teacher of part 2, comes third there.
TOY_READING = (
    "Reading: ALP-GMM third (below Covar-GMM and RIAC) is the expected order on this 2-D space "
    "without irrelevant dimensions: the paper's Appendix A has Covar-GMM best and RIAC between "
    "ALP-GMM and Covar-GMM there; ALP-GMM's strength is irrelevant dimensions (with +10 and +20 "
    "of them it leads: the Appendix A reproduction, 'Toy-space Appendix A grid' in the source "
    "repository's benchmarks/RESULTS.md; run it with tse bench toy_space --seeds 3 --configs "
    "reference,irrelevant-10 --scale 0.25: 24 runs, about 2 CPU minutes; at 25,000 episodes "
    "ALP-GMM unlocks 82% with +10 irrelevant dimensions, Covar-GMM 74%, RIAC 37%, Random 16%)."
)
#: Part 2: (teachers, snapshot episode counts).
CURRICULUM = (("alp-gmm", "random"), (1000, 4000, 10000, 20000))


def _pictures(out: Path) -> list[Path]:
    try:
        from ..envs.walkers.gallery import stump_tracks_grid, walkers_image
    except ImportError as exc:  # pragma: no cover - depends on the installation
        print(f"(no walker pictures: {exc})", flush=True)
        return []
    out.mkdir(parents=True, exist_ok=True)
    files = [out / "stump_tracks_grid.png", out / "walkers.png"]
    stump_tracks_grid().save(files[0])
    walkers_image().save(files[1])
    return files


def _curriculum(out: Path) -> tuple[Path, str]:
    from .figures import _plt
    from .toy_curriculum import curriculum_figure, record_curriculum

    teachers, at = CURRICULUM
    records = [record_curriculum(t, seed=0, at=at) for t in teachers]
    lines = ["% unlocked after " + ", ".join(f"{a:,}" for a in at) + " episodes:"]
    for rec in records:
        lines.append(f"  {rec['teacher']:>8}: " + ", ".join(
            f"{s['percent_unlocked']:.0f}%" for s in rec["snapshots"]))
    plt = _plt()
    fig = curriculum_figure(records)
    path = out / "toy_curriculum.png"
    fig.savefig(path, dpi=100)
    plt.close(fig)
    return path, "\n".join(lines)


def run_demo(
    out: str | Path = "demo_out",
    *,
    workers: int | None = 2,
    toy_bench: bool = True,
    stump_steps: int = 0,
    log: Any = None,
) -> dict[str, Any]:
    """Run the demo into ``out``; returns ``{"files": [...], "toy": report, ...}``."""
    from .bench import run_experiment
    from .report import make_report
    from .spec import load_experiment

    out = Path(out)
    out.mkdir(parents=True, exist_ok=True)
    result: dict[str, Any] = {"files": []}
    t0 = time.time()
    print("== 1. the tasks: Stump Tracks across the task space, the three walkers ==", flush=True)
    pics = _pictures(out)
    result["files"] += pics
    for p in pics:
        print(f"  {p}", flush=True)
    teachers, at = CURRICULUM
    print(f"\n== 2. a curriculum that moves: {' and '.join(teachers)} on the 2-D toy space, "
          f"{at[-1]:,} episodes ==", flush=True)
    path, text = _curriculum(out)
    result["files"].append(path)
    result["curriculum"] = text
    print(text + f"\n  {path}", flush=True)
    if toy_bench:
        configs, scale, seeds = TOY_SLICE
        print(f"\n== 3. the benchmark in miniature: tse bench toy_space --scale {scale} --seeds "
              f"{seeds} --configs {','.join(configs)} ==", flush=True)
        run_experiment("toy_space", out / "toy", scale=scale, seeds=seeds, configs=configs,
                       workers=workers, log=log)
        result["toy"] = make_report(out / "toy")
        print(result["toy"]["text"], flush=True)
        print("\n" + textwrap.fill(TOY_READING, 96), flush=True)
    if stump_steps > 0:
        exp = load_experiment("stump_tracks_walkers")
        full = exp.configs[0]["budget"]["total_steps"]
        print(f"\n== Stump Tracks, default walker, SAC student, {stump_steps} steps ==", flush=True)
        run_experiment(exp, out / "stump_tracks", scale=stump_steps / full, seeds=1,
                       teachers=["alp-gmm", "random"], configs=["default"], evals=2,
                       workers=workers, log=log)
        result["stump_tracks"] = make_report(out / "stump_tracks")
        print(result["stump_tracks"]["text"], flush=True)
    print(f"\ndemo finished in {time.time() - t0:.0f} s; pictures, tables and figures in {out}/",
          flush=True)
    return result
