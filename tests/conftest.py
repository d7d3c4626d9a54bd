"""Shared test setup: no test writes into the user's cache."""

from __future__ import annotations

import pytest


@pytest.fixture(autouse=True)
def _private_rate_cache(tmp_path_factory, monkeypatch):
    # tse bench records the rates it measures in ~/.cache/teacher_student_env/rates.json
    # (teacher_student_env.experiments.cost); tests keep theirs in a temporary directory
    monkeypatch.setenv("TSE_CACHE_DIR", str(tmp_path_factory.mktemp("tse_cache")))
