"""A* optimality against hand values and an independent Dijkstra; the planning-map rules."""

from __future__ import annotations

import math

import numpy as np
import pytest
from scipy import ndimage
from scipy.sparse import csr_matrix
from scipy.sparse.csgraph import dijkstra

from agents.astar import GOAL_FREE_RADIUS_CELLS, astar, goal_square, path_length

SQRT2 = math.sqrt(2.0)


def octile(a: tuple[int, int], b: tuple[int, int]) -> float:
    dr, dc = abs(a[0] - b[0]), abs(a[1] - b[1])
    return abs(dr - dc) + SQRT2 * min(dr, dc)


def graph_8(trav: np.ndarray) -> csr_matrix:
    """The 8-connected movement graph, built independently of the planner: an edge into
    every traversable neighbour, a diagonal one unless both orthogonal cells are blocked."""
    h, w = trav.shape
    rows, cols, costs = [], [], []
    r, c = np.mgrid[:h, :w]
    for dr in (-1, 0, 1):
        for dc in (-1, 0, 1):
            if dr == dc == 0:
                continue
            nr, nc = r + dr, c + dc
            ok = (nr >= 0) & (nr < h) & (nc >= 0) & (nc < w)
            ok[ok] &= trav[nr[ok], nc[ok]]
            if dr and dc:
                side_a = np.zeros_like(ok)
                side_b = np.zeros_like(ok)
                side_a[ok] = trav[nr[ok], c[ok]]
                side_b[ok] = trav[r[ok], nc[ok]]
                ok &= side_a | side_b
            rows.append((r * w + c)[ok])
            cols.append((nr * w + nc)[ok])
            costs.append(np.full(ok.sum(), SQRT2 if dr and dc else 1.0))
    return csr_matrix((np.concatenate(costs), (np.concatenate(rows), np.concatenate(cols))),
                      shape=(h * w, h * w))


def assert_valid_path(path: np.ndarray, trav: np.ndarray, start, goal) -> None:
    assert path.dtype.kind == "i" and path.ndim == 2 and path.shape[1] == 2
    assert tuple(path[0]) == tuple(start) and tuple(path[-1]) == tuple(goal)
    steps = np.diff(path, axis=0)
    assert np.all(np.abs(steps).max(axis=1) == 1), "every step moves to an 8-neighbour"
    assert trav[path[1:, 0], path[1:, 1]].all(), "the path leaves the start only on free cells"
    diag = (steps[:, 0] != 0) & (steps[:, 1] != 0)
    for (r, c), (dr, dc) in zip(path[:-1][diag], steps[diag], strict=False):
        assert trav[r + dr, c] or trav[r, c + dc], "no squeezing between two blocked cells"


# --- A* -------------------------------------------------------------------------------------

def test_open_grid_octile_distance() -> None:
    rng = np.random.default_rng(0)
    trav = np.ones((23, 31), dtype=bool)
    for _ in range(30):
        s = tuple(int(v) for v in rng.integers(0, trav.shape))
        g = tuple(int(v) for v in rng.integers(0, trav.shape))
        path = astar(trav, s, g)
        assert_valid_path(path, trav, s, g)
        assert path_length(path) == pytest.approx(octile(s, g), abs=1e-9)


def test_large_open_grid_uses_coarser_keys_and_stays_optimal() -> None:
    trav = np.ones((2100, 2100), dtype=bool)  # 4.4 M cells: h tie-break at 1/8 cell
    path = astar(trav, (0, 5), (2099, 1500))
    assert path_length(path) == pytest.approx(octile((0, 5), (2099, 1500)), abs=1e-9)


def test_wall_with_gap_hand_detour() -> None:
    trav = np.ones((7, 7), dtype=bool)
    trav[0:6, 3] = False  # a wall down column 3, gap at row 6
    path = astar(trav, (0, 0), (0, 6))
    assert_valid_path(path, trav, (0, 0), (0, 6))
    # through the gap (6, 3): octile (6, 3) twice = 2 * (3 + 3 sqrt 2)
    assert path_length(path) == pytest.approx(6 + 6 * SQRT2, abs=1e-9)
    assert (6, 3) in set(map(tuple, path.tolist()))


@pytest.mark.parametrize("seed", range(6))
def test_random_grids_match_dijkstra(seed: int) -> None:
    rng = np.random.default_rng(seed)
    noise = ndimage.gaussian_filter(rng.standard_normal((60, 70)), 2.0)
    trav = noise < np.quantile(noise, 0.7)
    trav[rng.integers(5, 55), 3:67] = False  # a wall with one gap
    trav[:, rng.integers(5, 65)] &= rng.random(60) < 0.9
    graph = graph_8(trav)
    free = np.argwhere(trav)
    starts = free[rng.choice(len(free), 4, replace=False)]
    dist = dijkstra(graph, indices=starts[:, 0] * trav.shape[1] + starts[:, 1])
    for s, d in zip(starts, dist, strict=False):
        for g in free[rng.choice(len(free), 10, replace=False)]:
            path = astar(trav, tuple(s), tuple(g))
            expected = d[g[0] * trav.shape[1] + g[1]]
            if np.isinf(expected):
                assert path is None
            else:
                assert_valid_path(path, trav, s, g)
                assert path_length(path) == pytest.approx(expected, abs=1e-9)


def test_no_squeezing_through_diagonal_gap() -> None:
    trav = np.array([[1, 0], [0, 1]], dtype=bool)
    assert astar(trav, (0, 0), (1, 1)) is None
    trav[0, 1] = True  # one orthogonal cell free: the diagonal step is allowed
    assert path_length(astar(trav, (0, 0), (1, 1))) == pytest.approx(SQRT2)


def test_walled_off_and_blocked_goal_return_none() -> None:
    trav = np.ones((9, 9), dtype=bool)
    trav[:, 4] = False
    assert astar(trav, (4, 0), (4, 8)) is None
    assert astar(trav, (4, 0), (4, 4)) is None  # goal on an obstacle


def test_blocked_start_may_be_left_and_start_equals_goal() -> None:
    trav = np.ones((5, 5), dtype=bool)
    trav[2, 2] = False
    path = astar(trav, (2, 2), (2, 4))
    assert_valid_path(path, trav, (2, 2), (2, 4))
    assert path_length(path) == pytest.approx(2.0)
    assert astar(trav, (1, 1), (1, 1)).tolist() == [[1, 1]]


def test_cells_outside_the_grid_raise() -> None:
    trav = np.ones((4, 4), dtype=bool)
    with pytest.raises(ValueError, match="start"):
        astar(trav, (-1, 0), (1, 1))
    with pytest.raises(ValueError, match="goal"):
        astar(trav, (0, 0), (4, 1))


# --- planning map ---------------------------------------------------------------------------

def test_goal_square_clips_at_the_border() -> None:
    obstacles = np.ones((6, 6), dtype=bool)
    rows, cols = goal_square(obstacles.shape, (0, 5), 2)
    assert obstacles[rows, cols].shape == (3, 3) and (rows.start, cols.stop) == (0, 6)
    assert GOAL_FREE_RADIUS_CELLS == 2  # 5 cells = 0.25 m at 0.05 m
    rows, cols = goal_square((6, 6), (20, 20), 2)
    assert obstacles[rows, cols].size == 0  # a goal outside the grid: an empty square
