"""The numpy neighbour search of the roots and the connected components of the mesh stage."""

import numpy as np
import pytest

from usd_hairfield.groom.pairs import close_pairs
from usd_hairfield.mesh.topology import connected_components


def brute_pairs(points, radius, others=None):
    """Every pair closer than ``radius``, by all distances (the known answer)."""
    target = points if others is None else others
    d = np.linalg.norm(points[:, None] - target[None], axis=2)
    i, j = np.nonzero(d < radius)
    if others is None:
        keep = i < j
        i, j = i[keep], j[keep]
    return set(zip(i.tolist(), j.tolist()))


def as_set(i, j, symmetric):
    return set(zip(np.minimum(i, j).tolist(), np.maximum(i, j).tolist())) if symmetric else set(
        zip(i.tolist(), j.tolist()))


@pytest.mark.parametrize("layout", ["uniform", "sheet", "clustered", "line"])
def test_close_pairs_find_exactly_the_pairs_within_the_radius(layout):
    rng = np.random.default_rng(3)
    n = 900
    points = {"uniform": rng.random((n, 3)),
              "sheet": rng.random((n, 3)) * [1.0, 1.0, 1e-3],            # a surface, as roots are
              "clustered": np.repeat(rng.random((30, 3)), 30, axis=0) + 1e-3 * rng.random((n, 3)),
              "line": np.c_[np.linspace(0, 1, n), np.zeros(n), np.zeros(n)]}[layout]
    for radius in (0.002, 0.03, 0.2):
        i, j = close_pairs(points, radius)
        assert len(i) == len(as_set(i, j, True)), "a pair came twice"
        assert as_set(i, j, True) == brute_pairs(points, radius)


def test_close_pairs_between_two_sets():
    rng = np.random.default_rng(4)
    points, others = rng.random((300, 3)), rng.random((500, 3)) * [1.0, 1.0, 0.1]
    for radius in (0.01, 0.08):
        i, j = close_pairs(points, radius, others)
        assert len(i) == len(as_set(i, j, False))
        assert as_set(i, j, False) == brute_pairs(points, radius, others)


def test_close_pairs_of_points_spanning_many_million_radii():
    # A tight cluster and a far point 10¹⁵ radii away: one cube per radius would overflow the keys.
    rng = np.random.default_rng(6)
    points = np.concatenate([rng.random((400, 3)) * 1e-3, [[1e12, 1e12, 1e12]]])
    i, j = close_pairs(points, 2e-4)
    assert as_set(i, j, True) == brute_pairs(points, 2e-4) and len(i) > 0


def test_close_pairs_of_nothing():
    empty = np.zeros((0, 3))
    assert len(close_pairs(empty, 0.1)[0]) == 0
    assert len(close_pairs(np.ones((1, 3)), 0.1)[0]) == 0
    assert len(close_pairs(empty, 0.1, np.ones((4, 3)))[0]) == 0


def test_connected_components_by_hand():
    # 0-1-2 and 4-5 joined, 3 alone, 6-6 a self loop: labels in the order of each component's lowest node
    count, labels = connected_components(7, np.array([2, 1, 5, 6]), np.array([1, 0, 4, 6]))
    assert count == 4
    assert labels.tolist() == [0, 0, 0, 1, 2, 2, 3]


def test_connected_components_match_a_breadth_first_search():
    rng = np.random.default_rng(5)
    n = 2000
    a, b = rng.integers(0, n, 1500), rng.integers(0, n, 1500)
    count, labels = connected_components(n, a, b)
    neighbours = [[] for _ in range(n)]
    for u, v in zip(a.tolist(), b.tolist()):
        neighbours[u].append(v)
        neighbours[v].append(u)
    expected, next_label = [-1] * n, 0
    for start in range(n):
        if expected[start] >= 0:
            continue
        expected[start], queue = next_label, [start]
        while queue:
            for v in neighbours[queue.pop()]:
                if expected[v] < 0:
                    expected[v] = next_label
                    queue.append(v)
        next_label += 1
    assert count == next_label and labels.tolist() == expected
