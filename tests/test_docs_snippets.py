"""Code snippets of the docs, run as a user would copy them (regressions of the acceptance run)."""

from __future__ import annotations

import re
import runpy
from pathlib import Path

import numpy as np

DOCS = Path(__file__).resolve().parent.parent / "docs"


def _snippet_after(path: Path, marker: str) -> str:
    text = path.read_text()
    start = text.index(marker)
    match = re.search(r"```python\n(.*?)```", text[start:], re.DOTALL)
    assert match, f"no python block after {marker!r} in {path.name}"
    return match.group(1)


def test_own_teacher_snippet_runs_as_written(monkeypatch, tmp_path):
    import baselines
    from teacher_student_env.spaces import make_task_space

    registry = baselines.TeacherRegistry()  # keep the process-wide table untouched
    monkeypatch.setattr(baselines, "register", registry.register)
    code = _snippet_after(DOCS / "teachers.md", "A teacher of your own:")
    script = tmp_path / "my_teachers.py"
    script.write_text(code)
    runpy.run_path(str(script))  # was: NameError, the snippet lacked `import baselines`
    teacher = registry.make("mine", make_task_space([0.0], [1.0]), seed=0)
    for _ in range(20):
        teacher.update(teacher.sample_task(), 1.0)
    assert teacher.n_updates == 20 and teacher.level > 0.0
    assert np.all((teacher.sample_tasks(5) >= 0.0) & (teacher.sample_tasks(5) <= 1.0))


def test_benchmarks_md_describes_the_demo_it_runs():
    # it said the demo always ran a 3,000-step Stump Tracks run into demo_out/stump_tracks;
    # that run only happens with --stump-steps
    from teacher_student_env.experiments import demo

    text = " ".join((DOCS / "benchmarks.md").read_text().split())
    _, _, seeds = demo.TOY_SLICE
    para = text[text.index("`make demo`"):]
    para = para[:para.index("## ")]
    assert f"{seeds} seeds" in para and "20 cubes per dimension" in para
    assert "demo_out/stump_tracks" in para
    assert para.index("--stump-steps") < para.index("demo_out/stump_tracks")


def _undefined_names(code: str) -> set[str]:
    """Names a snippet reads but never defines (a NameError when a user runs it)."""
    import ast
    import builtins

    tree = ast.parse(code)
    defined = set(dir(builtins))
    for node in ast.walk(tree):
        if isinstance(node, ast.Name) and isinstance(node.ctx, ast.Store):
            defined.add(node.id)
        elif isinstance(node, (ast.Import, ast.ImportFrom)):
            defined.update((a.asname or a.name).split(".")[0] for a in node.names)
        elif isinstance(node, (ast.FunctionDef, ast.ClassDef)):
            defined.add(node.name)
        elif isinstance(node, ast.arg):
            defined.add(node.arg)
    used = {n.id for n in ast.walk(tree) if isinstance(n, ast.Name) and isinstance(n.ctx, ast.Load)}
    return used - defined


def test_integration_snippets_define_what_they_use():
    # the Ray snippet read ENV_ID and task_space without defining them
    for marker in ("## gymnasium vector envs", "## stable-baselines3",
                   "## Ray: a curriculum service"):
        code = _snippet_after(DOCS / "integrations.md", marker)
        assert _undefined_names(code) == set(), marker


def _run_snippet(doc: str, marker: str, tmp_path, capsys) -> str:
    code = _snippet_after(DOCS / doc, marker)
    assert _undefined_names(code) == set(), marker
    script = tmp_path / "snippet.py"
    script.write_text(code)
    runpy.run_path(str(script), run_name="__main__")
    return capsys.readouterr().out


def test_rl_teacher_torchrl_ppo_example_runs(tmp_path, capsys):
    import pytest

    pytest.importorskip("torchrl")
    out = _run_snippet("rl_teacher.md", "torchrl PPO (extra", tmp_path, capsys)
    assert out.count("mean teacher reward (ALP)") == 2  # two PPO iterations


def test_rl_teacher_sb3_ppo_example_runs(tmp_path, capsys):
    # stable-baselines3 refused VectorToyTeacherEnv ("not a Gymnasium environment")
    import pytest

    pytest.importorskip("stable_baselines3")
    out = _run_snippet("rl_teacher.md", "stable-baselines3 PPO (", tmp_path, capsys)
    assert "6400 teacher steps; 64 teacher episodes" in out


def test_what_runs_from_a_clone_only_is_labelled():
    # `python -m benchmarks.teacher_env_speed` fails from the wheel: benchmarks/ and docs/ are
    # not installed; every page that sends a reader there says so
    pages = [DOCS.parent / "README.md", *sorted(DOCS.glob("*.md"))]
    for page in pages:
        text = page.read_text()
        if re.search(r"python (-m benchmarks\.|docs/)", text):
            assert "from a clone" in text, page.name


