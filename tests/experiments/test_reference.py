"""Reference records (teacher_student_env.experiments.reference): provenance, checks, the
comparison that refuses other conditions, diffs, and ``tse bench --compare``."""

from __future__ import annotations

import copy
import gzip
import json

import pytest

from teacher_student_env.cli import main
from teacher_student_env.experiments import load_experiment, run_experiment
from teacher_student_env.experiments.analysis import load_results
from teacher_student_env.experiments.reference import (
    check_comparable,
    diff_records,
    experiment_fingerprint,
    leaderboard_markdown,
    load_record,
    record_from_results,
    write_record,
)

SMALL = {"scale": 0.05, "configs": ["reference", "rugged"]}


@pytest.fixture(scope="module")
def small_record(tmp_path_factory):
    out = tmp_path_factory.mktemp("ref") / "runs"
    exp = load_experiment("skill_profiles")
    run_experiment(exp, out, executor="inline", teachers=["random", "alp-gmm"], progress_every=0, **SMALL)
    record = record_from_results(out, command="test")
    path = write_record(record, out.parent / "skill_profiles.json.gz")
    return record, path


def test_a_record_carries_its_provenance_and_round_trips(small_record):
    record, path = small_record
    prov = record["provenance"]
    for key in ("version", "commit", "libraries", "experiment_file_sha256", "command", "date", "machine"):
        assert key in prov, key
    assert prov["experiment_file"] == "skill_profiles.json" and prov["scale"] == 0.05
    assert {"numpy", "torch", "torchrl", "gymnasium", "Box2D"} <= set(prov["libraries"])
    assert len(record["runs"]) == 8  # 2 teachers x 2 configs x 2 seeds
    assert all("mastered_cubes" in r["payload"] for r in record["runs"])  # per-cube outcomes
    assert load_record(path) == record
    again = write_record(record, path.with_name("again.json.gz"))
    assert again.read_bytes() == path.read_bytes()  # byte-identical: no timestamp in the gzip


def test_corrupt_records_are_refused_naming_the_field(small_record, tmp_path):
    record, _ = small_record
    broken = copy.deepcopy(record)
    del broken["runs"]
    with pytest.raises(ValueError, match="'runs'"):
        load_record(write_record(broken, tmp_path / "a.json.gz"))
    broken = copy.deepcopy(record)
    broken["runs"][0]["spec"]["config"]["toy"]["cubes_per_dim"] = 7  # a run that is not the recorded study
    with pytest.raises(ValueError, match="fingerprint"):
        load_record(write_record(broken, tmp_path / "b.json.gz"))
    broken = copy.deepcopy(record)
    broken["runs"][3]["payload"]["y"] = []
    with pytest.raises(ValueError, match=r"runs\[3\].payload"):
        load_record(write_record(broken, tmp_path / "c.json.gz"))
    (tmp_path / "d.json.gz").write_bytes(b"not gzip")
    with pytest.raises(ValueError, match="d.json.gz"):
        load_record(tmp_path / "d.json.gz")
    with pytest.raises(ValueError, match="no reference record ships"):
        load_record("no_such_experiment")


def test_the_fingerprint_ignores_teachers_and_sees_conditions(small_record):
    record, _ = small_record
    exp = load_experiment("skill_profiles")
    mine = exp.expand(teachers=["covar-gmm"], **SMALL)
    assert experiment_fingerprint(mine) == record["fingerprint"]
    assert experiment_fingerprint(exp.expand(teachers=["covar-gmm"], scale=0.1, configs=SMALL["configs"])) != record["fingerprint"]
    check_comparable(record, mine)  # same conditions: accepted
    check_comparable(record, exp.expand(teachers=["x"], scale=0.05, configs=["rugged"]))  # a subset


@pytest.mark.parametrize(
    "kwargs, words",
    [
        ({"scale": 0.1, "configs": ["reference"]}, "budget.episodes: 500 vs 250"),
        ({"scale": 0.05, "configs": ["reference"], "seeds": 3}, "seed 2 is not in the record"),
        ({"scale": 0.05, "configs": ["mirrored"]}, "config 'mirrored' is not in the record"),
    ],
)
def test_other_conditions_are_refused_naming_what_differs(small_record, kwargs, words):
    record, _ = small_record
    specs = load_experiment("skill_profiles").expand(teachers=["covar-gmm"], **kwargs)
    with pytest.raises(ValueError, match=words):
        check_comparable(record, specs)


