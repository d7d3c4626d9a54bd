"""The Ray executor runs a toy-space miniature on a private local Ray instance (one test: Ray's
start costs about 8 s) and leaves no Ray process or auth token behind."""

from __future__ import annotations

import os
import shutil
import tempfile
import time
from pathlib import Path

import pytest
from bench_helpers import tiny_toy_experiment

from teacher_student_env.experiments import RunDir, run_experiment
from teacher_student_env.experiments.analysis import load_results
from teacher_student_env.experiments.ray_executor import RayExecutor

ray = pytest.importorskip("ray")


def _processes_mentioning(text: str) -> list[int]:
    pids = []
    for entry in Path("/proc").iterdir():
        if not entry.name.isdigit():
            continue
        try:
            cmdline = (entry / "cmdline").read_bytes().replace(b"\0", b" ").decode(errors="replace")
        except OSError:
            continue
        if text in cmdline:
            pids.append(int(entry.name))
    return pids


def test_a_toy_miniature_through_ray(tmp_path, monkeypatch):
    monkeypatch.setenv("RAY_AUTH_MODE", "disabled")  # no ~/.ray/auth_token
    token = Path.home() / ".ray" / "auth_token"
    had_token = token.exists()
    # Ray's session files in a short private path (unix socket paths are limited to 107
    # bytes), so that its processes can be found by their command lines
    ray_tmp = Path(tempfile.mkdtemp(prefix="tse-ray-", dir="/tmp"))
    exp = tiny_toy_experiment(episodes=2000)
    # one run is already done: the driver must skip it, Ray must run the others
    first = exp.expand(1.0)[0]
    run_experiment(exp, tmp_path / "out", configs=[first.config_id], teachers=[first.teacher],
                   seeds=1, executor="inline", log=lambda m: None)
    executor = RayExecutor(workers=2, init_kwargs={"_temp_dir": str(ray_tmp)})
    try:
        summary = run_experiment(exp, tmp_path / "out", executor=executor, log=lambda m: None)
    finally:
        if ray.is_initialized():
            ray.shutdown()
    assert summary.ok and summary["done"] == 8 and summary["skipped"] == 1 and summary["ran"] == 7
    rs = load_results(tmp_path / "out")
    assert len(rs.runs) == 8 and not rs.invalid
    pids = {a["pid"] for s in exp.expand(1.0)[1:] for a in RunDir(tmp_path / "out", s).attempts()}
    assert os.getpid() not in pids  # the runs ran in Ray's worker processes
    assert not ray.is_initialized()
    deadline = time.time() + 20
    while _processes_mentioning(str(ray_tmp)) and time.time() < deadline:
        time.sleep(0.2)
    assert _processes_mentioning(str(ray_tmp)) == []
    assert token.exists() == had_token
    shutil.rmtree(ray_tmp, ignore_errors=True)
