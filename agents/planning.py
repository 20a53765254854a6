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

from agents.planner import GOAL_FREE_RADIUS_CELLS, astar, build_planning_map, path_length
from pointnav_env.conventions import GridSpec


@dataclass(frozen=True)
class PlanConfig:
    """Planning-map and A* rules. Chosen on ``train`` houses (README, "The agent")."""

    obstacle_threshold: float = 0.6   # obstacle = P(occ|exp) > t and P(exp) > t
    # clearance: plan with obstacles dilated by ``dilate_cells`` (3 cells = 0.15 m, so path
    # cells keep the 0.1 m body clear of the 5 cm obstacle cells); fall back to
    # ``fallback_dilate_cells`` when that finds no path or one at least
    # ``fallback_extra_length`` m longer (a doorway that only the thinner margin opens)
    dilate_cells: int = 3
    fallback_dilate_cells: int = 2
    fallback_extra_length: float = 1.0  # m
    # when neither finds a path (a pocket the agent walked into), a last try with this one
    last_resort_dilate_cells: int = 1
    goal_clear_cells: int = 5         # half-size of the undilated square at the goal (11 x 11)
    margin: float = 3.0               # m around the agent-goal box
    # local goal: the farthest path point up to ``local_goal_max`` m away that the agent sees
    # in a straight line on the planning map (at least the navigator's local_goal_distance);
    # 0 = always local_goal_distance along the path (OccAnt's rule)
    local_goal_max: float = 1.0
    recovery_radius: float = 0.5      # m, recovery goals lie within this of the agent ...
    recovery_min_distance: float = 0.2  # m, ... and at least this far (not under its nose)
    recovery_candidates: int = 10


def obstacle_mask(global_map: np.ndarray, threshold: float) -> np.ndarray:
    """(2, H, W) map channels -> bool (H, W): P(occ | explored) > t and P(explored) > t."""
    return (global_map[0] > threshold) & (global_map[1] > threshold)


def _segment_clear(trav: np.ndarray, a: np.ndarray, b: np.ndarray) -> bool:
    """Whether every cell the straight segment between cells ``a`` and ``b`` (row, col)
    passes is traversable (sampled every 1/4 cell; cells outside ``trav`` count as blocked),
    except the cells next to ``a`` (the agent may stand inside a dilated margin)."""
    n = int(np.ceil(4 * np.abs(np.asarray(b) - np.asarray(a)).max())) + 1
    t = np.linspace(0.0, 1.0, n)[:, None]
    rc = np.rint(np.asarray(a, float) + t * (np.asarray(b, float) - np.asarray(a, float))).astype(int)
    rc = rc[np.abs(rc - np.asarray(a)).max(axis=1) > 1]
    inside = ((rc >= 0) & (rc < np.array(trav.shape))).all(axis=1)
    return bool(inside.all() and trav[rc[:, 0], rc[:, 1]].all())