def test_diff_names_the_rows_that_moved(small_record):
    record, _ = small_record
    assert diff_records(record, record) == []
    moved = copy.deepcopy(record)
    moved["runs"][0]["payload"]["final"] = 99.0
    moved["runs"][0]["payload"]["y"][-1] = 99.0
    del moved["runs"][1]
    out = diff_records(record, moved)
    assert len(out) == 2 and out[0].startswith("moved") and "-> 99" in out[0]
    assert any(line.startswith("removed") for line in out)


def test_bench_compare_runs_only_the_new_teacher_and_marks_the_reference(small_record, tmp_path, capsys):
    _, path = small_record
    out = tmp_path / "mine"
    args = ["bench", "skill_profiles", "--teachers", "covar-gmm", "--scale", "0.05", "--configs",
            "reference,rugged", "--executor", "inline", "--progress-every", "0", "--out", str(out)]
    assert main([*args, "--compare", str(path)]) == 0
    rs = load_results(out)
    assert sorted(rs.teachers) == ["alp-gmm@ref", "covar-gmm", "random@ref"]
    assert len(rs.select(teacher="covar-gmm")) == 4 and len(rs.select(teacher="random@ref")) == 4
    assert "reference runs" in capsys.readouterr().out
    # a record written from that directory holds the new teacher only, not the copies
    written = record_from_results(out, command="tse bench ...")
    assert {r["spec"]["teacher"] for r in written["runs"]} == {"covar-gmm"}
    # other conditions: refused before anything is run or written
    other = tmp_path / "other"
    assert main([*args[:-1], str(other), "--scale", "0.1", "--compare", str(path)]) == 2
    assert "cannot be compared" in capsys.readouterr().err
    assert not other.exists()


def test_leaderboard_ranks_by_iqm_with_intervals(small_record):
    record, _ = small_record
    text = leaderboard_markdown([record], reps=200)
    assert "## skill_profiles" in text and "| rank | teacher | IQM | 95% CI |" in text
    assert text == leaderboard_markdown([record], reps=200)  # deterministic
    rows = [line for line in text.splitlines() if line.startswith("| 1 |")]
    assert len(rows) == 2  # both at 0 at this budget: a tie shares the first rank
    assert {r.split("|")[2].strip() for r in rows} == {"random", "alp-gmm"}


def test_gz_is_plain_json(small_record):
    _, path = small_record
    with gzip.open(path, "rt") as fh:
        assert json.load(fh)["format"] == 1


def test_report_card_places_the_teacher_among_the_references(small_record, tmp_path, capsys):
    _, path = small_record
    out = tmp_path / "mine"
    assert main(["bench", "skill_profiles", "--teachers", "covar-gmm", "--scale", "0.05", "--configs",
                 "reference,rugged", "--executor", "inline", "--progress-every", "0", "--out", str(out),
                 "--compare", str(path)]) == 0
    card_dir = tmp_path / "card"
    assert main(["report", str(out), "--teacher", "covar-gmm", "--out", str(card_dir), "--no-figures"]) == 0
    text = (card_dir / "report.md").read_text()
    assert text.startswith("# Report card: covar-gmm")
    assert "**covar-gmm: rank" in text and "random@ref" in text and "P(covar-gmm > Random)" in text
    assert "| reference |" in text and "| rugged |" in text
    assert main(["report", str(out), "--teacher", "nobody", "--no-figures"]) == 2
    assert "has no finished runs" in capsys.readouterr().err


def test_a_study_finished_in_parts_keeps_each_parts_provenance(small_record, tmp_path):
    from teacher_student_env.experiments.reference import add_to_record, provenance_of

    record, _ = small_record
    first = dict(record, runs=[r for r in record["runs"] if r["spec"]["teacher"] == "random"])
    first["fingerprint"] = record["fingerprint"]
    part = dict(record, runs=[r for r in record["runs"] if r["spec"]["teacher"] == "alp-gmm"],
                provenance=dict(record["provenance"], commit="f" * 40))
    merged = add_to_record(first, part)
    assert merged["runs"] == record["runs"] and merged["fingerprint"] == record["fingerprint"]
    assert provenance_of(merged, "alp-gmm")["commit"] == "f" * 40
    assert provenance_of(merged, "random") == record["provenance"]
    assert load_record(write_record(merged, tmp_path / "m.json.gz")) == merged
    assert "Added later: alp-gmm" in leaderboard_markdown([merged], reps=200)
    with pytest.raises(ValueError, match=r"already holds teachers \['alp-gmm'\]"):
        add_to_record(merged, part)
    assert add_to_record(merged, part, replace=True)["added"] == [{"teachers": ["alp-gmm"],
                                                                   "provenance": part["provenance"]}]
    other = copy.deepcopy(part)
    for r in other["runs"]:
        r["spec"]["budget"]["episodes"] += 1
    other["fingerprint"] = "x"
    with pytest.raises(ValueError, match="other conditions than the record's: .*budget.episodes"):
        add_to_record(first, other)
    bad = dict(merged, added=[{"teachers": ["nobody"], "provenance": {}}])
    with pytest.raises(ValueError, match="'added'"):
        load_record(write_record(bad, tmp_path / "bad.json.gz"))


