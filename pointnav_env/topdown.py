"""Top-down occupancy of a scene's geometry: floor, obstacles in height bands, view blockers.

Each layer is a boolean grid (a :class:`~pointnav_env.conventions.GridSpec`) built from the
triangles in two ways that complement each other:

* every triangle clipped to a height band is drawn as the outline of its top-down
  projection: this catches walls and legs, whose vertical faces project to lines;
* one vertical ray per cell centre, cast down from above the whole scene and collecting
  every surface it crosses (embree when installed). The stretch between two consecutive
  crossings is inside a solid (a wall, a cabinet) when the surface above it faces up or the
  surface below it faces down, i.e. when it sees the back of a face looking either way.
  Looking both ways keeps this right when the ray reports only one of two coincident
  faces (a cabinet's bottom lying on the floor), which fools a one-way or counting test.

Layers (heights above the floor, metres):

``obstacle``
    geometry in [0.2, 1.5]: what the agent's 1.5 m body bumps into (OccAnt's band and
    Habitat's navigability for a 1.5 m agent). It is the one obstacle definition of the
    project: navigability, collisions and the layout labels all use it, so the floor under
    a table top, a bed frame or an open-bottomed bookcase is occupied (as in OccAnt's
    ground truth, which the thesis used).
``view_blocking``
    geometry at camera height, [1.05, 1.3]: walls and tall furniture that stop the amodal
    label's visibility rays; low furniture does not.
``floor``
    a walkable surface within 0.2 m of the floor height.

Free space enclosed by obstacles and smaller than ``min_free_region_m2`` (the inside of a
bathtub, an open-bottomed cabinet) is counted as obstacle.
"""

from __future__ import annotations

from dataclasses import dataclass

import cv2
import numpy as np
import trimesh

from pointnav_env.conventions import (
    CAMERA_HEIGHT,
    FREE,
    OBSTACLE_MAX_HEIGHT,
    OBSTACLE_MIN_HEIGHT,
    OCCUPIED,
    UNKNOWN,
    GridSpec,
)

FLOOR_TOLERANCE = 0.2
_SHIFT = 3  # sub-pixel bits for OpenCV drawing


class NoFloorError(ValueError):
    """The geometry has no horizontal, upward-facing surface to walk on."""


@dataclass(frozen=True)
class Band:
    """A height band above the floor, metres."""

    lo: float
    hi: float


BODY_BAND = Band(OBSTACLE_MIN_HEIGHT, OBSTACLE_MAX_HEIGHT)
VIEW_BAND = Band(CAMERA_HEIGHT - 0.2, CAMERA_HEIGHT + 0.05)


@dataclass
class TopDownMaps:
    """Boolean layers (rows, cols) on ``grid``; see the module docstring."""

    grid: GridSpec
    floor: np.ndarray
    obstacle: np.ndarray
    view_blocking: np.ndarray
    floor_z: float

    @property
    def free(self) -> np.ndarray:
        """Floor with nothing in the body band (where the agent's body fits)."""
        return self.floor & ~self.obstacle

    def layout_classes(self) -> np.ndarray:
        """(rows, cols) uint8 in {UNKNOWN, OCCUPIED, FREE}: the true top-down layout
        (occupied = the body band), unknown where there is neither floor nor obstacle."""
        out = np.full(self.grid.shape, UNKNOWN, np.uint8)
        out[self.floor & ~self.obstacle] = FREE
        out[self.obstacle] = OCCUPIED
        return out


