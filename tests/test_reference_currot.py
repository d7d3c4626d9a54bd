"""Cross-checks against psclklnk/currot's teachers, on recorded data.

The reference's code was run outside the project (a scratch venv; see the "Reference
cross-checks" section of ``benchmarks/RESULTS.md``) on recorded (task, return) streams; its
outputs are stored in ``tests/data/reference_currot/`` (data, not code) and ours are computed
here on the same streams.
"""

from __future__ import annotations

import gzip
import json
from pathlib import Path

import numpy as np
import pytest

from baselines import ACL
from teacher_student_env import make_task_space

DATA = Path(__file__).parent / "data" / "reference_currot"


def _load(name: str) -> dict:
    with gzip.open(DATA / name, "rt") as f:
        return json.load(f)


@pytest.mark.parametrize("n_bins", ["10", "50"])
def test_acl_bandit_probabilities_equal_the_references_on_a_recorded_stream(n_bins):
    data = _load("acl.json.gz")
    run = data["runs"][n_bins]
    t = ACL(make_task_space(run["low"], run["high"]), seed=0, n_bins=run["n_bins"], eta=data["eta"],
            eps=data["eps"])
    expected = run["reference_probabilities"]
    checked = 0
    for i, (task, r) in enumerate(zip(run["tasks"], run["returns"]), 1):
        t.update(np.array(task), r)
        if str(i) in expected:
            ref = np.array(expected[str(i)])
            np.testing.assert_allclose(t.probabilities(), ref, rtol=1e-9, atol=1e-15)
            checked += 1
    assert checked == len(expected) >= 2
    # the stream teaches the bandit something: far from uniform at the end
    assert ref.max() > 10 / t.n_arms
