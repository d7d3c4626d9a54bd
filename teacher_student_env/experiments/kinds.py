"""What a run of each kind does: ``toy`` (ToyStudent, no RL) and ``student`` (run.train).

Both build the teacher by name through the baselines registry, so a user's registered teacher
is a condition like any other, and both return ``(payload, resumed_from)`` where the payload
is documented in :mod:`.store`. Student runs go through the run builder
(:func:`teacher_student_env.run.build_run`, see :mod:`.student_runs`), which also records
their snapshots (paper Figures 2, 7, 8).
"""

from __future__ import annotations

import json
import time
from pathlib import Path
from typing import Any

from ..serialization import atomic_write_text
from .spec import BenchRun, registry_name
from .store import RunDir

__all__ = ["TOY_PROGRESS_FILE", "run", "run_toy"]

#: Where a toy run reports its progress (episodes), relative to the run's directory.
TOY_PROGRESS_FILE = Path("progress.json")


def run(spec: BenchRun, rd: RunDir) -> tuple[dict[str, Any], int]:
    """Execute ``spec`` in ``rd`` (resuming where it can); returns (payload, resumed_from)."""
    if spec.kind == "toy":
        return run_toy(spec, rd)
    if spec.kind == "student":
        from .student_runs import run_student

        return run_student(spec, rd)
    raise ValueError(f"unknown run kind {spec.kind!r}")


def run_toy(spec: BenchRun, rd: RunDir) -> tuple[dict[str, Any], int]:
    """A teacher on the toy space of Appendix A through :func:`.toy_runs.run_one`.

    One episode is one task for a fresh :class:`teacher_student_env.toy.ToyStudent`; the
    curve records ``percent_unlocked`` and ``percent_mastered`` every ``eval_every`` episodes
    (and at 0); ``y`` is the experiment's metric. Toy runs are not checkpointed: an
    interrupted toy run is redone from the start (the longest, 1M episodes, takes minutes).
    ``config["loop"]`` picks run_one's loop (``"episode"``, the faithful one, by default).
    The teacher gets the toy's knowledge under the run's ``teacher_kwargs``
    (:func:`.toy_runs.toy_knowledge`).
    """
    from . import toy_runs

    cfg = spec.config["toy"]
    config = toy_runs.ToyConfig(
        n_dims=int(cfg["n_dims"]),
        cubes_per_dim=int(cfg["cubes_per_dim"]),
        irrelevant_dims=int(cfg.get("irrelevant_dims", 0)),
        episodes=int(spec.budget["episodes"]),
        profile=cfg.get("profile", "reference"),
    )
    rd.record_attempt(resumed_from=0)
    name = registry_name(spec.teacher)
    total = config.episodes
    t0 = time.perf_counter()

    def report(rec: dict[str, Any]) -> None:  # read by the bench driver (bench.InFlight)
        ep = int(rec["episode"])
        rate = ep / max(time.perf_counter() - t0, 1e-9)
        atomic_write_text(rd.path / TOY_PROGRESS_FILE, json.dumps({
            "steps": ep, "total_steps": total, "episodes": ep, "steps_per_s": rate,
            "eta_s": (total - ep) / rate if rate > 0 else None, "unit": "episodes",
            "phase": "done" if ep >= total else "training", "updated": time.time()}))

    records = toy_runs.run_one(
        name,
        spec.seed,
        config,
        record_every=int(spec.budget["eval_every"]),
        loop=spec.config.get("loop", "episode"),
        teacher_kwargs=dict(spec.teacher_kwargs),
        on_record=report,
    )
    metric = spec.metric if spec.metric in records[-1] else "percent_unlocked"
    curves = {k: [float(r[k]) for r in records] for k in ("percent_unlocked", "percent_mastered")}
    payload = {
        "x_name": "episodes",
        "x": [int(r["episode"]) for r in records],
        "y": curves[metric],
        "final": curves[metric][-1],
        "metric": metric,
        "curves": curves,
        "episodes": int(records[-1]["episode"]),
        "env_steps": int(records[-1]["episode"]),
        "snapshots": [],
        "busy_s": float(records[-1]["total_seconds"]),
        "teacher_s": float(records[-1]["teacher_seconds"]),
        "mastered_cubes": [int(k) for k in records[-1]["mastered_cubes"]],
    }
    return payload, 0