def detect_floor_height(mesh: trimesh.Trimesh, bin_size: float = 0.02) -> float:
    """Height of the main walkable floor: among upward-facing, near-horizontal triangles,
    the lowest height bin holding at least 25 % of the largest bin's area.

    Raises :class:`NoFloorError` if the mesh has no such triangles."""
    if len(mesh.faces) == 0:
        raise NoFloorError("the geometry is empty")
    n = mesh.face_normals
    up = n[:, 2] > 0.9
    if not up.any():
        raise NoFloorError(
            "no upward-facing horizontal surface found. Check the up axis (pass up='y' or "
            "up='z' when loading) or that the file contains a floor")
    z = mesh.triangles_center[up, 2]
    a = mesh.area_faces[up]
    bins = np.floor((z - z.min()) / bin_size).astype(int)
    area = np.bincount(bins, weights=a)
    first = int(np.nonzero(area >= 0.25 * area.max())[0][0])
    sel = bins == first
    return float(np.average(z[sel], weights=a[sel]))


def _clip_to_band(mesh: trimesh.Trimesh, z0: float, z1: float) -> np.ndarray:
    """Triangles (M, 3, 3) of ``mesh`` clipped to the slab z0 <= z <= z1."""
    tri = mesh.triangles
    zmin, zmax = tri[:, :, 2].min(1), tri[:, :, 2].max(1)
    keep = (zmax >= z0) & (zmin <= z1)
    if not keep.any():
        return np.zeros((0, 3, 3))
    v, f = mesh.vertices, mesh.faces[keep]
    inside = (zmin[keep] >= z0) & (zmax[keep] <= z1)
    parts = [v[f[inside]]]
    cut = f[~inside]
    if len(cut):
        v2, f2, _ = trimesh.intersections.slice_faces_plane(v, cut, np.array([0, 0, 1.0]),
                                                         np.array([0, 0, z0]))
        if len(f2):
            v3, f3, _ = trimesh.intersections.slice_faces_plane(v2, f2, np.array([0, 0, -1.0]),
                                                             np.array([0, 0, z1]))
            if len(f3):
                parts.append(v3[f3])
    return np.concatenate(parts)


def _draw_outlines(tris: np.ndarray, grid: GridSpec) -> np.ndarray:
    """Cells touched by the top-down outlines of triangles (M, 3, 3)."""
    img = np.zeros(grid.shape, np.uint8)
    if len(tris) == 0:
        return img.astype(bool)
    A = grid.world_to_pixel_matrix()
    xy = tris[:, :, :2] @ A[:, :2].T + A[:, 2]
    pts = np.round(xy * (1 << _SHIFT)).astype(np.int32)
    cv2.polylines(img, list(pts), True, 1, thickness=1, lineType=cv2.LINE_8, shift=_SHIFT)
    return img.astype(bool)


@dataclass
class ColumnHits:
    """Every surface crossing of one downward ray per cell.

    ``cell``: (K,) flat cell index of each hit, sorted by cell then by decreasing height;
    ``z``: (K,) hit heights (m); ``up`` / ``down``: (K,) whether the surface faces up /
    down; ``solid_below``: (K,) whether the stretch from this hit down to the next one of
    the same cell is inside a solid; ``solid_above``: (K,) the same for the stretch above
    the cell's first hit (only meaningful where ``first``)."""

    cell: np.ndarray
    z: np.ndarray
    up: np.ndarray
    down: np.ndarray
    first: np.ndarray
    last: np.ndarray
    solid_below: np.ndarray
    n_cells: int


def cast_columns(mesh: trimesh.Trimesh, grid: GridSpec, ceiling_z: float | None = None
                 ) -> ColumnHits:
    """Cast one ray per cell centre straight down from above ``mesh`` (all hits; with
    ``ceiling_z``, only the hits at or below that height: the storeys above are ignored)."""
    rows, cols = grid.shape
    rc = np.stack(np.meshgrid(np.arange(rows), np.arange(cols), indexing="ij"), -1).reshape(-1, 2)
    xy = grid.cell_to_world(rc)
    origins = np.column_stack([xy, np.full(len(xy), mesh.bounds[1, 2] + 0.1)])
    dirs = np.tile([0.0, 0.0, -1.0], (len(xy), 1))
    loc, idx_ray, idx_tri = mesh.ray.intersects_location(origins, dirs, multiple_hits=True)
    if ceiling_z is not None:
        below = loc[:, 2] <= ceiling_z
        loc, idx_ray, idx_tri = loc[below], idx_ray[below], idx_tri[below]
    nz = mesh.face_normals[idx_tri, 2]
    order = np.lexsort((-loc[:, 2], idx_ray))
    cell, z, nz = idx_ray[order], loc[order, 2], nz[order]
    up, down = nz > 1e-3, nz < -1e-3
    first = np.ones(len(cell), bool)
    first[1:] = cell[1:] != cell[:-1]
    last = np.ones(len(cell), bool)
    last[:-1] = cell[1:] != cell[:-1]
    down_next = np.zeros(len(cell), bool)
    down_next[:-1] = down[1:]
    solid_below = up | (down_next & ~last)
    return ColumnHits(cell, z, up, down, first, last, solid_below, rows * cols)