class Planner:
    """Plans for a :class:`agents.navigator.NavigatorState` on ``grid``."""

    def __init__(self, grid: GridSpec, config: PlanConfig | None = None) -> None:
        self.grid, self.config = grid, config or PlanConfig()
        # (traversable window, its (row, col) offset) of the last successful plan
        self.last_traversable: tuple[np.ndarray, np.ndarray] | None = None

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
                    goal_cell: np.ndarray | None, dilate_cells: int | None = None) -> np.ndarray:
        """The planning map (REFERENCE section 5) on a window (r0, r1, c0, c1), obstacles
        dilated by ``dilate_cells`` (default ``config.dilate_cells``)."""
        r0, r1, c0, c1 = window
        obstacles = obstacle_mask(state.global_map[:, r0:r1, c0:c1], self.config.obstacle_threshold)
        collisions = state.collisions[r0:r1, c0:c1]
        goal = None if goal_cell is None else (int(goal_cell[0] - r0), int(goal_cell[1] - c0))
        d = self.config.dilate_cells if dilate_cells is None else dilate_cells
        # collision cells are obstacles the agent touched: dilated by its radius like the
        # mapped ones (so paths keep clear of them), then kept blocked even where visited
        return build_planning_map(obstacles | collisions, state.visited[r0:r1, c0:c1],
                                  collisions, goal, GOAL_FREE_RADIUS_CELLS, d,
                                  self.config.goal_clear_cells)

    def plan(self, state: Any, xy: np.ndarray, goal_xy: np.ndarray) -> np.ndarray | None:
        """A* path (K, 2) of global cells from the agent to the goal, or None: with the full
        clearance, or the fallback clearance when that one is blocked or
        ``fallback_extra_length`` m shorter."""
        cfg = self.config
        start, goal = self.cell(xy), self.cell(goal_xy)
        lo, hi = np.minimum(start, goal), np.maximum(start, goal)
        rows = np.flatnonzero(state.global_map[1].any(axis=1))
        if len(rows):
            cols = np.flatnonzero(state.global_map[1][rows[0]:rows[-1] + 1].any(axis=0))
            lo = np.minimum(lo, [rows[0], cols[0]])
            hi = np.maximum(hi, [rows[-1], cols[-1]])
        window = self._window(lo, hi)
        off = np.array([window[0], window[2]])
        s, g = tuple(int(v) for v in start - off), tuple(int(v) for v in goal - off)
        res = self.grid.resolution
        best, best_trav = None, None
        for d in dict.fromkeys((cfg.dilate_cells, cfg.fallback_dilate_cells,
                                cfg.last_resort_dilate_cells)):
            if best is not None and d == cfg.last_resort_dilate_cells:
                break  # the last resort only when nothing else found a path
            trav = self.traversable(state, window, goal, d)
            path = astar(trav, s, g)
            if path is None:
                continue
            if best is None or (path_length(best) - path_length(path)) * res >= cfg.fallback_extra_length:
                best, best_trav = path, trav
        self.last_traversable = None if best is None else (best_trav, off)
        return None if best is None else best + off

    def local_goal(self, path: np.ndarray, xy: np.ndarray, distance: float,
                   goal_xy: np.ndarray) -> np.ndarray:
        """The local goal on ``path`` (K, 2 global cells): the first path point at least
        ``distance`` m from the agent (the goal itself when the path ends sooner), or, with
        ``local_goal_max`` > 0, the farthest point up to that distance whose straight segment
        from the agent crosses only traversable cells of the last plan's map."""
        pts = self.grid.cell_to_world(path)
        d = np.hypot(*(pts - np.asarray(xy)).T)
        far = np.nonzero(d >= distance)[0]
        if len(far) == 0:
            return np.asarray(goal_xy, float)
        k = int(far[0])
        if self.config.local_goal_max > 0 and self.last_traversable is not None:
            trav, off = self.last_traversable
            start = self.cell(xy) - off
            for j in range(k + 1, len(path)):
                if d[j] > self.config.local_goal_max:
                    break
                if not _segment_clear(trav, start, path[j] - off):
                    break
                k = j
            if k == len(path) - 1:
                return np.asarray(goal_xy, float)
        return pts[k]

    def is_blocked(self, state: Any, xy: np.ndarray) -> bool:
        """Whether the cell of ``xy`` is no longer traversable: a collision cell, or within
        the fallback clearance of an obstacle, and not visited."""
        here = self.cell(xy)
        k = self.config.fallback_dilate_cells + 1
        lo = np.maximum(here - k, 0)
        hi = np.minimum(here + k + 1, np.array(self.grid.shape))
        window = (int(lo[0]), int(hi[0]), int(lo[1]), int(hi[1]))
        trav = self.traversable(state, window, None, self.config.fallback_dilate_cells)
        return not bool(trav[here[0] - lo[0], here[1] - lo[1]])

    def path_blocked(self, state: Any, path: np.ndarray, xy: np.ndarray, radius_cells: int = 8
                     ) -> bool:
        """Whether a path (K, 2) of global cells crosses a cell that is no longer traversable
        (fallback clearance) within ``radius_cells`` of the agent's cell."""
        here = self.cell(xy)
        near = path[np.abs(path - here).max(axis=1) <= radius_cells]
        if len(near) == 0:
            return False
        lo = np.maximum(near.min(axis=0) - self.config.fallback_dilate_cells - 1, 0)
        hi = np.minimum(near.max(axis=0) + self.config.fallback_dilate_cells + 2,
                        np.array(self.grid.shape))
        window = (int(lo[0]), int(hi[0]), int(lo[1]), int(hi[1]))
        trav = self.traversable(state, window, None, self.config.fallback_dilate_cells)
        # the agent's own cell may sit inside a fresh patch's dilation: only cells ahead count
        ahead = near[np.abs(near - here).max(axis=1) >= 1]
        return bool((~trav[ahead[:, 0] - lo[0], ahead[:, 1] - lo[1]]).any()) if len(ahead) else False

    def recovery_goal(self, state: Any, xy: np.ndarray, goal_xy: np.ndarray,
                      rng: np.random.Generator, away_from: float | None = None
                      ) -> tuple[np.ndarray, np.ndarray] | None:
        """(local goal, path) to a free explored cell ``recovery_min_distance`` to
        ``recovery_radius`` m from the agent, at random among the ``recovery_candidates``
        closest to the goal, that the planning map lets it reach; None when there is none.

        ``away_from`` (rad, start frame): keep only cells whose bearing from the agent is more
        than 90 deg from it (the escape from a collision backs away from the collided heading).
        """
        cfg = self.config
        here = self.cell(xy)
        window = self._window(here, here)
        r0, _, c0, _ = window
        trav = self.traversable(state, window, None, cfg.fallback_dilate_cells)
        g = state.global_map[:, window[0]:window[1], window[2]:window[3]]
        ok = trav & (g[1] > cfg.obstacle_threshold)
        cells = np.argwhere(ok) + np.array([r0, c0])
        pts = self.grid.cell_to_world(cells)
        d = pts - np.asarray(xy, float)
        near = np.hypot(*d.T)
        keep = (near <= cfg.recovery_radius) & (near >= cfg.recovery_min_distance)
        if away_from is not None:
            keep &= np.cos(np.arctan2(d[:, 1], d[:, 0]) - away_from) < 0.0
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
