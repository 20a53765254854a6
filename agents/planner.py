"""The navigator's use of the planner: plan on a window of the global map, turn a path into
a local goal, detect a blocked local goal, and pick a recovery goal when planning fails.

Plans are cheapest paths on the clearance costmap (:mod:`agents.costmap`): cells within
``block_cells`` of an obstacle or collision cell are blocked, costs rise toward obstacles up
to ``radius_cells``, so paths centre themselves in tight gaps and keep clear in the open.

A* runs on the window spanned by the agent, the goal and every explored cell, grown by
``margin`` metres (clipped to the map), not on the whole 961 x 961 map: unknown cells count
as free, so a path leaving that window through unknown space would only be longer, and the
search stays small.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any

import numpy as np

from agents.astar import GOAL_FREE_RADIUS_CELLS
from agents.costmap import astar_cost, clearance_costmap
from agents.global_map import explored_cells, obstacle_mask
from pointnav_env.conventions import GridSpec


@dataclass(frozen=True)
class PlanConfig:
    """Planning-map and A* rules. Chosen on ``train`` houses (docs/design.md, "The agent")."""

    obstacle_threshold: float = 0.6   # obstacle = P(occ|exp) > t and P(exp) > t
    # clearance costmap (agents.costmap), cells of 0.05 m: blocked within 2 cells (0.1 m, the
    # body radius), costlier up to 4.5 cells (0.225 m), at most 1 + weight per cell right at
    # the blocked margin; when that finds no path (a pocket the agent walked into, a gap the
    # max-pooled map narrowed), once more blocked within ``last_resort_block_cells`` only
    block_cells: float = 2.0
    last_resort_block_cells: float = 1.0
    # unknown cells (P(explored) <= obstacle_threshold) cost this much more than free ones:
    # unknown still counts as free (OccAnt), but of two ways the one through mapped space wins
    unknown_extra_cost: float = 1.0
    radius_cells: float = 4.5
    clearance_weight: float = 4.0
    margin: float = 3.0               # m around the agent-goal box
    # local goal: the farthest path point up to ``local_goal_max`` m away that the agent sees
    # in a straight line over cells of cost <= ``sight_max_cost`` (3 cells, 0.15 m, from
    # obstacles), at least the navigator's local_goal_distance along the path;
    # 0 = always local_goal_distance along the path (OccAnt's rule)
    local_goal_max: float = 1.0
    sight_max_cost: float = 2.0
    body_cells: float = 2.0           # the body radius in cells: "blocked" for local policies
    recovery_radius: float = 0.5      # m, recovery goals lie within this of the agent ...
    recovery_min_distance: float = 0.2  # m, ... and at least this far (not under its nose)
    recovery_candidates: int = 10


def _segment_clear(trav: np.ndarray, a: np.ndarray, b: np.ndarray) -> bool:
    """Whether every cell the straight segment between cells ``a`` and ``b`` (row, col)
    passes is traversable (sampled every 1/4 cell; cells outside ``trav`` count as blocked),
    except the cells next to ``a`` (the agent may stand inside a dilated margin)."""
    n = int(np.ceil(4 * np.abs(np.asarray(b) - np.asarray(a)).max())) + 1
    t = np.linspace(0.0, 1.0, n)[:, None]
    rc = np.rint(np.asarray(a, float)
                 + t * (np.asarray(b, float) - np.asarray(a, float))).astype(int)
    rc = rc[np.abs(rc - np.asarray(a)).max(axis=1) > 1]
    inside = ((rc >= 0) & (rc < np.array(trav.shape))).all(axis=1)
    return bool(inside.all() and trav[rc[:, 0], rc[:, 1]].all())


class Planner:
    """Plans for a :class:`agents.navigator.NavigatorState` on ``grid``."""

    def __init__(self, grid: GridSpec, config: PlanConfig | None = None) -> None:
        self.grid, self.config = grid, config or PlanConfig()
        # (traversable window, its (row, col) offset) of the last successful plan
        self.last_traversable: tuple[np.ndarray, np.ndarray] | None = None
        # (mapper obstacle cells, collision cells) in the window of the last plan
        self.last_cells: tuple[int, int] = (0, 0)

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

    def costmap(self, state: Any, window: tuple[int, int, int, int],
                goal_cell: np.ndarray | None, block_cells: float | None = None,
                use_map: bool = True) -> np.ndarray:
        """The clearance costmap (float32, ``inf`` = blocked) on a window (r0, r1, c0, c1):
        mapped obstacles (OccAnt, ECCV 2020: P(occ) > t and P(exp) > t; unknown is free)
        and collision cells push costs up, visited cells cost 1, the goal square is free.
        ``use_map=False`` leaves the mapper's obstacles out (collision marks only)."""
        r0, r1, c0, c1 = window
        cfg = self.config
        obstacles = obstacle_mask(state.global_map[:, r0:r1, c0:c1], cfg.obstacle_threshold)
        if not use_map:
            obstacles = np.zeros_like(obstacles)
        goal = None if goal_cell is None else (int(goal_cell[0] - r0), int(goal_cell[1] - c0))
        unknown = ~explored_cells(state.global_map[:, r0:r1, c0:c1], cfg.obstacle_threshold)
        return clearance_costmap(obstacles, state.visited[r0:r1, c0:c1],
                                 state.collisions[r0:r1, c0:c1], goal, GOAL_FREE_RADIUS_CELLS,
                                 cfg.block_cells if block_cells is None else block_cells,
                                 cfg.radius_cells, cfg.clearance_weight, unknown,
                                 cfg.unknown_extra_cost)

    def traversable(self, state: Any, window: tuple[int, int, int, int],
                    goal_cell: np.ndarray | None, block_cells: float | None = None) -> np.ndarray:
        """Bool: where the costmap is finite (blocked within ``block_cells``)."""
        return np.isfinite(self.costmap(state, window, goal_cell, block_cells))

    def plan(self, state: Any, xy: np.ndarray, goal_xy: np.ndarray, use_map: bool = True
             ) -> np.ndarray | None:
        """Cheapest path (K, 2) of global cells from the agent to the goal on the costmap,
        or None. ``use_map=False`` plans on the collision marks alone (to measure what the
        mapper changes)."""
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
        cost = self.costmap(state, window, goal, use_map=use_map)
        path = astar_cost(cost, s, g)
        if path is None and self.config.last_resort_block_cells < self.config.block_cells:
            cost = self.costmap(state, window, goal, self.config.last_resort_block_cells, use_map)
            path = astar_cost(cost, s, g)
        if not use_map:
            return None if path is None else path + off
        self.last_cells = (int(obstacle_mask(state.global_map[:, window[0]:window[1],
                                                             window[2]:window[3]],
                                             self.config.obstacle_threshold).sum()),
                           int(state.collisions[window[0]:window[1], window[2]:window[3]].sum()))
        self.last_traversable = None if path is None else (cost <= self.config.sight_max_cost, off)
        return None if path is None else path + off

    def local_goal(self, path: np.ndarray, xy: np.ndarray, distance: float,
                   goal_xy: np.ndarray, line_of_sight: bool = True) -> np.ndarray:
        """The local goal on ``path`` (K, 2 global cells): the first path point at least
        ``distance`` m from the agent (the goal itself when the path ends sooner), or, with
        ``local_goal_max`` > 0, the farthest point up to that distance whose straight segment
        from the agent crosses only traversable cells of the last plan's map
        (``line_of_sight=False``: always the first rule)."""
        pts = self.grid.cell_to_world(path)
        d = np.hypot(*(pts - np.asarray(xy)).T)
        far = np.nonzero(d >= distance)[0]
        if len(far) == 0:
            return np.asarray(goal_xy, float)
        k = int(far[0])
        if line_of_sight and self.config.local_goal_max > 0 and self.last_traversable is not None:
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
        ``block_cells`` of an obstacle, and not visited."""
        here = self.cell(xy)
        k = int(np.ceil(self.config.block_cells)) + 1
        lo = np.maximum(here - k, 0)
        hi = np.minimum(here + k + 1, np.array(self.grid.shape))
        window = (int(lo[0]), int(hi[0]), int(lo[1]), int(hi[1]))
        trav = self.traversable(state, window, None)
        return not bool(trav[here[0] - lo[0], here[1] - lo[1]])

    def segment_blocked(self, state: Any, xy: np.ndarray, target: np.ndarray) -> bool:
        """Whether the straight way from ``xy`` to ``target`` (start frame, m) now crosses a
        blocked cell (checked every step: the map grows as the agent turns, and a local goal
        chosen in sight may no longer be)."""
        a, b = self.cell(xy), self.cell(target)
        k = int(np.ceil(self.config.block_cells)) + 1
        lo = np.maximum(np.minimum(a, b) - k, 0)
        hi = np.minimum(np.maximum(a, b) + k + 1, np.array(self.grid.shape))
        window = (int(lo[0]), int(hi[0]), int(lo[1]), int(hi[1]))
        trav = self.traversable(state, window, None)
        return not _segment_clear(trav, a - lo, b - lo)

    def path_blocked(self, state: Any, path: np.ndarray, xy: np.ndarray, radius_cells: int = 8
                     ) -> bool:
        """Whether a path (K, 2) of global cells crosses a cell that is now blocked within
        ``radius_cells`` of the agent's cell."""
        here = self.cell(xy)
        near = path[np.abs(path - here).max(axis=1) <= radius_cells]
        if len(near) == 0:
            return False
        k = int(np.ceil(self.config.block_cells)) + 1
        lo = np.maximum(near.min(axis=0) - k, 0)
        hi = np.minimum(near.max(axis=0) + k + 1, np.array(self.grid.shape))
        window = (int(lo[0]), int(hi[0]), int(lo[1]), int(hi[1]))
        trav = self.traversable(state, window, None)
        # the agent's own cell may sit inside a fresh patch's dilation: only cells ahead count
        ahead = near[np.abs(near - here).max(axis=1) >= 1]
        return (bool((~trav[ahead[:, 0] - lo[0], ahead[:, 1] - lo[1]]).any()) if len(ahead)
                else False)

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
        cost = self.costmap(state, window, None)
        g = state.global_map[:, window[0]:window[1], window[2]:window[3]]
        ok = np.isfinite(cost) & (g[1] > cfg.obstacle_threshold)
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
            path = astar_cost(cost, start, tuple(int(v) for v in cells[k] - off))
            if path is not None:
                return pts[k], path + off
        return None

    def blocked_around(self, state: Any, xy: np.ndarray, half: int
                       ) -> tuple[np.ndarray, GridSpec]:
        """(blocked bool (2 half + 1, 2 half + 1), its GridSpec): cells within the body radius
        (``body_cells``) of an obstacle or collision cell, as the waypoint env's
        non-navigable cells that local policies are trained on, in a window centred on the
        agent's cell."""
        here = self.cell(xy)
        lo = np.maximum(here - half, 0)
        hi = np.minimum(here + half + 1, np.array(self.grid.shape))
        window = (int(lo[0]), int(hi[0]), int(lo[1]), int(hi[1]))
        trav = self.traversable(state, window, None, self.config.body_cells)
        res = self.grid.resolution
        sub = GridSpec(x_min=self.grid.x_min + lo[1] * res, y_max=self.grid.y_max - lo[0] * res,
                       resolution=res, shape=trav.shape)
        return ~trav, sub
