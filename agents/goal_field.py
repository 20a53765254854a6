"""The goal-distance field of the agent's own map (issue 35): how far each cell around the
agent is from the point goal along paths the map allows, as an extra channel of the map
policy's crops.

A reactive CNN on map crops has to find the way round walls to a goal it only knows as a
vector; planning on the map is what the A* navigator and OccAnt / Active Neural SLAM's
planners do. The field gives the policy that plan as an image: on an egocentric grid of
``FIELD_SIZE`` x ``FIELD_SIZE`` cells of 0.2 m (25.6 m a side, the agent at the centre facing
up), cells holding an obstacle or a collision mark (any of the 4 x 4 map cells they pool)
are blocked, unknown cells are free (as for the navigator's planner), and Dijkstra from the
goal (8-connected, steps of 1 and sqrt 2 cells) gives every reachable cell its path length.
A goal outside the grid is moved to the grid's border along its bearing; a goal cell that is
blocked, and its 8 neighbours, are freed (as the navigator frees the goal square).

Encoded as uint8: 0 blocked or unreachable, else ``128 + LEVELS_PER_M * (d_agent - d)``
clipped to [1, 255], where d_agent is the agent's own distance (its centre cell's, or where that
is blocked the least over the 5 x 5 cells around it): brighter is nearer the goal than where
the agent stands, 16 levels a metre.

Written here rather than with a library: scikit-fmm's fast marching took 6.5 ms on this grid;
this compiled Dijkstra takes about 1.5-2.5 ms (numba, ``cache=True``).
"""

from __future__ import annotations

import heapq
import math

import cv2
import numba
import numpy as np

FIELD_SIZE = 128          # cells a side
FIELD_RESOLUTION = 0.2    # m a cell
LEVELS_PER_M = 16.0


@numba.njit(cache=True)
def _dijkstra(blocked: np.ndarray, goal_r: int, goal_c: int) -> np.ndarray:
    h, w = blocked.shape
    dist = np.full((h, w), np.inf, np.float64)
    dist[goal_r, goal_c] = 0.0
    heap = [(0.0, goal_r * w + goal_c)]
    dr = np.array([-1, 1, 0, 0, -1, -1, 1, 1])
    dc = np.array([0, 0, -1, 1, -1, 1, -1, 1])
    cost = np.array([1.0, 1.0, 1.0, 1.0, 1.4142135623730951, 1.4142135623730951,
                     1.4142135623730951, 1.4142135623730951])
    while heap:
        d, idx = heapq.heappop(heap)
        r, c = idx // w, idx % w
        if d > dist[r, c]:
            continue
        for k in range(8):
            rr, cc = r + dr[k], c + dc[k]
            if rr < 0 or rr >= h or cc < 0 or cc >= w or blocked[rr, cc]:
                continue
            nd = d + cost[k]
            if nd < dist[rr, cc]:
                dist[rr, cc] = nd
                heapq.heappush(heap, (nd, rr * w + cc))
    return dist


def goal_cell(pointgoal: np.ndarray, size: int = FIELD_SIZE,
              resolution: float = FIELD_RESOLUTION) -> tuple[int, int]:
    """(row, col) of the goal (distance m, bearing rad CCW from the heading) on the egocentric
    grid (row 0 ahead, columns to the right), moved onto the border when outside."""
    rho, phi = float(pointgoal[0]), float(pointgoal[1])
    centre = size / 2 - 0.5
    row_off = -rho * math.cos(phi) / resolution   # ahead is up
    col_off = -rho * math.sin(phi) / resolution   # left (positive phi) is lower columns
    reach = max(abs(row_off), abs(col_off)) / centre
    if reach > 1.0:
        row_off, col_off = row_off / reach, col_off / reach
    return (int(np.clip(round(centre + row_off), 0, size - 1)),
            int(np.clip(round(centre + col_off), 0, size - 1)))


def goal_distances(blocked: np.ndarray, goal: tuple[int, int]) -> np.ndarray:
    """(H, W) float32 path length in cells from ``goal`` over the cells not ``blocked``
    (inf where unreachable); the goal cell and its 8 neighbours count as free."""
    free_goal = blocked.copy()
    r, c = goal
    free_goal[max(r - 1, 0):r + 2, max(c - 1, 0):c + 2] = False
    return _dijkstra(free_goal, int(r), int(c)).astype(np.float32)


def encode_field(dist_cells: np.ndarray, resolution: float = FIELD_RESOLUTION) -> np.ndarray:
    """(H, W) float path lengths (cells) -> (H, W) uint8, see the module docstring."""
    h, w = dist_cells.shape
    around = dist_cells[h // 2 - 2:h // 2 + 3, w // 2 - 2:w // 2 + 3]
    out = np.zeros((h, w), np.uint8)
    if not np.isfinite(around).any():
        return out
    d_agent = float(around[2, 2]) if np.isfinite(around[2, 2]) else float(
        around[np.isfinite(around)].min())
    finite = np.isfinite(dist_cells)
    value = 128.0 + LEVELS_PER_M * resolution * (d_agent - dist_cells[finite])
    out[finite] = np.clip(np.rint(value), 1, 255).astype(np.uint8)
    return out


def field_crops(blocked: np.ndarray, pointgoal: np.ndarray, crop: int, coarse_cells: int,
                fine_cells: int) -> tuple[np.ndarray, np.ndarray]:
    """The encoded field of a (FIELD_SIZE, FIELD_SIZE) egocentric ``blocked`` grid, cut for the
    two crops: ``(fine, coarse)`` (crop, crop) uint8, the centre ``fine_cells`` (resized up to
    ``crop``, bilinear) and the centre ``coarse_cells`` (resized to ``crop``, nearest)."""
    field = encode_field(goal_distances(blocked, goal_cell(pointgoal, blocked.shape[0])))
    n = field.shape[0]

    def centre(cells: int) -> np.ndarray:
        lo = (n - cells) // 2
        return field[lo:lo + cells, lo:lo + cells]

    fine = cv2.resize(centre(fine_cells), (crop, crop), interpolation=cv2.INTER_LINEAR)
    coarse = centre(coarse_cells)
    if coarse_cells != crop:
        coarse = cv2.resize(coarse, (crop, crop), interpolation=cv2.INTER_NEAREST)
    return fine, coarse


__all__ = ["FIELD_RESOLUTION", "FIELD_SIZE", "LEVELS_PER_M", "encode_field", "field_crops",
           "goal_cell", "goal_distances"]