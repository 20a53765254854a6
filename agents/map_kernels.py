"""Compiled inner loops of map registration (numba, ``cache=True``): the splat of a local
map's samples into global cells and its aggregation into the global window, one pass over the
samples and one over the window instead of numpy's bincounts, ``maximum.at`` and a dozen
window-sized temporaries. Semantics are those documented in :mod:`agents.global_map` (and
checked there against a numpy formulation, ``tests/test_map_kernels.py``), with the same
float32 / float64 arithmetic, so maps are equal bit for bit.

Written here rather than with a library: no well-kept package fuses "max of one channel, mean
of another, count" over scattered samples with OccAnt's moving-average rule, and numpy's
unfused version was half of a render-free step (``IndoMapNav-v0``)."""

from __future__ import annotations

import numba
import numpy as np


@numba.njit(cache=True, nogil=True)
def splat_aggregate(window: np.ndarray, occ: np.ndarray, explored: np.ndarray, repeat: int,
                    m: np.ndarray, r0: int, c0: int, min_samples: int, eps: float,
                    average: bool, threshold: float, momentum: float) -> None:
    """Register a local map into a global window, in place.

    Args:
        window: (2, h, w) float32 ``[P(occ | exp), P(exp)]`` view of the global map, whose
            top-left cell is global cell (``r0``, ``c0``).
        occ, explored: (n, n) float32 P(occ | exp) and P(exp) of the local map; each local
            cell counts as ``repeat`` x ``repeat`` samples (upsampling by repetition).
        m: (2, 3) float64 affine from upsampled local pixels [col, row, 1] to global grid
            pixels [col, row] (cell centres at integers); a sample lands in the cell its
            centre rounds to (half to even); samples outside the window are dropped.
        min_samples: samples a cell needs to count as covered.
        eps: floor of the mean P(exp) that divides the max joint occupancy.
        average: OccAnt's moving average (True) or the elementwise max (False).
        threshold, momentum: the average's update threshold on P(exp) and old-value weight.

    Per covered cell: P(exp) = the float64 mean of its samples' P(exp), as float32;
    P(occ | exp) = clip(max of P(occ | exp) * P(exp) / max(P(exp), eps), 0, 1), float32;
    then aggregated.
    """
    h, w = window.shape[1], window.shape[2]
    count = np.zeros((h, w), np.int64)
    exp_sum = np.zeros((h, w), np.float64)
    occ_max = np.zeros((h, w), np.float32)
    n = occ.shape[0] * repeat
    for row in range(n):
        for col in range(n):
            u = (col * m[0, 0] + row * m[0, 1]) + m[0, 2]
            v = (col * m[1, 0] + row * m[1, 1]) + m[1, 2]
            c = np.int64(np.rint(u)) - c0
            r = np.int64(np.rint(v)) - r0
            if r < 0 or r >= h or c < 0 or c >= w:
                continue
            i, j = (row, col) if repeat == 1 else (row // repeat, col // repeat)
            e = explored[i, j]
            joint = occ[i, j] * e
            count[r, c] += 1
            exp_sum[r, c] += np.float64(e)
            if joint > occ_max[r, c]:
                occ_max[r, c] = joint
    _aggregate(window, count, exp_sum, occ_max, min_samples, eps, average, threshold,
               momentum)


@numba.njit(cache=True, nogil=True)
def _aggregate(window: np.ndarray, count: np.ndarray, exp_sum: np.ndarray,
               occ_max: np.ndarray, min_samples: int, eps: float, average: bool,
               threshold: float, momentum: float) -> None:
    """The per-cell half of :func:`splat_aggregate`: covered cells' values, aggregated."""
    h, w = count.shape
    eps32, thr32, mom32 = np.float32(eps), np.float32(threshold), np.float32(momentum)
    one, zero = np.float32(1.0), np.float32(0.0)
    for r in range(h):
        for c in range(w):
            n = count[r, c]
            if n < min_samples:
                continue
            exp = np.float32(exp_sum[r, c] / n)
            occ = occ_max[r, c] / max(exp, eps32)
            occ = min(max(occ, zero), one)
            old_occ, old_exp = window[0, r, c], window[1, r, c]
            if not average:
                window[0, r, c] = max(old_occ, occ)
                window[1, r, c] = max(old_exp, exp)
            elif exp > thr32:
                if old_exp == zero:
                    window[0, r, c], window[1, r, c] = occ, exp
                else:
                    window[0, r, c] = mom32 * old_occ + (one - mom32) * occ
                    window[1, r, c] = mom32 * old_exp + (one - mom32) * exp


@numba.njit(cache=True, nogil=True)
def refresh_map_bits(bits: np.ndarray, window: np.ndarray, threshold: float, kept: int) -> None:
    """Rewrite bits 0-2 (obstacle, free, explored) of a uint8 bit-plane window from the
    global map window, keeping the bits in the ``kept`` mask, in place.

    Args:
        bits: (h, w) uint8 window of the bit planes.
        window: (2, h, w) float32 ``[P(occ | exp), P(exp)]`` of the same cells.
        threshold: explored = P(exp) > threshold; obstacle = explored and P(occ | exp) >
            threshold (:func:`agents.global_map.obstacle_mask`); free = explored, not
            obstacle.
        kept: mask of the bits left as they are.
    """
    thr = np.float32(threshold)
    for r in range(bits.shape[0]):
        for c in range(bits.shape[1]):
            explored = window[1, r, c] > thr
            obstacle = explored and window[0, r, c] > thr
            value = (bits[r, c] & kept) | (1 if obstacle else 0)
            if explored:
                value |= 4 if obstacle else 6
            bits[r, c] = value


@numba.njit(cache=True, nogil=True)
def unpack_planes(bits: np.ndarray, planes: int, pool: int) -> np.ndarray:
    """(H, W) uint8 bit planes -> (planes, H / pool, W / pool) uint8 in {0, 255}: channel k
    is bit k of the bitwise OR of each ``pool`` x ``pool`` block (pool 1: each cell)."""
    h, w = bits.shape[0] // pool, bits.shape[1] // pool
    rows = np.zeros((h, bits.shape[1]), np.uint8)  # OR over each block's rows
    for r in range(h):
        for i in range(r * pool, (r + 1) * pool):
            for c in range(bits.shape[1]):
                rows[r, c] |= bits[i, c]
    pooled = np.zeros((h, w), np.uint8)  # then over its columns
    for r in range(h):
        for c in range(w):
            for j in range(c * pool, (c + 1) * pool):
                pooled[r, c] |= rows[r, j]
    out = np.empty((planes, h, w), np.uint8)
    for k in range(planes):
        for r in range(h):
            for c in range(w):
                out[k, r, c] = ((pooled[r, c] >> k) & 1) * 255
    return out
