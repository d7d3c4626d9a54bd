"""What a tse bench costs, said before it starts: estimates from the rates it measures."""

from __future__ import annotations

import json

import pytest

from teacher_student_env.cli import main
from teacher_student_env.experiments import load_experiment
from teacher_student_env.experiments.cost import estimate, format_estimate, load_measured


@pytest.fixture(autouse=True)
def cache_dir(tmp_path, monkeypatch):
    monkeypatch.setenv("TSE_CACHE_DIR", str(tmp_path / "cache"))
    return tmp_path / "cache"


def test_every_shipped_experiment_has_rates_and_an_estimate():
    import baselines  # noqa: F401
    from teacher_student_env.experiments import list_experiments

    for name in list_experiments():
        exp = load_experiment(name)
        assert exp.extra.get("cost", {}).get("rates"), name
        assert exp.extra["cost"].get("measured"), name
    exp = load_experiment("point_mass_gate")
    est = estimate(exp, exp.expand(1.0), workers=2, measured={})
    # 65 runs of 819,200 steps at 5,100 steps per CPU second (random and target slower)
    assert est["units"] == 65 * 819200 and est["sources"] == {"shipped": 65}
    assert 2.5 * 3600 < est["cpu_s"] < 3.2 * 3600
    assert est["wall_s"] == pytest.approx(est["cpu_s"] / 2)
    line = format_estimate(est)
    assert "53,248,000 steps" in line and "h of CPU" in line and "2 workers" in line
    one = estimate(exp, exp.expand(1.0)[:1], workers=8, measured={})
    assert one["wall_s"] == pytest.approx(one["cpu_s"])  # one run: no parallelism


def test_bench_prints_its_cost_first_and_records_measured_rates(tmp_path, cache_dir, capsys):
    path = tmp_path / "tiny_cost.json"
    path.write_text(json.dumps({
        "name": "tiny_cost", "kind": "toy", "teachers": ["random", "riac"], "seeds": 1,
        "defaults": {"toy": {"n_dims": 2, "irrelevant_dims": 0, "cubes_per_dim": 5},
                     "budget": {"episodes": 1000, "eval_every": 250}},
        "configs": [{"id": "ref"}]}))
    out = tmp_path / "res"
    assert main(["bench", str(path), "--dry-run", "--out", str(out)]) == 0
    dry = capsys.readouterr().out
    assert "runs to run" in dry and "episodes in all" in dry
    assert "cost unknown" in dry  # a new experiment, nothing measured: it says so, no guess
    assert main(["bench", str(path), "--executor", "inline", "--out", str(out),
                 "--progress-every", "0"]) == 0
    err = capsys.readouterr().err
    first = next(line for line in err.splitlines() if "runs to run" in line)
    assert err.index(first) < err.index("done in")  # before any run
    measured = load_measured()
    name = json.loads(path.read_text())["name"]
    assert measured and all(k.startswith(f"{name}/") for k in measured)
    assert all(v["cpu_s"] > 0 and v["units"] > 0 for v in measured.values())
    # the next estimate uses them
    capsys.readouterr()
    assert main(["bench", str(path), "--dry-run", "--out", str(tmp_path / "new")]) == 0
    assert "rates here: " in capsys.readouterr().out
