"""The clearance costmap against hand values, and its A* against an independent Dijkstra."""

from __future__ import annotations

import math

import numpy as np
import pytest
from scipy.sparse import csr_matrix
from scipy.sparse.csgraph import dijkstra

from agents.costmap import astar_cost, clearance_costmap, obstacle_distance, path_cost


def test_distance_and_costs_by_hand() -> None:
    obs = np.zeros((11, 11), bool)
    obs[5, 5] = True
    d = obstacle_distance(obs)
    assert (d[5, 5] == 0 and d[5, 6] == pytest.approx(1.0)
            and d[6, 6] == pytest.approx(math.sqrt(2), abs=1e-3))
    assert d[5, 8] == pytest.approx(3.0)
    cost = clearance_costmap(obs, block_cells=1.5, radius_cells=4.5, weight=4.0)
    assert np.isinf(cost[5, 5]) and np.isinf(cost[5, 6]) and np.isinf(cost[6, 6])
    assert cost[5, 7] == pytest.approx(1 + 4 * ((4.5 - 2) / 3) ** 2, rel=1e-5)   # d = 2
    assert cost[5, 8] == pytest.approx(1 + 4 * ((4.5 - 3) / 3) ** 2, rel=1e-5)   # d = 3
    assert cost[5, 10] == 1.0 and cost[0, 0] == 1.0                               # d >= 4.5
    visited = np.zeros_like(obs)
    visited[5, 6] = True
    collisions = np.zeros_like(obs)
    collisions[0, 0] = collisions[1, 1] = True
    c2 = clearance_costmap(obs, visited, collisions, goal_cell=(1, 1), goal_free_radius_cells=1)
    assert c2[5, 6] == 1.0                       # visited wins
    assert np.isinf(c2[1, 1]) and c2[0, 1] == 1.0  # collisions win inside the goal square


def dijkstra_cost(cost: np.ndarray, start, goal) -> float:
    """Cheapest path cost by scipy's Dijkstra on an independently built graph."""
    h, w = cost.shape
    ok = np.isfinite(cost)
    rows, cols, vals = [], [], []
    for r in range(h):
        for c in range(w):
            if not ok[r, c] and (r, c) != tuple(start):
                continue
            cu = cost[r, c] if ok[r, c] else 1.0
            for dr in (-1, 0, 1):
                for dc in (-1, 0, 1):
                    nr, nc = r + dr, c + dc
                    if (dr, dc) == (0, 0) or not (0 <= nr < h and 0 <= nc < w) or not ok[nr, nc]:
                        continue
                    if dr and dc and not ok[r + dr, c] and not ok[r, c + dc]:
                        continue
                    rows.append(r * w + c)
                    cols.append(nr * w + nc)
                    vals.append(math.hypot(dr, dc) * 0.5 * (cu + cost[nr, nc]))
    g = csr_matrix((vals, (rows, cols)), shape=(h * w, h * w))
    return float(dijkstra(g, indices=start[0] * w + start[1])[goal[0] * w + goal[1]])


@pytest.mark.parametrize("seed", range(6))
def test_astar_cost_is_optimal(seed: int) -> None:
    rng = np.random.default_rng(seed)
    obs = rng.random((30, 30)) < 0.08
    cost = clearance_costmap(obs, block_cells=1.0, radius_cells=3.5, weight=3.0)
    free = np.argwhere(np.isfinite(cost))
    s, g = free[rng.integers(len(free))], free[rng.integers(len(free))]
    path = astar_cost(cost, tuple(s), tuple(g))
    best = dijkstra_cost(cost, s, g)
    if not np.isfinite(best):
        assert path is None
        return
    assert path is not None and tuple(path[0]) == tuple(s) and tuple(path[-1]) == tuple(g)
    assert np.all(np.abs(np.diff(path, axis=0)).max(axis=1) == 1)
    assert np.isfinite(cost[path[1:, 0], path[1:, 1]]).all()
    assert path_cost(cost, path) == pytest.approx(best, rel=1e-6)


def test_path_centres_itself_in_a_narrow_gap() -> None:
    """A wall across a corridor with a 7-cell gap (rows 10..16): the path crosses at its
    middle row 13, where a plain shortest path would cut the gap's corner."""
    obs = np.zeros((27, 30), bool)
    obs[:10, 15] = True
    obs[17:, 15] = True
    cost = clearance_costmap(obs, block_cells=1.5, radius_cells=4.5, weight=4.0)
    path = astar_cost(cost, (3, 2), (3, 28))
    crossing = path[path[:, 1] == 15]
    assert len(crossing) == 1 and crossing[0, 0] == 13


def test_blocked_goal_and_bad_input() -> None:
    cost = np.ones((5, 5), np.float32)
    cost[2, :] = np.inf
    assert astar_cost(cost, (0, 0), (4, 4)) is None
    assert astar_cost(cost, (0, 0), (2, 2)) is None
    with pytest.raises(ValueError, match=">= 1"):
        astar_cost(np.zeros((3, 3)), (0, 0), (1, 1))
    with pytest.raises(ValueError, match="outside"):
        astar_cost(np.ones((3, 3)), (0, 0), (5, 1))
