"""``tse bench`` and ``tse plot`` through the command line's dispatcher."""

from __future__ import annotations

import json

from bench_helpers import tiny_toy_experiment

from teacher_student_env.cli import main
from teacher_student_env.experiments.analysis import load_results


def _experiment_file(tmp_path):
    exp = tiny_toy_experiment(episodes=2000, teachers=("random", "riac"))
    data = {"name": exp.name, "kind": exp.kind, "teachers": exp.teachers, "seeds": exp.seeds,
            "configs": exp.configs}
    path = tmp_path / "tiny_toy.json"
    path.write_text(json.dumps(data))
    return path


def test_bench_then_plot(tmp_path, capsys):
    path = _experiment_file(tmp_path)
    out = tmp_path / "out"
    assert main(["bench", str(path), "--out", str(out), "--executor", "inline",
                 "--configs", "ref"]) == 0
    assert len(load_results(out).runs) == 4
    capsys.readouterr()
    assert main(["bench", str(path), "--out", str(out), "--dry-run"]) == 0
    listing = capsys.readouterr().out
    assert "done 4" in listing and "missing 4" in listing  # the second config is still to run
    assert main(["plot", str(out)]) == 0
    printed = capsys.readouterr().out
    assert "| ref | riac |" in printed
    assert (out / "toy_space.png").read_bytes()[:4] == b"\x89PNG"
    assert (out / "final_performance.csv").exists()


def test_bench_errors_are_one_line_with_status_2(tmp_path, capsys):
    path = _experiment_file(tmp_path)
    assert main(["bench", str(path), "--out", str(tmp_path / "o"), "--teachers", "nobody"]) == 2
    assert "unknown teacher" in capsys.readouterr().err
    # a dry run is refused the same way, not listed as runs to do
    assert main(["bench", str(path), "--out", str(tmp_path / "o"), "--teachers", "nobody", "--dry-run"]) == 2
    captured = capsys.readouterr()
    assert "unknown teacher(s) ['nobody']" in captured.err and "missing" not in captured.out
    assert main(["bench", str(path), "--out", str(tmp_path / "o"), "--scale", "2"]) == 2
    assert main(["plot", str(tmp_path / "empty")]) == 2


def test_bench_list_builds_no_teacher_and_imports_no_torch():
    # `tse bench --list` took 4-9 s: counting skill_profiles' runs built every registered
    # teacher (GoalGAN imports torch and pre-trains). It must count without building.
    import subprocess
    import sys

    code = ("import sys; from teacher_student_env.cli import main; main(['bench', '--list']); "
            "print('TORCH' if 'torch' in sys.modules else 'NO-TORCH')")
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True,
                         check=True).stdout
    assert out.strip().endswith("NO-TORCH")
    line = next(x for x in out.splitlines() if x.startswith("skill_profiles"))
    from baselines.registry import BUILTIN_TEACHERS, TeacherRegistry
    from teacher_student_env.experiments import load_experiment

    exp = load_experiment("skill_profiles")
    # the subprocess registers only the built-in teachers (other tests here may add theirs)
    expected = len(TeacherRegistry(BUILTIN_TEACHERS).names()) * len(exp.configs) * exp.seeds
    assert f" {expected} runs" in line
