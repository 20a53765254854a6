"""Egocentric local maps: the amodal layout label and the visible-only depth projection.

Both maps use the local-map frame of :mod:`pointnav_env.conventions`: ``size x size`` cells
(128 x 128 at 0.025 m, 3.2 m x 3.2 m), the agent at the midpoint of the bottom edge facing
up. Cell (row r, column c) has its centre at

    forward = (size - r - 0.5) * resolution,    left = (size / 2 - c - 0.5) * resolution

in the agent frame, so row 0 is farthest ahead and the column grows to the agent's right
(:func:`~pointnav_env.conventions.local_map_grid` gives the same positions in the world).

* :func:`amodal_local_map` -- the IndoLayout / OccAnt ``wall_occupancy`` label: the true
  top-down layout cropped around the agent, unknown outside a 120 deg visibility mask whose
  rays stop only at view-blocking geometry (walls, wardrobes), so that furniture does not
  hide the floor behind it.
* :func:`visible_local_map` -- the ANS-style label: a depth image projected into the grid
  (obstacle if 0.2 - 1.5 m above the floor, free if lower).

Everything is plain numpy / OpenCV on small arrays; the per-call cost is well under 1 ms
(``python -m pointnav_env.local_maps`` prints the timings).
"""

from __future__ import annotations

import math
from functools import lru_cache

import cv2
import numba
import numpy as np

from pointnav_env.conventions import (
    CAMERA_HEIGHT,
    FREE,
    HFOV_DEG,
    LOCAL_MAP_RESOLUTION,
    LOCAL_MAP_SIZE,
    OBSTACLE_MAX_HEIGHT,
    OBSTACLE_MIN_HEIGHT,
    OCCUPIED,
    UNKNOWN,
    GridSpec,
)

AMODAL_FOV_DEG: float = 120.0
"""Field of view of the amodal label's visibility rays (the camera sees 90 deg)."""

_SHIFT = 4  # sub-pixel bits for cv2.fillPoly
_CV_MAX_SIDE = 32767  # cv2.warpAffine's nearest-neighbour maps are int16
_RAY_SAMPLE_STEP = 0.1  # cells between ray samples before deduplication


# --- cropping ------------------------------------------------------------------------------

def egocentric_crop_matrix(grid: GridSpec, pose: tuple[float, float, float],
                           size: int = LOCAL_MAP_SIZE,
                           resolution: float = LOCAL_MAP_RESOLUTION) -> np.ndarray:
    """2 x 3 affine matrix from local-map pixels [col, row, 1] to ``grid`` pixels
    [col, row] (OpenCV convention: cell centres at integer coordinates), for an agent at
    ``pose = (x, y, yaw)`` (metres, radians CCW from +X). Use it with
    ``cv2.WARP_INVERSE_MAP``."""
    n, r = size, resolution
    # local pixel [c, r, 1] -> agent frame [forward, left, 1]
    ego = np.array([[0.0, -r, (n - 0.5) * r],
                    [-r, 0.0, (n / 2 - 0.5) * r],
                    [0.0, 0.0, 1.0]])
    x, y, yaw = (float(v) for v in pose)
    c, s = math.cos(yaw), math.sin(yaw)
    agent_to_world = np.array([[c, -s, x], [s, c, y], [0.0, 0.0, 1.0]])
    world_to_pix = np.vstack([grid.world_to_pixel_matrix(), [0.0, 0.0, 1.0]])
    return (world_to_pix @ agent_to_world @ ego)[:2]


