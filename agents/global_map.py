"""Registration of egocentric local maps into an allocentric global map (OccAnt style).

The global map
    A float32 array ``(2, size, size)`` (961 x 961 cells at 0.05 m by default):
    channel 0 = P(occupied | explored), channel 1 = P(explored); all zeros at the start of an
    episode. Its frame is the episode-start frame: the agent starts at ``(0, 0)`` with yaw 0,
    and the grid (:func:`global_grid`) is centred on the origin, so cell ``(480, 480)`` holds
    ``(0, 0)``. Rows grow toward -Y and columns toward +X
    (:class:`pointnav_env.conventions.GridSpec`).

Local maps
    ``(2, 128, 128)`` channels in the egocentric local-map frame (0.025 m cells, the agent at the
    bottom-centre facing up; :func:`pointnav_env.conventions.local_map_grid`). A mapper's
    per-class probabilities ``(3, 128, 128)`` (unknown, occupied, free) become channels with
    :func:`probs_to_channels`.

Registration (:func:`register`)
    Every local cell centre is mapped into the global grid with the pose (the local -> grid
    affine :func:`pointnav_env.local_maps.egocentric_crop_matrix`) and splatted into the
    global cell that contains it. The local map is at least twice as fine as the global one
    (0.025 m into 0.05 m: about 4 samples per global cell at any rotation; coarser local maps
    are first upsampled by repetition until it is), so every global cell of the footprint
    receives samples. Per global cell, ``P(explored)`` is the mean of its samples and the
    joint ``P(occupied) = P(occ | exp) * P(exp)`` their **maximum**: an obstacle one local cell
    wide (a table leg, 2.5 cm) keeps its full occupancy in the global cell it falls in, where
    area averaging and a bilinear warp would spread it below the planner's threshold.
    ``P(occ | exp)`` is then ``max P(occupied) / mean P(explored)`` (clipped to 1), so the
    edge of the local footprint is neither diluted toward "unexplored" nor toward "free".
    Only global cells that received at least :data:`MIN_SAMPLES` samples (about half of the
    cell lies inside the footprint) are candidates for an update; every other cell keeps
    its value.

Aggregation
    ``"average"`` (OccAnt's default): where the registered P(explored) > ``threshold``, a global
    cell that is still empty (P(explored) == 0) takes the new values, any other cell becomes
    ``momentum * m + (1 - momentum) * new`` (both channels); cells at or below the threshold
    keep their value. ``"max"`` (ANS): elementwise max of both channels over the footprint (no
    threshold).
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Literal

import numpy as np

from agents.map_kernels import splat_aggregate
from pointnav_env.conventions import (
    GLOBAL_MAP_RESOLUTION,
    LOCAL_MAP_RESOLUTION,
    LOCAL_MAP_SIZE,
    GridSpec,
)
from pointnav_env.local_maps import egocentric_crop_matrix

Aggregation = Literal["average", "max"]
Pose = tuple[float, float, float]

MIN_SAMPLES: int = 2
"""Local-cell samples a global cell needs to count as covered (4 when fully inside)."""
SAMPLES_PER_SIDE: int = 2
"""Local cells per global cell side that registration works with (upsampling if fewer)."""
_EPS: float = 1e-6


@dataclass(frozen=True)
class GlobalMapConfig:
    """Global map geometry and aggregation rule.

    Attributes:
        size: cells per side (square map), odd so that one cell is centred on the origin.
        resolution: cell size in metres.
        aggregation: ``"average"`` (OccAnt moving average) or ``"max"`` (ANS).
        threshold: registered P(explored) must exceed this for ``"average"`` to update a cell.
        momentum: weight of the old value in the moving average.
        local_resolution: cell size (m) of the local maps registered into it.
    """

    size: int = 961
    resolution: float = GLOBAL_MAP_RESOLUTION
    aggregation: Aggregation = "average"
    threshold: float = 0.6
    momentum: float = 0.9
    local_resolution: float = LOCAL_MAP_RESOLUTION

    def __post_init__(self) -> None:
        if self.size <= 0 or self.resolution <= 0 or self.local_resolution <= 0:
            raise ValueError(f"GlobalMapConfig needs a positive size and resolutions, got {self}")
        if self.aggregation not in ("average", "max"):
            raise ValueError(f"aggregation must be 'average' or 'max', got {self.aggregation!r}")
        if not 0.0 <= self.momentum <= 1.0:
            raise ValueError(f"momentum must be in [0, 1], got {self.momentum}")


# --- geometry -------------------------------------------------------------------------------

def global_grid(cfg: GlobalMapConfig) -> GridSpec:
    """The global map's :class:`GridSpec` in the episode-start frame, centred on the origin:
    ``x_min = -size * res / 2``, ``y_max = +size * res / 2`` (cell ``(size // 2, size // 2)``
    contains ``(0, 0)`` for odd ``size``)."""
    half = cfg.size * cfg.resolution / 2.0
    return GridSpec(x_min=-half, y_max=half, resolution=cfg.resolution,
                    shape=(cfg.size, cfg.size))


def new_global_map(cfg: GlobalMapConfig) -> np.ndarray:
    """An empty global map: float32 zeros ``(2, size, size)``."""
    return np.zeros((2, cfg.size, cfg.size), dtype=np.float32)


def _supersampling(cfg: GlobalMapConfig) -> int:
    """Repetition factor that makes the local cells at most 1 / ``SAMPLES_PER_SIDE`` of a
    global cell (1 for 0.025 m local cells in a 0.05 m map)."""
    ratio = cfg.resolution / cfg.local_resolution
    return max(1, math.ceil(SAMPLES_PER_SIDE / ratio - 1e-9))


def _footprint_window(m: np.ndarray, size: int, shape: tuple[int, int]
                      ) -> tuple[int, int, int, int] | None:
    """Global cell window ``(r0, r1, c0, c1)`` (half-open) covering the local map whose
    pixel -> grid-pixel affine is ``m`` (2 x 3), grown by one cell and clipped to ``shape``;
    None when it misses the grid."""
    corners = np.array([[-0.5, -0.5, 1.0], [size - 0.5, -0.5, 1.0],
                        [-0.5, size - 0.5, 1.0], [size - 0.5, size - 0.5, 1.0]])
    uv = corners @ m.T  # (4, 2) [col, row], cell centres at integers
    c0 = max(math.floor(uv[:, 0].min()) - 1, 0)
    c1 = min(math.ceil(uv[:, 0].max()) + 2, shape[1])
    r0 = max(math.floor(uv[:, 1].min()) - 1, 0)
    r1 = min(math.ceil(uv[:, 1].max()) + 2, shape[0])
    if r0 >= r1 or c0 >= c1:
        return None
    return r0, r1, c0, c1


# --- conversions ----------------------------------------------------------------------------

def probs_to_channels(probs: np.ndarray) -> np.ndarray:
    """Mapper class probabilities -> global-map channels.

    Args:
        probs: (3, H, W) float per-class probabilities in the order of
            :data:`pointnav_env.conventions.MAP_CLASS_NAMES` (unknown, occupied, free).

    Returns:
        (2, H, W) float32: ``[P(occ | explored), P(explored)]`` with
        ``P(explored) = 1 - p_unknown`` and ``P(occ | explored) = p_occ / max(1 - p_unknown,
        1e-6)``, both clipped to [0, 1].
    """
    p = np.asarray(probs, dtype=np.float32)
    if p.ndim != 3 or p.shape[0] != 3:
        raise ValueError(f"probs must be (3, H, W) [unknown, occupied, free], got {p.shape}")
    explored = np.clip(1.0 - p[0], 0.0, 1.0)
    occ = np.clip(p[1] / np.maximum(explored, _EPS), 0.0, 1.0)
    return np.stack([occ, explored]).astype(np.float32, copy=False)


def classes_to_channels(classes: np.ndarray) -> np.ndarray:
    """A class map (H, W) {0 unknown, 1 occupied, 2 free} -> (2, H, W) float32 channels, the
    same values as ``probs_to_channels`` of its one-hot probabilities (the oracle mapper's)
    without building them: P(explored) = 1 off unknown, P(occ | explored) = 1 on occupied."""
    c = np.asarray(classes)
    if c.ndim != 2:
        raise ValueError(f"a class map must be (H, W), got shape {c.shape}")
    return np.stack([c == 1, c != 0]).astype(np.float32)


def mark_trail(visited: np.ndarray, grid: GridSpec, a: np.ndarray, b: np.ndarray,
               value: int | None = None) -> None:
    """Mark in the bool ``visited`` grid the cells the agent's centre crossed from ``a`` to
    ``b`` (m, the grid's frame), a line one cell wide, in place: as ANS / OccAnt keep their
    visited map, only where the centre has been is the centre known to fit (a disk of the
    body radius would free cells the body touched, up to obstacles). ``value``: OR this bit
    mask into an integer grid instead."""
    ca, cb = grid.world_to_cell(np.asarray(a)), grid.world_to_cell(np.asarray(b))
    if ca[0] == cb[0] and ca[1] == cb[1]:  # in one cell (a turn): mark it
        if grid.contains(ca):
            r, c = int(ca[0]), int(ca[1])
            visited[r, c] = True if value is None else visited[r, c] | value
        return
    n = int(np.abs(cb - ca).max()) + 1
    cells = np.rint(ca + np.linspace(0.0, 1.0, n)[:, None] * (cb - ca)).astype(int)
    cells = cells[grid.contains(cells)]
    if value is None:
        visited[cells[:, 0], cells[:, 1]] = True
    else:
        visited[cells[:, 0], cells[:, 1]] |= value


def _check_local(local_channels: np.ndarray) -> np.ndarray:
    """Validate a (2, n, n) local map and return it as float32."""
    loc = np.asarray(local_channels, dtype=np.float32)
    if loc.ndim != 3 or loc.shape[0] != 2 or loc.shape[1] != loc.shape[2]:
        raise ValueError("local_channels must be (2, n, n) [P(occ|exp), P(exp)] "
                         f"(n = {LOCAL_MAP_SIZE}), got {loc.shape}")
    return loc


def _check_global(global_map: np.ndarray, cfg: GlobalMapConfig | None) -> None:
    """Raise a clear error unless ``global_map`` is a float32 (2, size, size) map."""
    g = global_map
    if g.ndim != 3 or g.shape[0] != 2 or g.dtype != np.float32:
        raise ValueError(f"global_map must be float32 (2, H, W), got {g.dtype} {g.shape}; "
                         "make one with new_global_map(cfg)")
    if cfg is not None and g.shape[1:] != (cfg.size, cfg.size):
        raise ValueError(f"global_map {g.shape} does not match the config size {cfg.size}")


# --- registration ---------------------------------------------------------------------------

def local_affine(pose: Pose, cfg: GlobalMapConfig, local_size: int = LOCAL_MAP_SIZE
                 ) -> tuple[np.ndarray, int, tuple[int, int, int, int]] | None:
    """Where a local map lands: ``(m, repeat, (r0, r1, c0, c1))``, the (2, 3) affine from
    upsampled local pixels [col, row, 1] to global grid pixels [col, row] at ``pose``
    (episode-start frame, m and rad), the upsampling factor (see the module docstring), and
    the half-open global window the footprint covers; None when it misses the grid."""
    k = _supersampling(cfg)
    n = local_size * k
    grid = global_grid(cfg)
    m = egocentric_crop_matrix(grid, pose, size=n, resolution=cfg.local_resolution / k)
    win = _footprint_window(m, n, grid.shape)
    return None if win is None else (m, k, win)


def register(global_map: np.ndarray, local_channels: np.ndarray, pose: Pose,
             cfg: GlobalMapConfig, *, inplace: bool = False) -> np.ndarray:
    """Register one egocentric local map into the global map.

    Args:
        global_map: float32 (2, size, size) ``[P(occ | exp), P(exp)]`` on
            :func:`global_grid` (episode-start frame).
        local_channels: (2, n, n) ``[P(occ | exp), P(exp)]`` in the egocentric local frame
            (n = 128, cells of ``cfg.local_resolution`` = 0.025 m; see
            :func:`probs_to_channels`).
        pose: agent ``(x, y, yaw)`` in the episode-start frame, metres and radians CCW from +X.
        cfg: geometry and aggregation rule.
        inplace: update ``global_map`` itself instead of a copy (saves one full-map copy,
            ~7 MB, per call).

    Returns:
        The updated map: a new array unless ``inplace``. Only the window the local map covers
        is computed; cells outside the local footprint keep their values.
    """
    _check_global(global_map, cfg)
    out = global_map if inplace else global_map.copy()
    register_into(out, local_channels, pose, cfg)
    return out


def register_into(global_map: np.ndarray, local_channels: np.ndarray, pose: Pose,
                  cfg: GlobalMapConfig) -> tuple[slice, slice] | None:
    """:func:`register` in place; returns the (rows, cols) window it changed (None: the
    local map fell outside the global one)."""
    _check_global(global_map, cfg)
    loc = _check_local(local_channels)
    where = local_affine(pose, cfg, loc.shape[1])
    if where is None:
        return None
    m, k, (r0, r1, c0, c1) = where
    splat_aggregate(global_map[:, r0:r1, c0:c1], loc[0], loc[1], k, m, r0, c0, MIN_SAMPLES,
                    _EPS, cfg.aggregation == "average", cfg.threshold, cfg.momentum)
    return slice(r0, r1), slice(c0, c1)


# --- queries --------------------------------------------------------------------------------

def obstacle_mask(channels: np.ndarray, threshold: float = 0.6) -> np.ndarray:
    """The one obstacle rule (OccAnt): (2, H, W) map channels (any window) -> bool (H, W),
    P(occ | explored) > threshold and P(explored) > threshold."""
    return (channels[0] > threshold) & (channels[1] > threshold)


def explored_cells(channels: np.ndarray, threshold: float = 0.6) -> np.ndarray:
    """(2, H, W) map channels (any window) -> bool (H, W): P(explored) > threshold."""
    return channels[1] > threshold


def planning_obstacles(global_map: np.ndarray, cfg: GlobalMapConfig | None = None,
                       threshold: float = 0.6) -> np.ndarray:
    """Bool (size, size) :func:`obstacle_mask` of a whole global map. ``cfg`` only
    validates the map's shape."""
    _check_global(global_map, cfg)
    return obstacle_mask(global_map, threshold)


def explored_mask(global_map: np.ndarray, threshold: float = 0.6) -> np.ndarray:
    """Bool (size, size) :func:`explored_cells` of a whole global map."""
    _check_global(global_map, None)
    return explored_cells(global_map, threshold)
