"""A fast whole-house reachability check for the generator: which rooms an agent of a given
radius cannot reach from the largest walkable region.

Obstacles are the convex top-down hulls of every object reaching into the body band
(0.2-1.5 m above the floor), rasterised at 5 cm: conservative (a table's hull covers its
legs' gaps, as the body band's tabletop does anyway). The env's navigability map, computed
from the true geometry, only ever finds more room than this.
"""

from __future__ import annotations

import cv2
import numpy as np

from pointnav_env.conventions import AGENT_HEIGHT
from pointnav_env.scenes.scene import Room, SceneObject

CELL = 0.05  # m
BODY_LOW = 0.2  # m, the body band's floor (topdown's band)
NOT_OBSTACLES = ("floor", "ceiling", "door_frame", "rug")


def obstacle_raster(objects: list[SceneObject], bounds: np.ndarray
                    ) -> tuple[np.ndarray, np.ndarray]:
    """(H, W) bool of cells under an obstacle hull, and the raster's origin (x0, y1): cell
    (row, col) covers x0 + col * CELL, y1 - row * CELL. ``bounds`` (2, 2) [[x, y] min, max]."""
    x0, y0 = bounds[0] - 0.2
    x1, y1 = bounds[1] + 0.2
    shape = (int(np.ceil((y1 - y0) / CELL)), int(np.ceil((x1 - x0) / CELL)))
    occ = np.zeros(shape, np.uint8)
    for o in objects:
        if o.category in NOT_OBSTACLES:
            continue
        v = np.asarray(o.mesh.vertices)
        if v[:, 2].max() < BODY_LOW or v[:, 2].min() > AGENT_HEIGHT:
            continue
        px = np.column_stack([(v[:, 0] - x0) / CELL, (y1 - v[:, 1]) / CELL]).astype(np.float32)
        hull = cv2.convexHull(px)
        cv2.fillConvexPoly(occ, np.round(hull).astype(np.int32), 1)
    return occ.astype(bool), np.array([x0, y1])


def unreachable_rooms(objects: list[SceneObject], rooms: list[Room], agent_radius: float,
                      margin: float) -> list[str]:
    """Names of the rooms with no walkable cell (clear of obstacles by ``agent_radius`` +
    ``margin`` metres) in the walkable region that covers most of the rooms' floor."""
    lo = np.array([[r.x0, r.y0] for r in rooms]).min(0)
    hi = np.array([[r.x1, r.y1] for r in rooms]).max(0)
    occ, (x0, y1) = obstacle_raster(objects, np.stack([lo, hi]))
    inside = np.zeros(occ.shape, bool)
    for r in rooms:
        inside[_cells(r, x0, y1, occ.shape)] = True
    free = (~occ).astype(np.uint8)  # walls are obstacles: doorways join the rooms
    dist = cv2.distanceTransform(np.pad(free, 1), cv2.DIST_L2, 5)[1:-1, 1:-1] * CELL
    walk = dist > agent_radius + margin
    n, labels = cv2.connectedComponents(walk.astype(np.uint8), connectivity=8)
    if n <= 1:
        return [r.name for r in rooms]
    # the main region: most walkable cells inside rooms (the outside is no room)
    main = 1 + int(np.argmax(np.bincount(labels[inside], minlength=n)[1:]))
    return [r.name for r in rooms if not (labels[_cells(r, x0, y1, occ.shape)] == main).any()]


def _cells(r: Room, x0: float, y1: float, shape) -> tuple[slice, slice]:
    """The raster cells inside room ``r``'s interior rectangle."""
    c0, c1 = int(np.ceil((r.x0 - x0) / CELL)), int(np.floor((r.x1 - x0) / CELL))
    r0, r1 = int(np.ceil((y1 - r.y1) / CELL)), int(np.floor((y1 - r.y0) / CELL))
    return slice(max(r0, 0), min(r1, shape[0])), slice(max(c0, 0), min(c1, shape[1]))