@__import__("pytest").mark.slow  # about 30 CPU s: a TD3 run, 15 toy runs, one fresh process
def test_quickstart_journeys_run_as_written_at_small_budgets(tmp_path, capsys):
    """docs/quickstart.md: its Python runs as written; its commands run from an empty
    directory with my_teachers.py beside them (in one fresh process, so that registering
    "mine" leaves this one alone), shrunk (bench --scale 0.01 inline, train 60 steps) or as
    --dry-run where they cost minutes (every bench line then states its estimated cost)."""
    import importlib.util
    import json
    import os
    import shlex
    import subprocess
    import sys

    text = (DOCS / "quickstart.md").read_text()
    blocks = re.findall(r"```(python|bash)\n(.*?)```", text, re.DOTALL)
    pys = [code for kind, code in blocks if kind == "python"]
    (tmp_path / "my_teachers.py").write_text(pys[0])
    commands = [shlex.split(line.split("  #")[0]) for kind, code in blocks if kind == "bash"
                for line in code.splitlines() if line.startswith("tse ")]
    assert len(commands) >= 7
    has_torchrl = importlib.util.find_spec("torchrl") is not None
    argvs, ran = [], set()
    for cmd in commands:
        sub, args = cmd[1], cmd[2:]
        if sub == "bench":
            argvs.append([sub, *args, "--dry-run"])
            if args[0] == "toy_space":  # the journey itself, at 1% of its budget
                argvs.append([sub, *args, "--scale", "0.01", "--executor", "inline",
                              "--progress-every", "0"])
                ran.add(args[args.index("--out") + 1])
        elif sub == "plot" and args[0] in ran:
            argvs.append(cmd[1:])
        elif sub == "train" and has_torchrl:
            args[args.index("--steps") + 1] = "60"
            argvs.append([sub, *args, "--no-progress"])
        elif sub == "evaluate" and has_torchrl:
            argvs.append(cmd[1:])
    driver = ("import json, sys\nfrom teacher_student_env.cli import main\n"
              "for argv in json.loads(sys.argv[1]):\n"
              "    rc = main(argv)\n"
              "    print('@@', argv[0], rc, flush=True)\n")
    env = {**os.environ, "PYTHONPATH": f"{DOCS.parent}{os.pathsep}{tmp_path}"}
    res = subprocess.run([sys.executable, "-c", driver, json.dumps(argvs)], check=False, cwd=tmp_path,
                         env=env, capture_output=True, text=True)
    assert res.returncode == 0, res.stderr[-3000:]
    codes = [line.split()[1:] for line in res.stdout.splitlines() if line.startswith("@@")]
    assert codes == [[a[0], "0"] for a in argvs], res.stdout[-3000:]
    assert res.stdout.count("of CPU, about") == sum(a[0] == "bench" and "--dry-run" in a
                                                     for a in argvs)
    assert "| mine |" in res.stdout  # tse plot's table of the shrunk journey 1
    for code in pys[1:]:
        if not has_torchrl and "td3" in code:
            continue
        assert _undefined_names(code) == set()
        script = tmp_path / "snippet.py"
        script.write_text(code)
        runpy.run_path(str(script), run_name="__main__")
    out = capsys.readouterr().out
    assert out.count("mastered at the end of the budget") == 2
    assert "updates" in out or not has_torchrl


def _block_after(doc: str, marker: str, lang: str) -> str:
    text = (DOCS / doc).read_text()
    start = text.index(marker)
    match = re.search(rf"```{lang}\n(.*?)```", text[start:], re.DOTALL)
    assert match, f"no {lang} block after {marker!r} in {doc}"
    return match.group(1)


def test_rl_teacher_user_path_runs_as_written(tmp_path, monkeypatch, capsys):
    """docs/rl_teacher.md, 'Your students, your RL teacher': the simulator, the config, the
    command (at a small budget) and the registration, as a user copies them."""
    import pytest

    pytest.importorskip("torchrl")
    import baselines
    from teacher_student_env.cli import main

    monkeypatch.chdir(tmp_path)
    (tmp_path / "my_students.py").write_text(
        _block_after("rl_teacher.md", "Your students' simulator (`my_students.py`):", "python"))
    (tmp_path / "teacher.toml").write_text(
        _block_after("rl_teacher.md", "The config (`teacher.toml`):", "toml"))
    commands = _block_after("rl_teacher.md", "**3. Train.**", "bash")
    assert "tse train-teacher teacher.toml --out runs/my-rlt" in commands
    assert main(["train-teacher", "teacher.toml", "--out", "runs/my-rlt", "--set", "total_steps=16384",
                 "--set", "num_students=64", "--no-progress"]) == 0
    assert "done: 16,384/16,384" in capsys.readouterr().out
    registry = baselines.TeacherRegistry()  # keep the process-wide table untouched
    monkeypatch.setattr(baselines, "register", registry.register)
    runpy.run_path(_write(tmp_path / "my_rl_teacher.py",
                   _block_after("rl_teacher.md", "The teacher's registration (`my_rl_teacher.py`):",
                                "python")))
    from gymnasium import spaces

    teacher = registry.make("my-rl-teacher", spaces.Box(0.0, 1.0, (2,)), seed=0)
    assert teacher.get_params()["checkpoint"] == str((tmp_path / "runs/my-rlt/teacher.pt").resolve())
    task = teacher.sample_task()
    assert task.shape == (2,) and np.all((task >= 0) & (task <= 1))


def _write(path: Path, text: str) -> str:
    path.write_text(text)
    return str(path)
