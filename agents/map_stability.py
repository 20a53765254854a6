"""How steady and how right a registered global map is next to the agent, step by step.

The navigator plans on :func:`agents.global_map.obstacle_mask` of its global map. Near the
agent that mask decides the next few actions: if it flips from step to step the plan flips
with it, and an obstacle that the map calls free is walked into. For one step, inside a disk
of ``radius`` metres around the agent (global-map cells, episode-start frame):

* ``flips``: cells whose obstacle bit differs from the previous step's (either way);
* ``false_free``: cells the map has explored and calls free that the reference map (the
  oracle mapper's, registered the same way) calls obstacle;
* ``false_obstacle``: cells the map calls obstacle that the reference calls explored free;
* ``cells``: the disk's cells, ``ref_obstacle`` / ``ref_free`` the reference's counts there.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from agents.global_map import GlobalMapConfig, explored_cells, global_grid, obstacle_mask


@dataclass(frozen=True)
class NearField:
    """Counts of one step (see the module docstring)."""

    cells: int
    flips: int
    false_free: int
    false_obstacle: int
    ref_obstacle: int
    ref_free: int


def disk_window(cfg: GlobalMapConfig, xy: tuple[float, float], radius: float
                ) -> tuple[tuple[slice, slice], np.ndarray]:
    """The global-map window around ``xy`` (m, episode-start frame) and the bool mask of its
    cells whose centres lie within ``radius`` m of it."""
    grid = global_grid(cfg)
    r, c = grid.world_to_cell(np.array([xy], float))[0]
    k = int(np.ceil(radius / cfg.resolution))
    r0, r1 = max(0, int(r) - k), min(cfg.size, int(r) + k + 1)
    c0, c1 = max(0, int(c) - k), min(cfg.size, int(c) + k + 1)
    rows, cols = np.mgrid[r0:r1, c0:c1]
    centres = grid.cell_to_world(np.stack([rows.ravel(), cols.ravel()], 1))
    inside = (np.hypot(centres[:, 0] - xy[0], centres[:, 1] - xy[1]) <= radius)
    return (slice(r0, r1), slice(c0, c1)), inside.reshape(rows.shape)


def near_field(global_map: np.ndarray, previous_obstacles: np.ndarray | None,
               reference_map: np.ndarray, cfg: GlobalMapConfig, xy: tuple[float, float],
               radius: float = 1.0, threshold: float = 0.6) -> tuple[NearField, np.ndarray]:
    """This step's :class:`NearField` counts and the map's whole obstacle mask (size, size)
    bool, to pass back as ``previous_obstacles`` next step (None on the first step: no
    flips)."""
    obstacles = obstacle_mask(global_map, threshold)
    win, disk = disk_window(cfg, xy, radius)
    mine = obstacles[win]
    free = explored_cells(global_map[:, win[0], win[1]], threshold) & ~mine
    ref_obs = obstacle_mask(reference_map[:, win[0], win[1]], threshold)
    ref_free = explored_cells(reference_map[:, win[0], win[1]], threshold) & ~ref_obs
    flips = 0 if previous_obstacles is None else int((disk & (mine ^ previous_obstacles[win]))
                                                       .sum())
    counts = NearField(int(disk.sum()), flips, int((disk & free & ref_obs).sum()),
                       int((disk & mine & ref_free).sum()), int((disk & ref_obs).sum()),
                       int((disk & ref_free).sum()))
    return counts, obstacles


def summarise(steps: list[NearField]) -> dict[str, float]:
    """Rates over steps: ``flip_rate`` (flipped / disk cells, per step), ``false_free_rate``
    (false free / reference obstacle cells) and ``false_obstacle_rate`` (false obstacle /
    reference free cells), pooled over the steps; and the step count."""
    a = np.array([[s.cells, s.flips, s.false_free, s.false_obstacle, s.ref_obstacle,
                   s.ref_free] for s in steps], float).reshape(-1, 6)
    tot = a.sum(0)
    return {"steps": len(steps), "flip_rate": float(tot[1] / max(tot[0], 1)),
            "false_free_rate": float(tot[2] / max(tot[4], 1)),
            "false_obstacle_rate": float(tot[3] / max(tot[5], 1)),
            "steps_with_flips": float((a[:, 1] > 0).mean()) if len(a) else float("nan")}
