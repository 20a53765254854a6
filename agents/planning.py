"""The navigator's use of the planner: plan on a window of the global map, turn a path into
a local goal, detect a blocked local goal, and pick a recovery goal when planning fails.

A* runs on the window spanned by the agent, the goal and every explored cell, grown by
``margin`` metres (clipped to the map), not on the whole 961 x 961 map: unknown cells count
as free, so a path leaving that window through unknown space would only be longer, and the
search stays small.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any

import numpy as np

from agents.planner import GOAL_FREE_RADIUS_CELLS, astar, build_planning_map
from pointnav_env.conventions import GridSpec


@dataclass(frozen=True)
class PlanConfig:
    obstacle_threshold: float = 0.6   # obstacle = P(occ|exp) > t and P(exp) > t
    dilate_cells: int = 2             # the agent's 0.1 m radius at 0.05 m cells
    margin: float = 3.0               # m around the agent-goal box
    recovery_radius: float = 0.5      # m
    recovery_candidates: int = 10


def obstacle_mask(global_map: np.ndarray, threshold: float) -> np.ndarray:
    """(2, H, W) map channels -> bool (H, W): P(occ | explored) > t and P(explored) > t."""
    return (global_map[0] > threshold) & (global_map[1] > threshold)


class Planner:
    """Plans for a :class:`agents.navigator.NavigatorState` on ``grid``."""

    def __init__(self, grid: GridSpec, config: PlanConfig | None = None) -> None:
        self.grid, self.config = grid, config or PlanConfig()

    def cell(self, xy: np.ndarray) -> np.ndarray:
        """The grid cell of a start-frame point, clipped into the grid."""
        rc = self.grid.world_to_cell(np.asarray(xy, float))
        return np.clip(rc, 0, np.array(self.grid.shape) - 1)

    def _window(self, a: np.ndarray, b: np.ndarray) -> tuple[int, int, int, int]:
        m = int(np.ceil(self.config.margin / self.grid.resolution))
        lo, hi = np.minimum(a, b) - m, np.maximum(a, b) + m + 1
        lo = np.maximum(lo, 0)
        hi = np.minimum(hi, np.array(self.grid.shape))
        return int(lo[0]), int(hi[0]), int(lo[1]), int(hi[1])

    def traversable(self, state: Any, window: tuple[int, int, int, int],
                    goal_cell: np.ndarray | None) -> np.ndarray:
        """The planning map (REFERENCE section 5) on a window (r0, r1, c0, c1)."""
        r0, r1, c0, c1 = window
        obstacles = obstacle_mask(state.global_map[:, r0:r1, c0:c1], self.config.obstacle_threshold)
        collisions = state.collisions[r0:r1, c0:c1]
        goal = None if goal_cell is None else (int(goal_cell[0] - r0), int(goal_cell[1] - c0))
        # collision cells are obstacles the agent touched: dilated by its radius like the
        # mapped ones (so paths keep clear of them), then kept blocked even where visited
        return build_planning_map(obstacles | collisions, state.visited[r0:r1, c0:c1],
                                  collisions, goal, GOAL_FREE_RADIUS_CELLS,
                                  self.config.dilate_cells)

    def plan(self, state: Any, xy: np.ndarray, goal_xy: np.ndarray) -> np.ndarray | None:
        """A* path (K, 2) of global cells from the agent to the goal, or None."""
        start, goal = self.cell(xy), self.cell(goal_xy)
        lo, hi = np.minimum(start, goal), np.maximum(start, goal)
        rows = np.flatnonzero(state.global_map[1].any(axis=1))
        if len(rows):
            cols = np.flatnonzero(state.global_map[1][rows[0]:rows[-1] + 1].any(axis=0))
            lo = np.minimum(lo, [rows[0], cols[0]])
            hi = np.maximum(hi, [rows[-1], cols[-1]])
        window = self._window(lo, hi)
        trav = self.traversable(state, window, goal)
        off = np.array([window[0], window[2]])
        path = astar(trav, tuple(int(v) for v in start - off), tuple(int(v) for v in goal - off))
        return None if path is None else path + off

    def local_goal(self, path: np.ndarray, xy: np.ndarray, distance: float,
                   goal_xy: np.ndarray) -> np.ndarray:
        """The first path point at least ``distance`` m from the agent (the goal itself
        when the path ends sooner)."""
        pts = self.grid.cell_to_world(path)
        far = np.nonzero(np.hypot(*(pts - np.asarray(xy)).T) >= distance)[0]
        return np.asarray(goal_xy, float) if len(far) == 0 else pts[far[0]]

    def is_blocked(self, state: Any, xy: np.ndarray) -> bool:
        """Whether the cell of ``xy`` is now an obstacle or a collision cell (and not
        visited)."""
        r, c = self.cell(xy)
        if state.visited[r, c]:
            return False
        g = state.global_map[:, r, c]
        t = self.config.obstacle_threshold
        return bool(state.collisions[r, c] or (g[0] > t and g[1] > t))

    def recovery_goal(self, state: Any, xy: np.ndarray, goal_xy: np.ndarray,
                      rng: np.random.Generator) -> tuple[np.ndarray, np.ndarray] | None:
        """(local goal, path) to a free explored cell within ``recovery_radius`` of the
        agent, at random among the ``recovery_candidates`` closest to the goal, that the
        planning map lets it reach; None when there is none."""
        cfg, res = self.config, self.grid.resolution
        here = self.cell(xy)
        window = self._window(here, here)
        r0, _, c0, _ = window
        trav = self.traversable(state, window, None)
        g = state.global_map[:, window[0]:window[1], window[2]:window[3]]
        ok = trav & (g[1] > cfg.obstacle_threshold)
        cells = np.argwhere(ok) + np.array([r0, c0])
        pts = self.grid.cell_to_world(cells)
        near = np.hypot(*(pts - np.asarray(xy)).T)
        keep = (near <= cfg.recovery_radius) & (near >= res)
        cells, pts = cells[keep], pts[keep]
        order = np.argsort(np.hypot(*(pts - np.asarray(goal_xy)).T))[:cfg.recovery_candidates]
        off = np.array([r0, c0])
        start = tuple(int(v) for v in here - off)
        for k in rng.permutation(order):
            path = astar(trav, start, tuple(int(v) for v in cells[k] - off))
            if path is not None:
                return pts[k], path + off
        return None

    def blocked_around(self, state: Any, xy: np.ndarray, half: int
                       ) -> tuple[np.ndarray, GridSpec]:
        """(blocked bool (2 half + 1, 2 half + 1), its GridSpec): the complement of the
        planning map (without a goal square) in a window centred on the agent's cell."""
        here = self.cell(xy)
        lo = np.maximum(here - half, 0)
        hi = np.minimum(here + half + 1, np.array(self.grid.shape))
        window = (int(lo[0]), int(hi[0]), int(lo[1]), int(hi[1]))
        trav = self.traversable(state, window, None)
        res = self.grid.resolution
        sub = GridSpec(x_min=self.grid.x_min + lo[1] * res, y_max=self.grid.y_max - lo[0] * res,
                       resolution=res, shape=trav.shape)
        return ~trav, sub
