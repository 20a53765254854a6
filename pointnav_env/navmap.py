"""Navigability: where the agent's body fits, its islands, geodesic distances and paths.

Built from the ``obstacle`` layer of :mod:`pointnav_env.topdown` (geometry 0.2-1.5 m above
the floor): a cell is navigable when it is free floor and no obstacle lies within the
agent's radius of its centre. Geodesic distances come from the fast marching method
(scikit-fmm, second order) on that grid: measured in ``experiments/bench_world.py`` against
8-connected Dijkstra (scipy csgraph), FMM is within ~1 % of the straight-line distance in
open space where Dijkstra's octile metric is up to 8 % long, at a similar cost.
"""

from __future__ import annotations

import math
from collections import OrderedDict
from dataclasses import dataclass

import cv2
import numpy as np

from pointnav_env.conventions import AGENT_HEIGHT, AGENT_RADIUS, GLOBAL_MAP_RESOLUTION, GridSpec
from pointnav_env.topdown import TopDownMaps, compute_topdown

_NEIGHBOURS = [(-1, -1), (-1, 0), (-1, 1), (0, -1), (0, 1), (1, -1), (1, 0), (1, 1)]


class UnreachableError(ValueError):
    """No navigable path joins the two points."""


@dataclass(frozen=True)
class Island:
    """A connected navigable region: label in :attr:`NavMap.islands`, area (m^2), and
    radius sqrt(area / pi) (m)."""

    label: int
    area: float

    @property
    def radius(self) -> float:
        return math.sqrt(self.area / math.pi)


