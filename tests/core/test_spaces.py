"""Task-space helpers: the checks every component shares, and plain-data state."""

import json

import numpy as np
import pytest

from teacher_student_env.serialization import (
    from_json,
    load_json,
    rng_from_state,
    rng_state,
    save_json,
    to_json,
)
from teacher_student_env.spaces import (
    check_return,
    check_returns,
    check_task,
    check_tasks,
    denormalise_task,
    dim_names,
    make_task_space,
    normalise_task,
    task_space_from_dict,
    task_space_to_dict,
)


@pytest.fixture
def space():
    return make_task_space([0.0, -1.0], [3.0, 6.0], names=["height", "spacing"])


def test_make_task_space_is_float64_with_names(space):
    assert space.dtype == np.float64 and space.shape == (2,)
    assert dim_names(space) == ("height", "spacing")
    assert dim_names(make_task_space([0], [1])) == ("p0",)


@pytest.mark.parametrize(
    "low, high, names, match",
    [
        ([0, 1], [1], None, "same length"),
        ([2.0], [1.0], None, "above"),
        ([np.nan], [1.0], None, "finite"),
        ([0, 0], [1, 1], ["a"], "one entry per dimension"),
    ],
)
def test_make_task_space_rejects_bad_bounds(low, high, names, match):
    with pytest.raises(ValueError, match=match):
        make_task_space(low, high, names)


def test_check_task_accepts_inside_and_copies(space):
    task = np.array([1.0, 2.0])
    out = check_task(task, space)
    out[0] = 99.0
    assert task[0] == 1.0


@pytest.mark.parametrize(
    "task, match",
    [([1.0], r"shape \(2,\)"), ([np.nan, 0.0], "finite"), ([4.0, 0.0], r"\[0, 3\]")],
)
def test_check_task_errors_name_argument_and_range(space, task, match):
    with pytest.raises(ValueError, match=match) as info:
        check_task(task, space, name="my_task")
    assert "my_task" in str(info.value)


@pytest.mark.parametrize("task", ["ab", ["1", "2"], [True, False], [None, 1.0], np.array([1, 0], bool)])
def test_check_task_refuses_non_numbers_with_a_type_error(space, task):
    with pytest.raises(TypeError, match="my_task must be an array of numbers"):
        check_task(task, space, name="my_task")
    with pytest.raises(TypeError, match="my_tasks must be an array of numbers"):
        check_tasks([task], space, name="my_tasks")


def test_check_tasks_names_the_bad_row(space):
    tasks = np.array([[1.0, 1.0], [5.0, 1.0]])
    with pytest.raises(ValueError, match=r"tasks\[1\]"):
        check_tasks(tasks, space)
    with pytest.raises(ValueError, match=r"\(n, 2\)"):
        check_tasks(np.zeros((3, 3)), space)


def test_check_returns(space):
    assert check_return(np.float32(2.5)) == 2.5
    with pytest.raises(ValueError, match="episodic_return"):
        check_return(float("inf"))
    with pytest.raises(ValueError, match=r"shape \(2,\)"):
        check_returns([1.0], 2)
    with pytest.raises(ValueError, match="finite"):
        check_returns([1.0, np.nan], 2)


def test_normalise_round_trip(space):
    tasks = np.array([[0.0, -1.0], [3.0, 6.0], [1.5, 2.5]])
    norm = normalise_task(tasks, space)
    np.testing.assert_allclose(norm[0], [-1, -1])
    np.testing.assert_allclose(norm[1], [1, 1])
    np.testing.assert_allclose(denormalise_task(norm, space), tasks)


def test_task_space_dict_round_trip(space):
    again = task_space_from_dict(json.loads(json.dumps(task_space_to_dict(space))))
    assert np.array_equal(again.low, space.low) and dim_names(again) == dim_names(space)
    with pytest.raises(ValueError, match="low"):
        task_space_from_dict({"high": [1.0]})


def test_json_state_round_trips_arrays_and_generators(tmp_path):
    rng = np.random.default_rng(7)
    rng.random(3)
    state = {"a": np.arange(6, dtype=np.float64).reshape(2, 3) / 7.0, "rng": rng_state(rng), "n": 3}
    path = tmp_path / "s.json"
    save_json(path, state)
    back = load_json(path)
    assert np.array_equal(back["a"], state["a"]) and back["a"].shape == (2, 3)
    assert rng_from_state(back["rng"]).random() == rng.random()
    path.write_text(path.read_text()[:-10])
    with pytest.raises(ValueError, match="corrupt"):
        load_json(path)
    with pytest.raises(ValueError, match="plain data"):
        to_json({"x": object()})
    with pytest.raises(ValueError, match="generator"):
        rng_from_state({"bit_generator": "NoSuchGenerator"})
    assert from_json(to_json([1, "x", None])) == [1, "x", None]
