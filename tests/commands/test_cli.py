"""The ``tse`` command line: train / evaluate smoke tests and argument errors."""

from __future__ import annotations

import json
import subprocess
import sys

import pytest

from teacher_student_env.cli import SUBCOMMANDS, build_parser, main
from teacher_student_env.commands._setup import parse_bounds, parse_count, parse_params
from teacher_student_env.run import load_run


def test_parser_lists_subcommands(capsys):
    with pytest.raises(SystemExit):
        main(["--help"])
    out = capsys.readouterr().out
    for name in SUBCOMMANDS:
        assert name in out
    args = build_parser().parse_args(["train", "--steps", "2e6", "--out", "runs/x"])
    assert args.env is None and args.teacher is None  # unset flags: the spec's defaults apply


def test_value_parsing():
    assert parse_count("2e6", "--steps") == 2_000_000
    with pytest.raises(ValueError, match="--steps"):
        parse_count("1.5", "--steps")
    assert parse_params(["fit_rate=100", "hidden_sizes=[64,64]", "loss_function=l2"], "-p") == {
        "fit_rate": 100, "hidden_sizes": [64, 64], "loss_function": "l2"}
    with pytest.raises(ValueError, match="NAME=VALUE"):
        parse_params(["fit_rate"], "--teacher-param")
    assert parse_bounds("0:4,0:6") == parse_bounds("[[0, 4], [0, 6]]") == [[0, 4], [0, 6]]


def test_toy_train_then_evaluate(tmp_path, capsys):
    out = tmp_path / "toy"
    assert main(["train", "--env", "toy", "--teacher", "random", "--steps", "300",
                 "--eval-every", "100", "--out", str(out), "--no-progress"]) == 0
    run = load_run(out)
    assert len(run.episodes) == 300  # toy episodes count one step each
    assert [e["step"] for e in run.evals] == [0, 100, 200, 300]
    assert run.spec.student == "toy" and run.student.n_episodes == 300
    capsys.readouterr()
    assert main(["evaluate", str(out), "--json"]) == 0
    record = json.loads(capsys.readouterr().out.strip().splitlines()[-1])
    assert record["step"] == 300 and record["n_tasks"] == 100  # one task per cube
    assert record["percent_mastered"] == run.evals[-1]["percent_mastered"]


def test_point_mass_sac_train_resume_evaluate(tmp_path, capsys):
    pytest.importorskip("torchrl")
    out = tmp_path / "pm"
    common = ["train", "--env", "point-mass", "--teacher", "random", "--out", str(out),
              "--student-param", "hidden_sizes=[8]", "--student-param", "batch_size=8",
              "--student-param", "random_steps=100", "--student-param", "update_after=8",
              "--student-param", "buffer_size=1000", "--test-set", "uniform:3",
              "--eval-every", "100", "--no-progress"]
    assert main(common + ["--steps", "200"]) == 0
    assert main(common + ["--steps", "300", "--resume"]) == 0
    run = load_run(out)
    assert [e["step"] for e in run.evals] == [0, 100, 200, 300]
    assert run.config["student"]["params"]["batch_size"] == 8
    capsys.readouterr()
    assert main(["evaluate", str(out)]) == 0
    text = capsys.readouterr().out
    assert "ckpt-000000000300" in text and "% mastered" in text


def test_errors_are_one_line(tmp_path, capsys):
    code = main(["train", "--env", "point-mass", "--walker", "default", "--steps", "10",
                 "--out", str(tmp_path / "x")])
    assert code == 2
    assert "apply to the walker envs" in capsys.readouterr().err
    assert main(["train", "--env", "toy", "--teacher", "nope", "--steps", "10",
                 "--out", str(tmp_path / "y"), "--no-progress"]) == 2
    assert main(["evaluate", str(tmp_path / "missing")]) == 2


def test_entry_point_module():
    proc = subprocess.run([sys.executable, "-m", "teacher_student_env.cli", "--help"],
                          capture_output=True, text=True, timeout=60, check=False)
    assert proc.returncode == 0 and "train" in proc.stdout


def test_output_into_a_closed_pipe_ends_quietly():
    # `tse bench --list | head -1`: once the reader has gone, tse stops without a traceback
    import os
    import subprocess
    import sys

    r, w = os.pipe()
    os.close(r)  # nobody reads: the first write fails with EPIPE
    try:
        proc = subprocess.run([sys.executable, "-m", "teacher_student_env.cli", "bench", "--list"],
                              stdout=w, stderr=subprocess.PIPE, text=True, timeout=120, check=False)
    finally:
        os.close(w)
    assert proc.returncode == 0
    assert "Traceback" not in proc.stderr and "BrokenPipe" not in proc.stderr


def test_train_help_lists_every_student_hyperparameter_from_the_configs(capsys):
    """Issue 31: the CLI's student hyperparameters are generated from PPOConfig and SACConfig
    (each field with its default and docstring); a field without a docstring fails here."""
    import dataclasses

    from teacher_student_env.cli import main
    from teacher_student_env.student_configs import PPOConfig, SACConfig, field_docs

    with pytest.raises(SystemExit):
        main(["train", "--help"])
    out = capsys.readouterr().out
    for cls in (PPOConfig, SACConfig):
        docs = field_docs(cls)
        for f in dataclasses.fields(cls):
            assert docs.get(f.name), f"{cls.__name__}.{f.name} has no docstring"
            assert f"  {f.name}={f.default!r}: " in out, f.name