class NavMap:
    """Navigable grid of a scene for an agent of ``agent_radius`` metres.

    Attributes:
        grid: the :class:`GridSpec` of every array here.
        topdown: the :class:`TopDownMaps` it was built from.
        navigable: (rows, cols) bool.
        islands: (rows, cols) int32, 0 off the navigable area, else the island label
            (8-connected components, labels sorted by decreasing area: 1 is the largest).
    """

    def __init__(self, topdown: TopDownMaps, agent_radius: float = AGENT_RADIUS,
                 cache_size: int = 64) -> None:
        if agent_radius < 0:
            raise ValueError(f"agent_radius must be >= 0, got {agent_radius}")
        self.topdown, self.grid, self.agent_radius = topdown, topdown.grid, float(agent_radius)
        free = topdown.free
        clearance = cv2.distanceTransform(np.pad(free, 1).astype(np.uint8), cv2.DIST_L2,
                                          cv2.DIST_MASK_PRECISE)[1:-1, 1:-1]
        # distance from a cell centre to the nearest blocked cell's edge, in metres
        self.clearance = (clearance - 0.5) * self.grid.resolution
        self.navigable = free & (self.clearance >= self.agent_radius)
        n, labels, stats, _ = cv2.connectedComponentsWithStats(
            self.navigable.astype(np.uint8), connectivity=8)
        order = np.argsort(-stats[1:, cv2.CC_STAT_AREA]) + 1
        relabel = np.zeros(n, np.int32)
        relabel[order] = np.arange(1, n)
        self.islands = relabel[labels]
        cell_area = self.grid.resolution ** 2
        self.island_list = [Island(i + 1, float(stats[order[i], cv2.CC_STAT_AREA]) * cell_area)
                            for i in range(n - 1)]
        self._fields: OrderedDict[tuple[int, int], np.ndarray] = OrderedDict()
        self._cache_size = cache_size

    @classmethod
    def from_mesh(cls, mesh, resolution: float = GLOBAL_MAP_RESOLUTION,
                  agent_radius: float = AGENT_RADIUS, floor_z: float | None = None,
                  margin: float = 0.5, agent_height: float = AGENT_HEIGHT) -> NavMap:
        """Compute the top-down layers of a world-frame mesh and the navigable grid for an
        agent of ``agent_radius`` and ``agent_height`` metres."""
        b = mesh.bounds
        grid = GridSpec.covering(b[0, :2], b[1, :2], resolution, margin)
        return cls(compute_topdown(mesh, grid, floor_z, body_height=agent_height), agent_radius)

    # --- point queries ----------------------------------------------------------------
    def _cell(self, xy) -> tuple[int, int]:
        r, c = self.grid.world_to_cell(np.asarray(xy, float)[:2])
        return int(r), int(c)

    def is_navigable(self, xy) -> bool:
        """Whether the world point (x, y) lies on a navigable cell."""
        return bool(self.navigable_at(np.asarray(xy, float)[None, :2])[0])

    def navigable_at(self, xy: np.ndarray) -> np.ndarray:
        """(N,) bool: whether each world point of (N, 2) [x, y] (m) lies on a navigable cell
        (points off the grid are not)."""
        rc = self.grid.world_to_cell(xy)
        inside = self.grid.contains(rc)
        out = np.zeros(len(rc), dtype=bool)
        out[inside] = self.navigable[rc[inside, 0], rc[inside, 1]]
        return out

    def island_of(self, xy) -> int:
        """Island label of the point (0 if not navigable)."""
        r, c = self._cell(xy)
        return int(self.islands[r, c]) if self.grid.contains(np.array([r, c])) else 0

    @property
    def navigable_area(self) -> float:
        """Navigable area, m^2."""
        return float(self.navigable.sum()) * self.grid.resolution ** 2

    def sample_navigable_point(self, rng: np.random.Generator, island: int | None = None
                               ) -> np.ndarray:
        """A uniformly random navigable point (x, y), jittered within its cell; restricted
        to one island if given."""
        mask = self.navigable if island is None else self.islands == island
        cells = np.flatnonzero(mask)
        if len(cells) == 0:
            raise ValueError("the scene has no navigable cell" if island is None
                             else f"island {island} does not exist")
        k = int(cells[rng.integers(len(cells))])
        rc = np.array(divmod(k, self.grid.shape[1]), float)
        return self.grid.cell_to_world(rc + rng.uniform(-0.45, 0.45, 2))

    # --- geodesics --------------------------------------------------------------------
    def distance_field(self, goal_xy) -> np.ndarray:
        """(rows, cols) float64 geodesic distance (m) from every cell centre to the goal
        point through navigable cells; ``inf`` where unreachable. Cached per goal cell."""
        import skfmm

        key = self._cell(goal_xy)
        goal = np.asarray(goal_xy, float)[:2]
        cached = self._fields.get((key, tuple(np.round(goal, 4))))
        if cached is not None:
            self._fields.move_to_end((key, tuple(np.round(goal, 4))))
            return cached
        field = np.full(self.grid.shape, np.inf)
        if self.grid.contains(np.array(key)) and self.navigable[key]:
            rows, cols = self.grid.shape
            res = self.grid.resolution
            centres_x = self.grid.x_min + (np.arange(cols) + 0.5) * res
            centres_y = self.grid.y_max - (np.arange(rows) + 0.5) * res
            dx = centres_x[None, :] - goal[0]
            dy = centres_y[:, None] - goal[1]
            r0 = 0.75 * res
            phi = np.ma.MaskedArray(np.hypot(dx, dy) - r0,
                                    mask=~(self.islands == self.islands[key]))
            d = skfmm.distance(phi, dx=res, order=2)
            field = np.where(np.ma.getmaskarray(d), np.inf, np.ma.getdata(d) + r0)
            near = np.hypot(dx, dy) <= 1.5 * res
            field[near & (self.islands == self.islands[key])] = np.hypot(dx, dy)[
                near & (self.islands == self.islands[key])
            ]
        self._fields[(key, tuple(np.round(goal, 4)))] = field
        if len(self._fields) > self._cache_size:
            self._fields.popitem(last=False)
        return field

    def geodesic_distance(self, a_xy, b_xy) -> float:
        """Geodesic distance (m) from a to b; ``inf`` if not connected or off the map."""
        field = self.distance_field(b_xy)
        return self._sample(field, a_xy)

    def _sample(self, field: np.ndarray, xy) -> float:
        """Bilinear interpolation of a distance field at a world point over finite cells."""
        rc = self.grid.world_to_cell(np.asarray(xy, float)[:2])
        if not self.grid.contains(rc) or not np.isfinite(field[rc[0], rc[1]]):
            return math.inf
        u = (np.asarray(xy[0]) - self.grid.x_min) / self.grid.resolution - 0.5
        v = (self.grid.y_max - np.asarray(xy[1])) / self.grid.resolution - 0.5
        c0, r0 = int(math.floor(u)), int(math.floor(v))
        acc, wsum = 0.0, 0.0
        for dr, dc in ((0, 0), (0, 1), (1, 0), (1, 1)):
            r, c = r0 + dr, c0 + dc
            if 0 <= r < field.shape[0] and 0 <= c < field.shape[1] and np.isfinite(field[r, c]):
                w = (1 - abs(v - r)) * (1 - abs(u - c))
                acc += w * field[r, c]
                wsum += w
        return float(acc / wsum) if wsum > 1e-9 else float(field[rc[0], rc[1]])

    def shortest_path(self, a_xy, b_xy) -> np.ndarray:
        """World points (K, 2) from a to b along the geodesic: steepest descent on the
        distance field, then shortened wherever a straight line stays navigable.

        Raises :class:`UnreachableError` if b cannot be reached from a."""
        field = self.distance_field(b_xy)
        r, c = self._cell(a_xy)
        if not self.grid.contains(np.array([r, c])) or not np.isfinite(field[r, c]):
            raise UnreachableError(
                f"no navigable path from {tuple(np.round(a_xy, 3))} to {tuple(np.round(b_xy, 3))}"
            )
        cells = [(r, c)]
        goal_cell = self._cell(b_xy)
        for _ in range(field.size):
            if (r, c) == goal_cell:
                break
            best, nxt = field[r, c], None
            for dr, dc in _NEIGHBOURS:
                rr, cc = r + dr, c + dc
                if 0 <= rr < field.shape[0] and 0 <= cc < field.shape[1] and field[rr, cc] < best:
                    best, nxt = field[rr, cc], (rr, cc)
            if nxt is None:
                break
            r, c = nxt
            cells.append(nxt)
        pts = self.grid.cell_to_world(np.array(cells, float))
        pts = np.vstack([np.asarray(a_xy, float)[:2], pts[1:-1], np.asarray(b_xy, float)[:2]])
        return self._string_pull(pts)

    def line_navigable(self, a_xy, b_xy) -> bool:
        """Whether every cell on the straight segment a-b is navigable."""
        a, b = np.asarray(a_xy, float)[:2], np.asarray(b_xy, float)[:2]
        n = max(2, int(np.linalg.norm(b - a) / (0.5 * self.grid.resolution)) + 2)
        pts = a + np.linspace(0, 1, n)[:, None] * (b - a)
        rc = self.grid.world_to_cell(pts)
        if not self.grid.contains(rc).all():
            return False
        return bool(self.navigable[rc[:, 0], rc[:, 1]].all())

    def _string_pull(self, pts: np.ndarray) -> np.ndarray:
        """Greedy shortcutting: from each kept point, go to the farthest later point that
        is still in straight-line reach (forward scan with doubling steps)."""
        out, i, n = [pts[0]], 0, len(pts)
        while i < n - 1:
            j, step = i + 1, 1
            while True:  # grow the step while the shortcut stays navigable
                k = min(j + step, n - 1)
                if k == j or not self.line_navigable(pts[i], pts[k]):
                    if step == 1:
                        break
                    step //= 2
                    continue
                j, step = k, step * 2
            out.append(pts[j])
            i = j
        return np.array(out)
