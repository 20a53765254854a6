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
    The local map is warped into the window of the global map it covers with one bilinear
    ``cv2.warpAffine`` per quantity, using the local -> grid affine
    :func:`pointnav_env.local_maps.egocentric_crop_matrix`. When the global cells are an
    integer multiple of the local ones (0.05 / 0.025 = 2) the local map is first area-averaged
    to the global resolution (exact: each global-resolution local cell is the mean of a 2 x 2
    block) so that the bilinear warp does not alias thin structures away.
    Warping works on the *joint* probabilities ``P(occupied) = P(occ | exp) * P(exp)`` and
    ``P(explored)`` together with a warped validity mask, and normalises by it, so the edge of
    the local footprint is neither diluted toward "unexplored" nor toward "free". Only global
    cells whose warped validity exceeds :data:`VALID_MIN` (about: the cell centre lies inside the
    local footprint) are candidates for an update; every other cell keeps its value.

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

import cv2
import numpy as np

from pointnav_env.conventions import (GLOBAL_MAP_RESOLUTION, LOCAL_MAP_RESOLUTION,
                                      LOCAL_MAP_SIZE, GridSpec)
from pointnav_env.local_maps import egocentric_crop_matrix

Aggregation = Literal["average", "max"]
Pose = tuple[float, float, float]

VALID_MIN: float = 0.5
"""Warped validity above which a global cell counts as covered by the local map."""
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


def _local_grid_params(cfg: GlobalMapConfig, local_size: int) -> tuple[int, int, float]:
    """``(factor, size, resolution)`` of the local map as warped: ``factor`` local cells per
    side are area-averaged into one when the global cell is an integer multiple of the local
    one (and ``local_size`` divides), else 1 (warp the local map as is)."""
    ratio = cfg.resolution / cfg.local_resolution
    factor = round(ratio)
    if factor >= 2 and abs(ratio - factor) < 1e-9 and local_size % factor == 0:
        return factor, local_size // factor, cfg.local_resolution * factor
    return 1, local_size, cfg.local_resolution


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

def _downsample(layers: np.ndarray, factor: int) -> np.ndarray:
    """Area-average (k, n, n) float32 by ``factor`` per side -> (k, n/f, n/f)."""
    if factor == 1:
        return layers
    k, n = layers.shape[0], layers.shape[1] // factor
    return layers.reshape(k, n, factor, n, factor).mean(axis=(2, 4), dtype=np.float32)


def _warp(src: np.ndarray, inv: np.ndarray, dsize: tuple[int, int]) -> np.ndarray:
    """Bilinear warp of a float32 (h, w[, k]) image by the dst -> src affine ``inv``; zeros
    outside."""
    return cv2.warpAffine(src, inv, dsize, flags=cv2.INTER_LINEAR | cv2.WARP_INVERSE_MAP,
                          borderMode=cv2.BORDER_CONSTANT, borderValue=0.0)


def register_window(local_channels: np.ndarray, pose: Pose, cfg: GlobalMapConfig
                    ) -> tuple[tuple[int, int, int, int], np.ndarray, np.ndarray] | None:
    """Warp a local map into the global window it covers.

    Args:
        local_channels: (2, n, n) float ``[P(occ | exp), P(exp)]`` in the egocentric local
            frame (cells of ``cfg.local_resolution`` m).
        pose: agent ``(x, y, yaw)`` in the episode-start frame (metres, radians CCW from +X).
        cfg: the global map's config.

    Returns:
        ``((r0, r1, c0, c1), channels, valid)``: the half-open global window, the registered
        (2, r1 - r0, c1 - c0) float32 channels (normalised by the warped validity), and the
        bool (r1 - r0, c1 - c0) mask of covered cells; None when the local map misses the grid.
    """
    loc = _check_local(local_channels)
    factor, n, res = _local_grid_params(cfg, loc.shape[1])
    joint = _downsample(np.stack([loc[0] * loc[1], loc[1], np.ones_like(loc[1])]), factor)
    grid = global_grid(cfg)
    m = egocentric_crop_matrix(grid, pose, size=n, resolution=res)
    win = _footprint_window(m, n, grid.shape)
    if win is None:
        return None
    r0, r1, c0, c1 = win
    m_win = m - np.array([[0.0, 0.0, c0], [0.0, 0.0, r0]])
    inv = cv2.invertAffineTransform(m_win)
    dsize = (c1 - c0, r1 - r0)
    warped = _warp(np.ascontiguousarray(joint.transpose(1, 2, 0)), inv, dsize)
    return (win, *_normalise(warped))


def _normalise(warped: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Warped (h, w, 3) ``[P(occ), P(exp), valid]`` -> ((2, h, w) float32 ``[P(occ | exp),
    P(exp)]``, bool (h, w) covered), dividing out the validity; zeros where not covered."""
    occ, exp, valid = warped[..., 0], warped[..., 1], warped[..., 2]
    covered = valid > VALID_MIN
    exp_n = np.clip(exp / np.maximum(valid, _EPS), 0.0, 1.0)
    occ_n = np.clip(occ / np.maximum(exp, _EPS), 0.0, 1.0)
    channels = np.stack([np.where(covered, occ_n, 0.0), np.where(covered, exp_n, 0.0)])
    return channels.astype(np.float32, copy=False), covered


def aggregate(old: np.ndarray, new: np.ndarray, covered: np.ndarray, cfg: GlobalMapConfig
              ) -> np.ndarray:
    """Combine a global window with registered values (both (2, h, w) float32).

    ``covered`` (h, w) bool marks the cells the local map covers; others keep ``old``.
    ``"average"``: cells with new P(explored) > ``cfg.threshold`` take ``new`` when
    ``old`` P(explored) == 0, else ``momentum * old + (1 - momentum) * new``.
    ``"max"``: elementwise max over the covered cells. Returns a new (2, h, w) array.
    """
    if cfg.aggregation == "max":
        return np.where(covered, np.maximum(old, new), old)
    update = covered & (new[1] > cfg.threshold)
    empty = old[1] == 0.0
    mom = np.float32(cfg.momentum)
    blended = mom * old + (np.float32(1.0) - mom) * new
    out = np.where(update & empty, new, old)
    return np.where(update & ~empty, blended, out).astype(np.float32, copy=False)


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
    reg = register_window(local_channels, pose, cfg)
    if reg is None:
        return out
    (r0, r1, c0, c1), new, covered = reg
    out[:, r0:r1, c0:c1] = aggregate(out[:, r0:r1, c0:c1], new, covered, cfg)
    return out


# --- queries --------------------------------------------------------------------------------

def planning_obstacles(global_map: np.ndarray, cfg: GlobalMapConfig | None = None,
                       threshold: float = 0.6) -> np.ndarray:
    """Bool (size, size) obstacles for planning: P(occ | exp) > threshold and
    P(exp) > threshold. ``cfg`` only validates the map's shape."""
    _check_global(global_map, cfg)
    return (global_map[0] > threshold) & (global_map[1] > threshold)


def explored_mask(global_map: np.ndarray, threshold: float = 0.6) -> np.ndarray:
    """Bool (size, size): P(explored) > threshold."""
    _check_global(global_map, None)
    return global_map[1] > threshold