def crop_egocentric(layer: np.ndarray, grid: GridSpec, pose: tuple[float, float, float],
                    size: int = LOCAL_MAP_SIZE, resolution: float = LOCAL_MAP_RESOLUTION,
                    fill: int = 0, matrix: np.ndarray | None = None) -> np.ndarray:
    """Egocentric ``(size, size)`` crop of a top-down layer, nearest neighbour.

    Args:
        layer: (rows, cols) bool or uint8 (also uint16 / int16 / float32 / float64) on
            ``grid`` (row toward -Y, column toward +X).
        grid: the layer's :class:`GridSpec`.
        pose: agent ``(x, y, yaw)``, metres and radians CCW from +X, world frame.
        size, resolution: local map cells and cell size (m).
        fill: value of the cells that fall outside ``layer``.
        matrix: :func:`egocentric_crop_matrix` of these arguments, when the caller has it.

    Returns:
        (size, size) array of ``layer``'s dtype: cell (r, c) holds ``layer`` at the world
        position ``conventions.local_map_grid(pose)[r, c]`` (row 0 farthest ahead, column
        growing to the agent's right). One ``cv2.warpAffine``; OpenCV rounds source
        coordinates in 1/1024-pixel fixed point, so a sample lying within ~1e-3 cell of a
        cell boundary may pick the neighbouring cell.
    """
    a = np.asarray(layer)
    if a.ndim != 2:
        raise ValueError(f"layer must be 2-D (rows, cols), got shape {a.shape}")
    if a.shape != tuple(grid.shape):
        raise ValueError(f"layer shape {a.shape} does not match the grid's {grid.shape}")
    if max(a.shape) > _CV_MAX_SIDE:
        raise ValueError(f"layer {a.shape} is too large for cv2.warpAffine (max "
                         f"{_CV_MAX_SIDE} cells a side); crop it first")
    is_bool = a.dtype == np.bool_
    src = np.ascontiguousarray(a.view(np.uint8) if is_bool else a)
    if src.dtype not in (np.uint8, np.uint16, np.int16, np.float32, np.float64):
        raise TypeError(f"unsupported layer dtype {a.dtype}; use bool, uint8, uint16, int16, "
                        "float32 or float64")
    m = egocentric_crop_matrix(grid, pose, size, resolution) if matrix is None else matrix
    out = cv2.warpAffine(src, m, (size, size), flags=cv2.INTER_NEAREST | cv2.WARP_INVERSE_MAP,
                         borderMode=cv2.BORDER_CONSTANT, borderValue=fill)
    return out.astype(bool) if is_bool else out


# --- visibility ----------------------------------------------------------------------------

