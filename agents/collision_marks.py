"""OccAnt's collision marks: the patch of global-map cells a forward step that collided
blocks, just ahead of the agent's body."""

from __future__ import annotations

import numpy as np

from pointnav_env import se2


def collision_patch_cells(grid, pose: np.ndarray, width: int, length: int,
                          agent_radius: float) -> np.ndarray:
    """(K, 2) global cells of a ``length`` x ``width`` collision patch just ahead of the
    agent at ``pose`` (centred on its heading, the first row one cell beyond its radius),
    clipped to the grid."""
    r = grid.resolution
    fwd = agent_radius + (np.arange(length) + 1.0) * r
    lat = (np.arange(width) - (width - 1) / 2) * r
    f, l = np.meshgrid(fwd, lat, indexing="ij")
    pts = se2.from_frame(pose, np.stack([f, l], -1)).reshape(-1, 2)
    cells = grid.world_to_cell(pts)
    return cells[grid.contains(cells)]


def mark_collision_patch(collisions: np.ndarray, grid, pose: np.ndarray, width: int,
                         length: int, agent_radius: float) -> None:
    """Mark :func:`collision_patch_cells` in the bool ``collisions`` grid, in place."""
    cells = collision_patch_cells(grid, pose, width, length, agent_radius)
    collisions[cells[:, 0], cells[:, 1]] = True
