"""NearestNeighbourALP: values against brute force, add == add_many, state round trip."""

from __future__ import annotations

import numpy as np
import pytest

from teacher_student_env.alp import NearestNeighbourALP
from teacher_student_env.serialization import from_json, to_json


def brute_force(tasks: np.ndarray, returns: np.ndarray) -> np.ndarray:
    """ALP of each pair against all earlier ones; ties go to the earliest task."""
    out = np.zeros(len(tasks))
    for i in range(1, len(tasks)):
        d2 = ((tasks[:i] - tasks[i]) ** 2).sum(axis=1)
        out[i] = abs(returns[i] - returns[int(np.argmin(d2))])
    return out


@pytest.mark.parametrize("dim, grid", [(1, True), (2, False), (3, True), (6, False)])
def test_add_and_add_many_equal_and_match_brute_force(dim, grid):
    rng = np.random.default_rng(dim)
    n = 1500  # past several tree rebuilds (min_buffer 256)
    tasks = rng.random((n, dim))
    if grid:  # many exact duplicates and equidistant neighbours: ties
        tasks = np.round(tasks * 3) / 3
    returns = rng.random(n)
    a, b = NearestNeighbourALP(dim), NearestNeighbourALP(dim)
    one = np.array([a.add(t, r) for t, r in zip(tasks, returns)])
    parts, i = [], 0
    while i < n:
        m = int(rng.integers(1, 600))
        parts.append(b.add_many(tasks[i : i + m], returns[i : i + m]))
        i += m
    many = np.concatenate(parts)
    np.testing.assert_array_equal(one, many)
    assert one[0] == 0.0 and len(a) == len(b) == n
    assert a.state_dict()["n_tree"] == b.state_dict()["n_tree"] > 0
    if not grid:  # without ties the nearest neighbour is unique
        np.testing.assert_allclose(one, brute_force(tasks, returns), rtol=0, atol=0)
    else:  # with ties, any of the nearest earlier tasks is right
        for i in range(1, n):
            d2 = ((tasks[:i] - tasks[i]) ** 2).sum(axis=1)
            nearest = np.flatnonzero(d2 == d2.min())
            assert np.any(np.abs(returns[i] - returns[nearest]) == one[i])


@pytest.mark.parametrize("dim", [2, 22])  # the KD-tree and the matrix-product method
def test_state_round_trip_continues_identically(dim):
    rng = np.random.default_rng(0)
    tasks, returns = rng.random((900, dim)), rng.random(900)
    a = NearestNeighbourALP(dim)
    a.add_many(tasks[:600], returns[:600])
    b = NearestNeighbourALP(dim)
    b.load_state_dict(from_json(to_json(a.state_dict())))
    assert b.method == a.method
    np.testing.assert_array_equal(a.add_many(tasks[600:], returns[600:]), b.add_many(tasks[600:], returns[600:]))
    np.testing.assert_array_equal(a.tasks, b.tasks)
    np.testing.assert_array_equal(a.nearest(tasks[:5] + 1e-3), b.nearest(tasks[:5] + 1e-3))


def test_views_are_read_only_and_bad_states_rejected():
    a = NearestNeighbourALP(2)
    a.add_many(np.zeros((3, 2)), [1.0, 2.0, 3.0])
    with pytest.raises(ValueError):
        a.tasks[0, 0] = 5.0
    state = a.state_dict()
    with pytest.raises(ValueError):
        NearestNeighbourALP(2).load_state_dict({**state, "returns": state["returns"][:-1]})
    with pytest.raises(ValueError):
        NearestNeighbourALP(2).load_state_dict({**state, "n_tree": 7})
    with pytest.raises(ValueError):
        NearestNeighbourALP(0)


@pytest.mark.parametrize("dim, grid", [(2, True), (5, False), (12, True), (52, False)])
def test_matmul_method_gives_the_kdtree_values_exactly(dim, grid):
    """The exhaustive matrix-product search (high dimensions) picks the same neighbour as the
    KD-tree path, ties to the earliest task included, one by one and in batches."""
    rng = np.random.default_rng(100 + dim)
    n = 1200 if dim < 52 else 2600  # 2600 rows: more than two matrix-product blocks
    tasks = rng.random((n, dim))
    if grid:  # exact duplicates and equidistant neighbours
        tasks = np.round(tasks * 2) / 2
    returns = rng.random(n)
    tree = NearestNeighbourALP(dim, method="kdtree").add_many(tasks, returns)
    mm = NearestNeighbourALP(dim, method="matmul")
    parts, i = [], 0
    while i < n:
        m = int(rng.integers(1, 700))
        parts.append(mm.add_many(tasks[i : i + m], returns[i : i + m]))
        i += m
    np.testing.assert_array_equal(np.concatenate(parts), tree)
    one = NearestNeighbourALP(dim, method="matmul")
    np.testing.assert_array_equal([one.add(t, r) for t, r in zip(tasks[:300], returns[:300])], tree[:300])
    if not grid:
        np.testing.assert_array_equal(tree[:400], brute_force(tasks[:400], returns[:400]))
    queries = rng.random((40, dim))
    ref = NearestNeighbourALP(dim, method="kdtree")
    ref.add_many(tasks, returns)
    np.testing.assert_array_equal(mm.nearest(queries), ref.nearest(queries))


def test_method_auto_and_bad_input():
    assert NearestNeighbourALP(8).method == "kdtree"
    assert NearestNeighbourALP(9).method == "matmul"
    with pytest.raises(ValueError, match="method"):
        NearestNeighbourALP(3, method="ball-tree")
    with pytest.raises(ValueError, match="shape"):
        NearestNeighbourALP(22).nearest(np.zeros((2, 3)))


def test_many_repeated_tasks_keep_the_earliest_copy():
    """A teacher whose samples are clipped to a corner repeats that task thousands of times:
    the tree holds each distinct task once (its first occurrence), and the values stay those
    of the exhaustive method, one by one and in batches."""
    rng = np.random.default_rng(7)
    n = 4000
    tasks = rng.random((n, 2)) * 0.05
    corner = rng.random(n) < 0.4
    tasks[corner] = 0.0
    tasks[rng.random(n) < 0.1, 1] = 0.0  # on an edge
    returns = rng.random(n)
    tree = NearestNeighbourALP(2, method="kdtree")
    batched = tree.add_many(tasks, returns)
    one = NearestNeighbourALP(2, method="kdtree")
    sequential = np.array([one.add(t, r) for t, r in zip(tasks, returns)])
    exhaustive = NearestNeighbourALP(2, method="matmul").add_many(tasks, returns)
    np.testing.assert_array_equal(batched, exhaustive)
    np.testing.assert_array_equal(sequential, exhaustive)
    distinct = len(np.unique(tasks[: tree.state_dict()["n_tree"]], axis=0))
    assert tree._tree_rows.size == distinct < tree.state_dict()["n_tree"]