def test_a_part_is_written_per_teacher_with_the_commit_that_made_it(small_record, tmp_path):
    """``write DIR --teachers a --commit C`` (the part of a study made by another checkout)
    records only those teachers, under C; --add-to then gives the whole study with both
    commits. A bad commit id or an unknown teacher is refused by name."""
    from teacher_student_env.experiments.reference import main as ref_main
    from teacher_student_env.experiments.reference import provenance_of

    record, path = small_record
    out = path.parent / "runs"
    first = tmp_path / "first.json.gz"
    assert ref_main(["write", str(out), "--command", "tse bench skill_profiles", "--teachers",
                     "random", "--commit", "a" * 40, "--out", str(first)]) == 0
    rec = load_record(first)
    assert {r["spec"]["teacher"] for r in rec["runs"]} == {"random"}
    assert rec["provenance"]["commit"] == "a" * 40 and rec["fingerprint"] == record["fingerprint"]
    whole = tmp_path / "whole.json.gz"
    assert ref_main(["write", str(out), "--command", "tse bench skill_profiles", "--teachers",
                     "alp-gmm", "--commit", "b" * 7 + "-dirty", "--add-to", str(first),
                     "--out", str(whole)]) == 0
    merged = load_record(whole)
    assert merged["runs"] == record["runs"]
    assert provenance_of(merged, "random")["commit"] == "a" * 40
    assert provenance_of(merged, "alp-gmm")["commit"] == "bbbbbbb-dirty"
    with pytest.raises(ValueError, match="commit must be a git commit id"):
        record_from_results(out, command="t", commit="HEAD")
    with pytest.raises(ValueError, match=r"no runs of teachers \['nobody'\]"):
        record_from_results(out, command="t", teachers=["random", "nobody"])
    assert "mean_return" not in record["runs"][0]["payload"]  # toy runs have none; kept when present


def test_one_command_regenerates_a_record_and_says_which_rows_moved(tmp_path):
    from bench_helpers import tiny_toy_experiment

    from teacher_student_env.experiments.reference import regenerate

    exp = tiny_toy_experiment(episodes=300, seeds=1)
    target = tmp_path / "rec.json.gz"
    logs: list[str] = []
    regenerate(exp, tmp_path / "a", record_path=target, log=logs.append, workers=1)
    assert logs[0] == "new record: 4 runs" and load_record(target)["runs"]
    first = load_record(target)
    logs.clear()
    regenerate(exp, tmp_path / "b", record_path=target, log=logs.append, workers=1)
    assert logs[0] == "no row moved"  # deterministic: a re-run moves nothing
    # a record made by other code (its Oracle rows differ): re-recording the Oracle moves only
    # its rows, and the other teachers' runs are kept as they were
    stale = copy.deepcopy(first)
    for r in stale["runs"]:
        if r["spec"]["teacher"] == "oracle":
            r["payload"]["y"] = [v + 1.0 for v in r["payload"]["y"]]
            r["payload"]["final"] = r["payload"]["y"][-1]
    write_record(stale, target)
    logs.clear()
    regenerate(exp, tmp_path / "c", record_path=target, log=logs.append, workers=1, teachers=["oracle"])
    lines = logs[0].split("\n")
    assert len(lines) == 2 and all(line.startswith("moved   ") and "/oracle/" in line for line in lines)
    after = load_record(target)
    assert [r for r in after["runs"] if r["spec"]["teacher"] == "random"] == \
        [r for r in first["runs"] if r["spec"]["teacher"] == "random"]
    assert after["added"][0]["teachers"] == ["oracle"]