def _band_from_hits(h: ColumnHits, z0: float, z1: float) -> np.ndarray:
    """(n_cells,) bool: a surface or a solid stretch of the column meets [z0, z1]."""
    out = np.zeros(h.n_cells, bool)
    out[h.cell[(h.z >= z0) & (h.z <= z1)]] = True
    nxt = np.full(len(h.z), -np.inf)
    nxt[:-1] = np.where(h.last[:-1], -np.inf, h.z[1:])
    below = h.solid_below & (h.z >= z0) & (nxt <= z1)
    above = h.first & h.down & (h.z <= z1)  # the back of a face seen from above it
    out[h.cell[below | above]] = True
    return out


def _band_layer(mesh: trimesh.Trimesh, grid: GridSpec, hits: ColumnHits, floor_z: float,
                band: Band) -> np.ndarray:
    """Obstacle layer of one band: outlines of clipped triangles plus column hits."""
    lo, hi = floor_z + band.lo, floor_z + band.hi
    outline = _draw_outlines(_clip_to_band(mesh, lo, hi), grid)
    return outline | _band_from_hits(hits, lo, hi).reshape(grid.shape)


def _fill_small_free(free: np.ndarray, obstacle: np.ndarray, max_cells: int) -> np.ndarray:
    """Obstacle plus the free components (4-connected) of at most ``max_cells`` cells."""
    n, labels, stats, _ = cv2.connectedComponentsWithStats(free.astype(np.uint8), connectivity=4)
    small = np.nonzero(stats[1:, cv2.CC_STAT_AREA] <= max_cells)[0] + 1
    return obstacle | (np.isin(labels, small) & free)


def compute_topdown(mesh: trimesh.Trimesh, grid: GridSpec, floor_z: float | None = None,
                    min_free_region_m2: float = 1.2,
                    body_height: float = OBSTACLE_MAX_HEIGHT,
                    ceiling_z: float | None = None) -> TopDownMaps:
    """All layers of a world-frame mesh (Z up, metres) on ``grid``.

    ``floor_z`` defaults to :func:`detect_floor_height`; ``body_height`` is the top of the
    body band (the agent's height, 1.5 m by default); ``ceiling_z`` (m) ignores every
    surface above it in the column test, for a storey with another one above (without it,
    the upper floor of a scan, a single surface, would read as a solid down to this one).
    Cost: one multi-hit ray per cell plus the triangles once per band (body and view)."""
    fz = detect_floor_height(mesh) if floor_z is None else float(floor_z)
    hits = cast_columns(mesh, grid, ceiling_z)
    body = _band_layer(mesh, grid, hits, fz, Band(BODY_BAND.lo, body_height))
    view = _band_layer(mesh, grid, hits, fz, VIEW_BAND)
    floor_hit = hits.up & (np.abs(hits.z - fz) <= FLOOR_TOLERANCE)
    floor = np.zeros(hits.n_cells, bool)
    floor[hits.cell[floor_hit]] = True
    floor = floor.reshape(grid.shape)
    max_cells = int(min_free_region_m2 / grid.resolution ** 2)
    body = _fill_small_free(floor & ~body, body, max_cells)
    return TopDownMaps(grid, floor, body, view, fz)
