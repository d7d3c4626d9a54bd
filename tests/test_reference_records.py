"""The shipped reference records: they load, carry their provenance, re-run identically (a
sample of toy runs, exactly), and docs/leaderboard.md is the page they generate."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

from teacher_student_env.experiments.kinds import run
from teacher_student_env.experiments.reference import (
    leaderboard_markdown,
    load_record,
    shipped_records,
)
from teacher_student_env.experiments.spec import BenchRun
from teacher_student_env.experiments.store import RunDir

LEADERBOARD = Path(__file__).resolve().parents[1] / "docs" / "leaderboard.md"
#: toy runs re-run per record (spread over teachers and configs; each takes about a second)
SAMPLE = 4


def test_records_ship():
    assert "skill_profiles" in shipped_records()


@pytest.mark.parametrize("name", shipped_records())
def test_record_loads_with_provenance(name):
    record = load_record(name)
    prov = record["provenance"]
    assert record["experiment"] == name
    assert prov["commit"] and prov["experiment_file_sha256"] and prov["command"].startswith("tse bench")
    assert prov["libraries"]["numpy"] and prov["machine"]["cpus"]


@pytest.mark.parametrize("name", [n for n in shipped_records() if load_record(n)["runs"][0]["spec"]["kind"] == "toy"])
def test_toy_record_runs_reproduce_exactly(name, tmp_path):
    """Toy runs are deterministic in numpy: a sample of the record's runs, re-run now, gives the
    recorded curves, finals and mastered cubes exactly (the neural teachers, whose torch kernels
    may differ across machines, are left out of the sample)."""
    runs = [r for r in load_record(name)["runs"]
            if r["spec"]["teacher"].split("+")[0] not in ("goal-gan", "setter-solver", "rl-teacher",
                                                         "rl-teacher-v1", "rl-teacher-v2")]
    picks = np.random.default_rng(0).choice(len(runs), size=min(SAMPLE, len(runs)), replace=False)
    for i in sorted(picks):
        spec = BenchRun.from_dict(runs[i]["spec"])
        payload, _ = run(spec, RunDir(tmp_path, spec))
        want = runs[i]["payload"]
        for key in ("x", "y", "final", "curves", "mastered_cubes"):
            assert payload[key] == want[key], (spec.run_id, key)


def test_leaderboard_is_current():
    assert LEADERBOARD.read_text() == leaderboard_markdown() + "\n", (
        "docs/leaderboard.md is stale: python -m teacher_student_env.experiments.reference "
        "leaderboard --out docs/leaderboard.md")