@lru_cache(maxsize=16)
def _ray_cells(size: int, fov_deg: float, n_rays: int
               ) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Cells crossed by each visibility ray, precomputed once per (size, fov, n_rays).

    Returns:
        cells: (n_rays, K) int64 flat cell indices in the order each ray crosses them,
            padded with the sentinel ``size * size`` once the ray leaves the map;
        centres: (size * size + 1, 2) float64 [x, y] cell centres in continuous map
            coordinates (x = column, y = row, cell (r, c) spanning [c, c + 1) x [r, r + 1));
            the sentinel's row is unused;
        exits: (n_rays, 2) float64 where each ray leaves the map, same coordinates.
    """
    n = size
    k = np.arange(n_rays) - (n_rays - 1) / 2  # exactly antisymmetric: mirror-image rays
    theta = k * math.radians(fov_deg / (n_rays - 1))  # + = to the left
    d = np.stack([-np.sin(theta), -np.cos(theta)], axis=1)  # (x, y) per unit length
    o = np.array([n / 2, float(n)])
    with np.errstate(divide="ignore"):
        tx = np.where(d[:, 0] < 0, -o[0] / d[:, 0], np.where(d[:, 0] > 0, (n - o[0]) / d[:, 0],
                                                             np.inf))
        ty = np.where(d[:, 1] < 0, -o[1] / d[:, 1], np.where(d[:, 1] > 0, 0.0, np.inf))
    t_exit = np.minimum(tx, ty)
    exits = o + t_exit[:, None] * d
    t = np.arange(1, int(math.ceil(t_exit.max() / _RAY_SAMPLE_STEP)) + 2) * _RAY_SAMPLE_STEP
    p = o + t[None, :, None] * d[:, None, :]  # (R, S, 2)
    col = np.clip(np.floor(p[..., 0]), 0, n - 1).astype(np.int64)
    row = np.clip(np.floor(p[..., 1]), 0, n - 1).astype(np.int64)
    sentinel = n * n
    flat = np.where(t[None, :] < t_exit[:, None], row * n + col, sentinel)
    keep = np.ones(flat.shape, bool)
    keep[:, 1:] = flat[:, 1:] != flat[:, :-1]
    pos = np.cumsum(keep, axis=1) - 1
    cells = np.full((n_rays, int(pos[:, -1].max()) + 1), sentinel, np.int64)
    ray = np.broadcast_to(np.arange(n_rays)[:, None], flat.shape)
    cells[ray[keep], pos[keep]] = flat[keep]
    rr, cc = np.divmod(np.arange(sentinel + 1), n)
    centres = np.stack([cc + 0.5, rr + 0.5], axis=1).astype(np.float64)
    for a in (cells, centres, exits):
        a.setflags(write=False)
    return cells, centres, exits


@numba.njit(cache=True, nogil=True)
def _first_stops(stops: np.ndarray, cells: np.ndarray) -> np.ndarray:
    """(R,) int64: per ray (a row of ``cells``, flat indices into the bool ``stops``), the
    first cell that stops it. Every row ends in a stopping sentinel. (Compiled: a ray walk
    that stops at its first wall instead of gathering all of its cells.)"""
    first = np.empty(cells.shape[0], np.int64)
    for i in range(cells.shape[0]):
        for j in range(cells.shape[1]):
            if stops[cells[i, j]]:
                first[i] = cells[i, j]
                break
    return first


@lru_cache(maxsize=8)
def _disk(radius: int) -> np.ndarray:
    """(2r + 1, 2r + 1) uint8 kernel of the cells whose centres lie within r + 0.5 cells of
    the middle one: the full 3 x 3 square for r = 1, a rounded square above."""
    d = np.arange(-radius, radius + 1)
    return ((d[:, None] ** 2 + d[None, :] ** 2) <= (radius + 0.5) ** 2).astype(np.uint8)


def _dilate(mask: np.ndarray, radius: int) -> np.ndarray:
    """uint8 mask dilated by :func:`_disk` of ``radius`` cells (unchanged for radius <= 0)."""
    return cv2.dilate(mask, _disk(int(radius))) if radius > 0 else mask


def visibility_mask(blocking: np.ndarray, fov_deg: float = AMODAL_FOV_DEG, n_rays: int = 361,
                    dilate_cells: int = 3) -> np.ndarray:
    """Cells an agent at the bottom-centre of a local map could see, given what blocks
    the view.

    Args:
        blocking: (n, n) bool egocentric crop of view-blocking geometry (local-map frame,
            usually 128 x 128).
        fov_deg: angular width of the fan of rays, centred on "up" (the heading).
        n_rays: rays evenly spaced over ``fov_deg``, both edges included (361 over
            120 deg: one every 1/3 deg, under one cell apart at the map's far corners).
        dilate_cells: radius (cells) of the disk the filled polygon is dilated with (cells
            whose centres lie within ``dilate_cells + 0.5`` cells); this also lets the label
            reach a few cells past the face of a wall.

    Returns:
        (n, n) bool. Each ray starts at the agent (the bottom edge's midpoint) and stops
        at the first blocking cell it crosses (that cell included) or at the map edge; the
        polygon through the agent and the ray ends is filled and then dilated.
    """
    b = np.asarray(blocking, dtype=bool)
    if b.ndim != 2 or b.shape[0] != b.shape[1]:
        raise ValueError(f"blocking must be a square (n, n) map, got shape {b.shape}")
    if not 0.0 < fov_deg < 360.0:
        raise ValueError(f"fov_deg must be in (0, 360), got {fov_deg}")
    if n_rays < 2:
        raise ValueError(f"n_rays must be at least 2, got {n_rays}")
    n = b.shape[0]
    cells, centres, exits = _ray_cells(n, float(fov_deg), int(n_rays))
    first = _first_stops(np.append(b.ravel(), True), cells)  # the sentinel stops every ray
    ends = np.where((first < n * n)[:, None], centres[first], exits)
    poly = np.vstack([[n / 2, float(n)], ends]) - 0.5  # to OpenCV's pixel-centre coordinates
    pts = np.round(poly * (1 << _SHIFT)).astype(np.int32)
    mask = np.zeros((n, n), np.uint8)
    cv2.fillPoly(mask, [pts], 1, lineType=cv2.LINE_8, shift=_SHIFT)
    return _dilate(mask, dilate_cells).astype(bool)


# --- amodal label --------------------------------------------------------------------------

def amodal_local_map(fine_classes: np.ndarray, view_blocking: np.ndarray, grid: GridSpec,
                     pose: tuple[float, float, float], fov_deg: float = AMODAL_FOV_DEG,
                     dilate_cells: int = 3, *, size: int = LOCAL_MAP_SIZE,
                     resolution: float = LOCAL_MAP_RESOLUTION, n_rays: int = 361
                     ) -> np.ndarray:
    """The amodal ground-truth local layout at an agent pose.

    Args:
        fine_classes: (rows, cols) uint8 layout classes {UNKNOWN, OCCUPIED, FREE} of the
            whole scene on ``grid`` (``TopDownMaps.layout_classes()``, ``bundle.fine_classes``).
        view_blocking: (rows, cols) bool geometry at camera height on the same grid
            (``TopDownMaps.view_blocking``): walls and tall furniture.
        grid: the scene grid; its resolution should match ``resolution`` (0.025 m) for a
            crop without resampling.
        pose: agent ``(x, y, yaw)``, metres and radians CCW from +X, world frame.
        fov_deg, dilate_cells, n_rays: see :func:`visibility_mask`.

    Returns:
        (size, size) uint8 in {UNKNOWN, OCCUPIED, FREE}, local-map frame: the layout
        classes cropped around the agent, UNKNOWN outside the visibility mask. Low
        furniture (tables, sofas, beds) does not hide what lies behind it; walls and tall
        furniture do.
    """
    if np.shape(fine_classes) != np.shape(view_blocking):
        raise ValueError(f"fine_classes {np.shape(fine_classes)} and view_blocking "
                         f"{np.shape(view_blocking)} must share one grid")
    m = egocentric_crop_matrix(grid, pose, size, resolution)
    classes = crop_egocentric(np.asarray(fine_classes, np.uint8), grid, pose, size,
                              resolution, fill=UNKNOWN, matrix=m)
    blocking = crop_egocentric(np.asarray(view_blocking, bool), grid, pose, size,
                               resolution, fill=0, matrix=m)
    return _mask_unseen(classes, blocking, fov_deg, n_rays, dilate_cells)


def pack_label_layers(fine_classes: np.ndarray, view_blocking: np.ndarray) -> np.ndarray:
    """(rows, cols) uint8: layout classes {0, 1, 2} in bits 0-1, view blocking in bit 2 (the
    input of :func:`amodal_local_map_packed`)."""
    if np.shape(fine_classes) != np.shape(view_blocking):
        raise ValueError(f"fine_classes {np.shape(fine_classes)} and view_blocking "
                         f"{np.shape(view_blocking)} must share one grid")
    return np.asarray(fine_classes, np.uint8) | (np.asarray(view_blocking, np.uint8) << 2)


def amodal_local_map_packed(layers: np.ndarray, grid: GridSpec,
                            pose: tuple[float, float, float], fov_deg: float = AMODAL_FOV_DEG,
                            dilate_cells: int = 3, *, size: int = LOCAL_MAP_SIZE,
                            resolution: float = LOCAL_MAP_RESOLUTION, n_rays: int = 361
                            ) -> np.ndarray:
    """:func:`amodal_local_map` from :func:`pack_label_layers`' grid: one crop for both
    layers (the same nearest cells, so the same label), for callers that keep the packed
    grid (the env's ``local_map`` sensor)."""
    both = crop_egocentric(layers, grid, pose, size, resolution, fill=UNKNOWN)
    return _mask_unseen(both & 3, (both & 4) != 0, fov_deg, n_rays, dilate_cells)


def _mask_unseen(classes: np.ndarray, blocking: np.ndarray, fov_deg: float, n_rays: int,
                 dilate_cells: int) -> np.ndarray:
    """``classes`` (modified) with UNKNOWN outside the visibility mask of ``blocking``."""
    visible = visibility_mask(blocking, fov_deg, n_rays, dilate_cells)
    classes[~visible] = UNKNOWN
    return classes


# --- visible-only label --------------------------------------------------------------------

@lru_cache(maxsize=8)
def _pixel_rays(height: int, width: int, hfov_deg: float) -> tuple[np.ndarray, np.ndarray]:
    """Per-pixel (H, W) float32 factors ``left / depth`` and ``up / depth`` of a level
    pinhole camera (principal point at the image centre, square pixels)."""
    f = (width / 2) / math.tan(math.radians(hfov_deg) / 2)
    u = np.arange(width, dtype=np.float64) + 0.5 - width / 2
    v = np.arange(height, dtype=np.float64) + 0.5 - height / 2
    left = np.broadcast_to((-u / f)[None, :], (height, width)).astype(np.float32)
    up = np.broadcast_to((-v / f)[:, None], (height, width)).astype(np.float32)
    for a in (left, up):
        a.setflags(write=False)
    return left, up


def depth_points(depth: np.ndarray, hfov_deg: float = HFOV_DEG,
                 camera_height: float = CAMERA_HEIGHT) -> np.ndarray:
    """(N, 3) float32 points of a depth image in the agent frame: forward, left and height
    above the floor (m), one per pixel with a hit (depth > 0 and finite). Same camera model
    as :func:`visible_local_map` (level pinhole at ``camera_height``, looking ahead)."""
    d = np.asarray(depth, dtype=np.float32)
    if d.ndim == 3 and d.shape[-1] == 1:
        d = d[..., 0]
    if d.ndim != 2:
        raise ValueError(f"depth must be (H, W) or (H, W, 1), got shape {d.shape}")
    left_k, up_k = _pixel_rays(d.shape[0], d.shape[1], float(hfov_deg))
    valid = (d > 0) & np.isfinite(d)
    dv = d[valid]
    return np.stack([dv, left_k[valid] * dv, camera_height + up_k[valid] * dv], axis=-1)


def pixel_cells(depth: np.ndarray, hfov_deg: float = HFOV_DEG,
                camera_height: float = CAMERA_HEIGHT, *, size: int = LOCAL_MAP_SIZE,
                resolution: float = LOCAL_MAP_RESOLUTION
                ) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    """Where each pixel of a depth image lands in the local map (same camera model as
    :func:`visible_local_map`).

    Args:
        depth: (H, W) z-depth (m), 0 or non-finite where nothing was hit.

    Returns:
        row, col: (H, W) int64 local-map cell of each pixel's point (may lie outside
        ``[0, size)``: beyond the 3.2 m map); height: (H, W) float32 m above the floor;
        hit: (H, W) bool, depth > 0 and finite (row, col and height of other pixels are
        meaningless).
    """
    d = np.asarray(depth, dtype=np.float32)
    if d.ndim != 2:
        raise ValueError(f"depth must be (H, W), got shape {d.shape}")
    left_k, up_k = _pixel_rays(d.shape[0], d.shape[1], float(hfov_deg))
    hit = (d > 0) & np.isfinite(d)  # d > 0 is False for NaN too
    z = np.where(hit, d, np.float32(0))
    row = np.floor(size - z / resolution).astype(np.int64)
    col = np.floor(size / 2 - left_k * z / resolution).astype(np.int64)
    return row, col, camera_height + up_k * z, hit


def visible_local_map(depth: np.ndarray, hfov_deg: float = HFOV_DEG,
                      camera_height: float = CAMERA_HEIGHT,
                      min_height: float = OBSTACLE_MIN_HEIGHT,
                      max_height: float = OBSTACLE_MAX_HEIGHT, dilate_cells: int = 1,
                      max_depth: float | None = None, *, size: int = LOCAL_MAP_SIZE,
                      resolution: float = LOCAL_MAP_RESOLUTION) -> np.ndarray:
    """The ANS-style visible-only local map projected from one depth image.

    Args:
        depth: (H, W) z-depth in metres along the optical axis, 0 (or non-finite) where
            nothing was hit, as :meth:`pointnav_env.render.Renderer.render` returns it.
            Pinhole camera with the principal point at the image centre and square pixels
            (``Renderer.intrinsics``), level (no pitch), looking along the agent's heading,
            ``camera_height`` m above the floor, at the agent's position.
        hfov_deg: horizontal field of view (deg).
        min_height, max_height: the obstacle band above the floor (m). Points in it are
            OCCUPIED, lower points FREE (floor), higher points are ignored.
        dilate_cells: radius (cells) of the disk both the occupied and the observed
            (occupied or free) masks are dilated with (1: the 3 x 3 square).
        max_depth: drop points farther than this (m); ``None`` keeps all.

    Returns:
        (size, size) uint8 in {UNKNOWN, OCCUPIED, FREE}, local-map frame. Pixel (v, u)
        with depth d lands at forward = d, left = -(u + 0.5 - W/2) d / f,
        up = -(v + 0.5 - H/2) d / f, where f = (W/2) / tan(hfov/2). Occupied overrides
        free. With a low-resolution depth image the far floor is sampled sparsely (at
        128 px, about one image row per 5 cells at 3 m), which leaves gaps there.
    """
    d = np.asarray(depth, dtype=np.float32)
    n = size
    row, col, height, valid = pixel_cells(d, hfov_deg, camera_height, size=size,
                                          resolution=resolution)
    if max_depth is not None:
        valid &= d <= max_depth
    row, col, h = row[valid], col[valid], height[valid]
    inside = (row >= 0) & (row < n) & (col >= 0) & (col < n)
    flat = row * n + col
    occ = np.zeros(n * n, np.uint8)
    seen = np.zeros(n * n, np.uint8)
    is_occ = inside & (h >= min_height) & (h <= max_height)
    occ[flat[is_occ]] = 1
    seen[flat[is_occ | (inside & (h < min_height))]] = 1
    occ_m = _dilate(occ.reshape(n, n), dilate_cells)
    seen_m = _dilate(seen.reshape(n, n), dilate_cells)
    out = np.full((n, n), UNKNOWN, np.uint8)
    out[seen_m > 0] = FREE
    out[occ_m > 0] = OCCUPIED
    return out


# --- benchmark -----------------------------------------------------------------------------

def _benchmark(repeats: int = 300) -> None:  # pragma: no cover - manual timing
    """Median per-call times on a procedural house (``python -m pointnav_env.local_maps``)."""
    import time

    from pointnav_env.render import Renderer
    from pointnav_env.scenes.house import generate_house
    from pointnav_env.topdown import compute_topdown

    scene = generate_house(3)
    mesh = scene.combined_mesh()
    b = mesh.bounds
    grid = GridSpec.covering(b[0, :2], b[1, :2], LOCAL_MAP_RESOLUTION, margin=3.5)
    t0 = time.perf_counter()
    maps = compute_topdown(mesh, grid, scene.floor_z)
    print(f"compute_topdown on {grid.shape}: {1e3 * (time.perf_counter() - t0):.0f} ms (once)")
    classes = maps.layout_classes()
    rng = np.random.default_rng(0)
    free = np.argwhere(maps.free)
    poses = []
    for rc in free[rng.choice(len(free), 32)]:
        x, y = grid.cell_to_world(rc)
        poses.append((float(x), float(y), float(rng.uniform(-math.pi, math.pi))))
    renderer = Renderer(128, 128, scene=scene)
    depths = [renderer.render(*p)[1] for p in poses]

    def median_ms(fn) -> float:
        times = []
        for i in range(repeats):
            t = time.perf_counter()
            fn(i % len(poses))
            times.append(time.perf_counter() - t)
        return 1e3 * float(np.median(times))

    blocking = crop_egocentric(maps.view_blocking, grid, poses[0])
    timings = {
        "crop_egocentric": lambda i: crop_egocentric(classes, grid, poses[i]),
        "visibility_mask": lambda i: visibility_mask(blocking),
        "amodal_local_map": lambda i: amodal_local_map(classes, maps.view_blocking, grid,
                                                       poses[i]),
        "visible_local_map (128 x 128 depth)": lambda i: visible_local_map(depths[i]),
    }
    for name, fn in timings.items():
        print(f"{name:36s} median {median_ms(fn):.3f} ms")

if __name__ == "__main__":  # pragma: no cover
    _benchmark()
