"""Clearance costs for planning: a costmap that grows near obstacles, and A* on it.

A binary planning map must choose one clearance for every place: wide enough to keep the
body off obstacles in the open, thin enough to keep narrow gaps open, and a path planned on
it hugs the margin wherever it is tight. A costmap (as in ROS's inflation layer) does both:

* cells within ``block_cells`` of an obstacle cell (centre to centre, Euclidean) are blocked;
* between ``block_cells`` and ``radius_cells`` a cell costs ``1 + weight * t ** 2`` per cell
  of travel, with ``t`` falling linearly from 1 at ``block_cells`` to 0 at ``radius_cells``;
* beyond that a cell costs 1.

So A* still takes the shortest way through open space, centres itself in a narrow gap (the
middle has the lowest cost) and keeps ``radius_cells`` from walls when that costs little.
Distances come from OpenCV's exact Euclidean distance transform.

:func:`astar_cost` is A* on such a costmap: 8-connected, a step from cell ``u`` to ``v`` costs
its length (1 or sqrt(2) cells) times ``(cost[u] + cost[v]) / 2``, the same corner rule as
:func:`agents.astar.astar`, the octile heuristic (admissible because costs are >= 1), so
paths are optimal for the costmap. Compiled with numba (cached).
"""

from __future__ import annotations

import math

import cv2
import numba
import numpy as np

from agents.astar import _check_cell, _grow, _heap_pop, _heap_push, _trace, goal_square

_SQRT2 = math.sqrt(2.0)


def obstacle_distance(obstacles: np.ndarray) -> np.ndarray:
    """float32 (H, W): Euclidean distance (cells, centre to centre) from each cell to the
    nearest True cell of ``obstacles`` (0 on them; large where there is none)."""
    obs = np.asarray(obstacles, bool)
    if not obs.any():
        return np.full(obs.shape, np.float32(1e6))
    return cv2.distanceTransform((~obs).astype(np.uint8), cv2.DIST_L2, cv2.DIST_MASK_PRECISE)


def clearance_costmap(obstacles: np.ndarray, visited: np.ndarray | None = None,
                      collisions: np.ndarray | None = None,
                      goal_cell: tuple[int, int] | None = None,
                      goal_free_radius_cells: int = 2, block_cells: float = 1.5,
                      radius_cells: float = 4.5, weight: float = 4.0,
                      unknown: np.ndarray | None = None, unknown_extra: float = 0.0) -> np.ndarray:
    """float32 (H, W) cost per cell of travel, ``inf`` where blocked.

    Rules, later ones winning: obstacles and collision cells push costs up around them (see
    the module docstring); ``unknown`` cells (bool, optional) cost ``unknown_extra`` more, so
    a plan crosses as little unmapped space as it can (it stays inside the mapped house
    rather than running round its outside walls); the ``(2 * goal_free_radius_cells + 1)`` square at
    ``goal_cell``
    costs 1 (free, mapped obstacles included, as OccAnt's goal square); collision cells are
    blocked, even there; visited cells cost 1 (the agent's body stood there).
    """
    obs = np.asarray(obstacles, bool)
    col = None if collisions is None else np.asarray(collisions, bool)
    blocking = obs if col is None else (obs | col)
    d = obstacle_distance(blocking)
    t = np.clip((radius_cells - d) / max(radius_cells - block_cells, 1e-6), 0.0, 1.0)
    cost = (1.0 + weight * t * t).astype(np.float32)
    if unknown is not None and unknown_extra > 0:
        cost[np.asarray(unknown, bool)] += np.float32(unknown_extra)
    cost[d <= block_cells] = np.inf
    if goal_cell is not None:
        cost[goal_square(obs.shape, goal_cell, goal_free_radius_cells)] = 1.0
    if col is not None:
        cost[col] = np.inf
    if visited is not None:
        cost[np.asarray(visited, bool)] = 1.0
    return cost


