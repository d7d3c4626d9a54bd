"""Small experiments and synthetic results shared by the benchmark-suite tests."""

from __future__ import annotations

from pathlib import Path
from typing import Any

import numpy as np

from teacher_student_env.experiments import BenchRun, Experiment, RunDir


def tiny_toy_experiment(episodes: int = 2000, teachers=("random", "oracle"), seeds: int = 2) -> Experiment:
    """A toy-space experiment of two small configs (each run well under a second)."""
    return Experiment.from_dict(
        {
            "name": "tiny_toy",
            "kind": "toy",
            "teachers": list(teachers),
            "seeds": seeds,
            "defaults": {
                "toy": {"n_dims": 2, "irrelevant_dims": 0, "cubes_per_dim": 10},
                "budget": {"episodes": episodes, "eval_every": episodes // 4},
            },
            "configs": [{"id": "ref"}, {"id": "cubes-5", "toy": {"cubes_per_dim": 5}}],
        }
    )


def toy_student_experiment(total_steps: int = 20000, checkpoint_every: int = 1000,
                           teachers=("random",), seeds: int = 1,
                           snapshots=(500, 2000)) -> Experiment:
    """A student-kind experiment whose student is a ToyStudent (run.train, one step per
    episode): the whole student path (checkpoints, resume, snapshots, test map) in seconds."""
    return Experiment.from_dict(
        {
            "name": "toy_student",
            "kind": "student",
            "teachers": list(teachers),
            "seeds": seeds,
            "defaults": {
                "env": {"id": "none"},
                "student": {"name": "toy", "kwargs": {"n_dims": 2, "cubes_per_dim": 10}},
                "test_set": {"bounds": [[0, 1], [0, 1]], "n_tasks": 50, "seed": 0},
                "mastery_threshold": 0.5,
                "budget": {"total_steps": total_steps, "eval_every": 2000,
                           "checkpoint_every": checkpoint_every},
                "snapshot_episodes": list(snapshots),
            },
            "teacher_kwargs": {"oracle": {"success_threshold": 0.5}},
            "configs": [{"id": "toy2d"}],
        }
    )


def synthetic_results(root: Path, finals: dict[tuple[str, str], list[float]],
                      experiment: dict[str, Any] | None = None, n_points: int = 5) -> list[BenchRun]:
    """Write a results directory without training: one valid result per (config, teacher)
    and final value, with a linear learning curve ending at that value, a snapshot with
    GMM, region and window data, and a test map."""
    import json

    configs = list(dict.fromkeys(c for c, _ in finals))
    teachers = list(dict.fromkeys(t for _, t in finals))
    doc = {
        "name": "synthetic", "kind": "student", "metric": "percent_mastered", "scale": 1.0,
        "configs": [{"id": c, "group": c} for c in configs], "teachers": teachers, "extra": {},
    }
    doc.update(experiment or {})
    root.mkdir(parents=True, exist_ok=True)
    (root / "experiment.json").write_text(json.dumps(doc))
    specs = []
    rng = np.random.default_rng(0)
    for (cid, teacher), values in finals.items():
        for seed, final in enumerate(values):
            spec = BenchRun(
                experiment="synthetic", kind="student", config_id=cid, group=cid,
                teacher=teacher, teacher_kwargs={},
                config={"env": {"id": "x", "kwargs": {"task_bounds": [[0, 3], [0, 6]]}},
                        "test_set": {"bounds": [[0, 3], [0, 6]]}},
                budget={"total_steps": 1000, "eval_every": 250}, seed=seed,
                metric="percent_mastered", snapshot_episodes=(10,),
            )
            rd = RunDir(root, spec)
            rd.write_spec()
            x = np.linspace(0, 1000, n_points)
            y = np.linspace(0, final, n_points)
            tasks = rng.uniform([0, 0], [3, 6], size=(20, 2))
            rd.write_result({
                "x_name": "env_steps", "x": x.tolist(), "y": y.tolist(), "final": float(y[-1]),
                "episodes": 100, "env_steps": 1000,
                "snapshots": [{
                    "episode": 10,
                    "snapshot": {"kind": teacher,
                                 "means": [[1.0, 3.0, 0.1]], "covariances": [np.eye(3).tolist()],
                                 "weights": [1.0],
                                 "regions": [{"low": [0, 0], "high": [1.5, 6]}],
                                 "window_low": [0, 5], "window_high": [0.5, 6]},
                    "tasks": tasks.tolist(), "alp": rng.uniform(0, 1, 20).tolist()}],
                "test_map": {"tasks": tasks.tolist(), "returns": rng.uniform(0, 300, 20).tolist(),
                             "threshold": 230.0, "bounds": [[0, 3], [0, 6]]},
            })
            specs.append(spec)
    return specs
