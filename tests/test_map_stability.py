"""Near-field map stability counts (agents.map_stability) on hand-made global maps."""

from __future__ import annotations

import numpy as np

from agents.global_map import GlobalMapConfig, global_grid
from agents.map_stability import disk_window, near_field, summarise

CFG = GlobalMapConfig(size=41)  # 2.05 m a side at 5 cm


def _map(obstacle: np.ndarray, explored: np.ndarray) -> np.ndarray:
    return np.stack([obstacle.astype(np.float32), explored.astype(np.float32)])


def test_disk_window_holds_the_cells_within_the_radius():
    win, disk = disk_window(CFG, (0.0, 0.0), 0.5)
    grid = global_grid(CFG)
    rows, cols = np.mgrid[win[0], win[1]]
    xy = grid.cell_to_world(np.stack([rows, cols], -1))
    assert np.array_equal(disk, np.hypot(xy[..., 0], xy[..., 1]) <= 0.5)
    # 5 cm cells: about pi r^2 / 0.0025 of them
    assert abs(disk.sum() - np.pi * 0.25 / 0.0025) < 12


def test_counts_flips_false_free_and_false_obstacles():
    n = CFG.size
    explored = np.ones((n, n), bool)
    ref_obs = np.zeros((n, n), bool)
    ref_obs[20, 18:23] = True            # a 5-cell wall through the agent's disk
    mine = ref_obs.copy()
    mine[20, 18:20] = False              # two of its cells called free
    mine[15, 20] = True                  # one free cell called obstacle
    ref = _map(ref_obs, explored)
    first, obst = near_field(_map(mine, explored), None, ref, CFG, (0.0, 0.0), 0.5)
    assert (first.flips, first.false_free, first.false_obstacle) == (0, 2, 1)
    assert first.ref_obstacle == 5 and first.ref_free == first.cells - 5
    moved = mine.copy()
    moved[20, 18] = True                 # one cell flips back, one far away does not count
    moved[0, 0] = True
    second, _ = near_field(_map(moved, explored), obst, ref, CFG, (0.0, 0.0), 0.5)
    assert second.flips == 1 and second.false_free == 1
    unexplored = _map(mine, np.zeros((n, n), bool))  # nothing explored: nothing called free
    third, _ = near_field(unexplored, None, ref, CFG, (0.0, 0.0), 0.5)
    assert third.false_free == 0 and third.false_obstacle == 0
    s = summarise([first, second])
    assert s["flip_rate"] == 1 / (first.cells + second.cells)
    assert s["false_free_rate"] == 3 / 10 and s["steps_with_flips"] == 0.5