@numba.njit(cache=True)
def _astar_cost_kernel(cost: np.ndarray, start: int, goal: int) -> np.ndarray:
    """A* on a float32 costmap padded with an ``inf`` border; flat padded ``start`` /
    ``goal``. Returns the (N, 2) path in unpadded cells, or (0, 2) when unreachable."""
    width, flat = cost.shape[1], cost.ravel()
    dr8 = np.array([-1, 1, 0, 0, -1, -1, 1, 1])
    dc8 = np.array([0, 0, -1, 1, -1, 1, -1, 1])
    step = np.array([1.0, 1.0, 1.0, 1.0, _SQRT2, _SQRT2, _SQRT2, _SQRT2])
    off = dr8 * width + dc8
    n = flat.shape[0]
    closed = np.zeros(n, dtype=np.uint8)
    g = np.full(n, np.inf)
    parent = np.empty(n, dtype=np.int32)
    hk, hn = np.empty(4096, dtype=np.float64), np.empty(4096, dtype=np.int32)
    gr, gc = goal // width, goal % width
    g[start], parent[start] = 0.0, start
    size = _heap_push(hk, hn, 0, 0.0, start)
    while size > 0:
        cur, size = _heap_pop(hk, hn, size)
        if closed[cur]:
            continue
        if cur == goal:
            return _trace(parent, start, goal, width)
        closed[cur] = 1
        c_cur = flat[cur] if flat[cur] < np.inf else 1.0  # a blocked start may be left
        for k in range(8):
            nxt = cur + off[k]
            if closed[nxt] or not flat[nxt] < np.inf:
                continue
            if k >= 4 and not flat[cur + dr8[k] * width] < np.inf \
                    and not flat[cur + dc8[k]] < np.inf:
                continue  # squeezing between two blocked orthogonal cells
            ng = g[cur] + step[k] * 0.5 * (c_cur + flat[nxt])
            if ng >= g[nxt]:
                continue
            g[nxt], parent[nxt] = ng, cur
            dr, dc = abs(nxt // width - gr), abs(nxt % width - gc)
            h = abs(dr - dc) + _SQRT2 * min(dr, dc)
            if size == hk.shape[0]:
                hk, hn = _grow(hk), _grow(hn)
            size = _heap_push(hk, hn, size, ng + h, nxt)
    return np.empty((0, 2), dtype=np.int64)


def astar_cost(cost: np.ndarray, start: tuple[int, int], goal: tuple[int, int]
               ) -> np.ndarray | None:
    """Cheapest 8-connected path on a costmap (:func:`clearance_costmap`).

    Args:
        cost: float (H, W) cost per cell of travel, >= 1, ``inf`` where blocked.
        start, goal: ``(row, col)`` cells inside the grid; a blocked start may be left.

    Returns:
        int64 (N, 2) ``(row, col)`` cells from start to goal inclusive, or None when the goal
        is blocked or unreachable.
    """
    c = np.asarray(cost, np.float32)
    if c.ndim != 2:
        raise ValueError(f"cost must be a 2-D grid, got shape {c.shape}")
    if np.any(c < 1.0):
        raise ValueError("costs must be >= 1 (the heuristic assumes it)")
    s = _check_cell("start", start, c.shape)
    g = _check_cell("goal", goal, c.shape)
    if not np.isfinite(c[g]):
        return None
    padded = np.full((c.shape[0] + 2, c.shape[1] + 2), np.inf, np.float32)
    padded[1:-1, 1:-1] = c
    w = padded.shape[1]
    path = _astar_cost_kernel(padded, (s[0] + 1) * w + s[1] + 1, (g[0] + 1) * w + g[1] + 1)
    return path if len(path) else None


def path_cost(cost: np.ndarray, path: np.ndarray) -> float:
    """The costmap cost of an (N, 2) path, as :func:`astar_cost` counts it (a blocked start
    cell counts 1)."""
    c = np.asarray(cost, np.float64)[path[:, 0], path[:, 1]]
    c[0] = c[0] if np.isfinite(c[0]) else 1.0
    steps = np.hypot(*np.diff(path, axis=0).T)
    return float((steps * 0.5 * (c[:-1] + c[1:])).sum())
