"""Planning on the global map: the planning map (OccAnt's rules) and an optimal 8-connected A*.

Grids are bool ``(H, W)`` images on the global map's :class:`~pointnav_env.conventions.GridSpec`
(row toward -Y, column toward +X); cells are ``(row, col)`` integer pairs.

Movement model of :func:`astar`
    8-connected; a cardinal step costs 1 cell, a diagonal step sqrt(2) cells. A diagonal step
    is refused when *both* orthogonal cells it passes between are blocked (no squeezing through
    a diagonal gap between two obstacles); with one of them free it is allowed. Cells outside
    the grid are blocked. The heuristic is the octile distance (admissible and consistent), so
    paths are shortest. Path costs are kept exactly as integer counts ``(cardinal steps,
    diagonal steps)``; ties in f are broken toward the node nearer the goal, which keeps
    open-grid searches close to the path itself.

Implementation
    A* compiled with numba (``cache=True``: the first call in a fresh checkout compiles for a
    few seconds, later processes load the cached machine code in well under a second). The
    open list is a 4-ary heap of int64 keys (f in fixed point, exact for grids up to millions
    of cells, with h in the low bits as the tie-break); a neighbour whose f equals the f being
    expanded is a minimum of the open list and is expanded straight from a stack.
    Libraries considered: ``pyastar2d`` (C++) charges a diagonal step the same as a cardinal
    one (Chebyshev metric: its paths are up to ~30 % longer than the shortest) and has no
    corner rule; ``tcod.path`` takes integer edge costs only (sqrt(2) approximated);
    ``skimage.graph.MCP_Geometric`` is Dijkstra without a heuristic or a corner rule.
    ``python -m experiments.bench_planner`` times this A* against pyastar2d.
"""

from __future__ import annotations

import math

import numba
import numpy as np

from pointnav_env.conventions import GLOBAL_MAP_RESOLUTION

Cell = tuple[int, int]

GOAL_FREE_SIDE: float = 0.25
"""Side (m) of the square around the goal that the planning map forces free."""
GOAL_FREE_RADIUS_CELLS: int = round((GOAL_FREE_SIDE / GLOBAL_MAP_RESOLUTION - 1) / 2)
"""Half-size in cells of that square at the global resolution: 2 (a 5 x 5 = 0.25 m square)."""

_SQRT2 = math.sqrt(2.0)


# --- goal square ---------------------------------------------------------------------------

def goal_square(shape: tuple[int, int], goal_cell: Cell, half_size: int) -> tuple[slice, slice]:
    """Index of the ``(2 * half_size + 1)``-cell square around ``goal_cell``, clipped to
    ``shape`` (empty slices when the goal lies outside)."""
    r, c = int(goal_cell[0]), int(goal_cell[1])
    h = max(int(half_size), 0)
    rows = slice(min(max(r - h, 0), shape[0]), max(min(r + h + 1, shape[0]), 0))
    cols = slice(min(max(c - h, 0), shape[1]), max(min(c + h + 1, shape[1]), 0))
    return rows, cols


# --- A* -------------------------------------------------------------------------------------

@numba.njit(cache=True, inline="always")
def _heap_push(hk: np.ndarray, hn: np.ndarray, size: int, key: int, node: int) -> int:
    """Insert ``(key, node)`` into the 4-ary min-heap of ``size`` items (the arrays must have
    room); returns the new size."""
    i = size
    while i > 0:
        p = (i - 1) >> 2
        if key >= hk[p]:
            break
        hk[i], hn[i] = hk[p], hn[p]
        i = p
    hk[i], hn[i] = key, node
    return size + 1


@numba.njit(cache=True, inline="always")
def _heap_pop(hk: np.ndarray, hn: np.ndarray, size: int) -> tuple[int, int]:
    """Remove the smallest item of the 4-ary heap; returns (its node, new size)."""
    top = hn[0]
    size -= 1
    key, node = hk[size], hn[size]
    i = 0
    while 4 * i + 1 < size:
        best = 4 * i + 1
        best_key = hk[best]
        for j in range(best + 1, min(best + 4, size)):
            if hk[j] < best_key:
                best, best_key = j, hk[j]
        if best_key >= key:
            break
        hk[i], hn[i] = best_key, hn[best]
        i = best
    hk[i], hn[i] = key, node
    return top, size


@numba.njit(cache=True)
def _grow(a: np.ndarray) -> np.ndarray:
    """A copy of ``a`` with twice the length (the tail uninitialised)."""
    out = np.empty(2 * a.shape[0], dtype=a.dtype)
    out[:a.shape[0]] = a
    return out


@numba.njit(cache=True, inline="always")
def _octile(r: int, c: int, gr: int, gc: int) -> tuple[int, int]:
    """Octile distance as (cardinal steps, diagonal steps)."""
    dr, dc = abs(r - gr), abs(c - gc)
    return abs(dr - dc), min(dr, dc)


@numba.njit(cache=True)
def _trace(parent: np.ndarray, start: int, goal: int, width: int) -> np.ndarray:
    """(N, 2) int64 cells of the unpadded grid from ``start`` to ``goal`` following
    ``parent`` links back (indices are flat in the grid padded by one cell, ``width``
    columns wide)."""
    n, v = 1, goal
    while v != start:
        v = parent[v]
        n += 1
    path = np.empty((n, 2), dtype=np.int64)
    v = goal
    for k in range(n - 1, -1, -1):
        path[k, 0], path[k, 1] = v // width - 1, v % width - 1
        v = parent[v]
    return path


def _key_scales(n_cells: int, max_side: int) -> tuple[float, float, int]:
    """``(f_scale, h_scale, h_bits)`` of the int64 heap key
    ``round(f * f_scale) << h_bits | floor(h * h_scale)`` (62 bits): h (< 1.5 * max_side), a
    tie-break only, to 1/32 cell (coarser, down to none, on very large grids); f
    (< 1.5 * (n_cells + max_side)) gets the other bits. Distinct costs ``a + b sqrt(2)`` with
    ``|b| <= n_cells`` differ by more than ``1 / (3 n_cells)`` (as ``|a^2 - 2 b^2| >= 1``),
    which the f resolution is kept below, so the order of costs is exact."""
    f_bits = math.ceil(math.log2(1.5 * (n_cells + max_side) + 1))
    for h_scale in (32.0, 8.0, 1.0, 0.0):
        h_bits = math.ceil(math.log2(1.5 * max_side * h_scale + 1))
        frac_bits = 62 - h_bits - f_bits
        if 2.0 ** frac_bits >= 3.0 * n_cells:
            return 2.0 ** frac_bits, h_scale, h_bits
    raise ValueError(f"grid of {n_cells} cells is too large for exact A* keys")


@numba.njit(cache=True)
def _astar_kernel(trav: np.ndarray, start: int, goal: int, f_scale: float, h_scale: float,
                  h_bits: int) -> np.ndarray:
    """A* on a uint8 grid padded with a blocked one-cell border, ``trav`` (H + 2, W + 2);
    ``start`` / ``goal`` are flat padded indices. A node whose f equals the f being expanded
    is a minimum of the open list, so it goes on a stack and is expanded at once, skipping the
    heap. Returns the (N, 2) path in unpadded cells, or (0, 2) when the goal is unreachable."""
    width, flat = trav.shape[1], trav.ravel()
    dr8 = np.array([-1, 1, 0, 0, -1, -1, 1, 1])  # N, S, W, E, NW, NE, SW, SE
    dc8 = np.array([0, 0, -1, 1, -1, 1, -1, 1])
    off = dr8 * width + dc8
    state = np.zeros(flat.shape[0], dtype=np.uint8)  # 0 new, 1 open, 2 closed
    g = np.empty((flat.shape[0], 2), dtype=np.int32)  # best (cardinal, diagonal) steps
    parent = np.empty(flat.shape[0], dtype=np.int32)
    hk, hn = np.empty(4096, dtype=np.int64), np.empty(4096, dtype=np.int32)
    stack, sp, f_cur = np.empty(256, dtype=np.int32), 0, -1
    gr, gc = goal // width, goal % width
    g[start, 0], g[start, 1], state[start], parent[start] = 0, 0, 1, start
    size = _heap_push(hk, hn, 0, 0, start)
    while size > 0 or sp > 0:
        if sp > 0:
            sp -= 1
            cur = stack[sp]
        else:
            f_cur = hk[0] >> h_bits
            cur, size = _heap_pop(hk, hn, size)
        if state[cur] == 2:
            continue  # a stale duplicate
        if cur == goal:
            return _trace(parent, start, goal, width)
        state[cur] = 2
        r, c, ca, cb = cur // width, cur % width, g[cur, 0], g[cur, 1]
        for k in range(8):
            nxt = cur + off[k]
            if flat[nxt] == 0 or state[nxt] == 2:
                continue
            diag = k >= 4
            if diag and flat[cur + dr8[k] * width] == 0 and flat[cur + dc8[k]] == 0:
                continue  # squeezing between two blocked orthogonal cells
            na, nb = ca + (0 if diag else 1), cb + (1 if diag else 0)
            if state[nxt] == 1 and na + nb * _SQRT2 >= g[nxt, 0] + g[nxt, 1] * _SQRT2:
                continue
            g[nxt, 0], g[nxt, 1], state[nxt], parent[nxt] = na, nb, 1, cur
            ha, hb = _octile(r + dr8[k], c + dc8[k], gr, gc)
            if size == hk.shape[0]:  # (checked before the stack: measurably faster code)
                hk, hn = _grow(hk), _grow(hn)
            fq = np.int64(((na + ha) + (nb + hb) * _SQRT2) * f_scale + 0.5)
            if fq == f_cur:
                if sp == stack.shape[0]:
                    stack = _grow(stack)
                stack[sp], sp = nxt, sp + 1
                continue
            key = (fq << h_bits) | np.int64((ha + hb * _SQRT2) * h_scale)
            size = _heap_push(hk, hn, size, key, nxt)
    return np.empty((0, 2), dtype=np.int64)


def _check_cell(name: str, cell: Cell, shape: tuple[int, int]) -> tuple[int, int]:
    """``cell`` as two ints inside ``shape``; a clear error otherwise."""
    r, c = int(cell[0]), int(cell[1])
    if not (0 <= r < shape[0] and 0 <= c < shape[1]):
        raise ValueError(f"{name} cell {tuple(cell)} lies outside the {shape} grid")
    return r, c


def astar(traversable: np.ndarray, start: Cell, goal: Cell) -> np.ndarray | None:
    """Shortest 8-connected path on a grid (see the module docstring for the movement model).

    Args:
        traversable: bool (H, W), True where the agent may go.
        start, goal: ``(row, col)`` cells inside the grid.

    Returns:
        int64 (N, 2) ``(row, col)`` cells from ``start`` to ``goal`` inclusive (N = 1 when they
        coincide), or None when the goal is blocked or unreachable. A blocked ``start`` is
        allowed: the agent may step out of it (e.g. when a collision patch covers its cell).
    """
    trav = np.asarray(traversable)
    if trav.ndim != 2:
        raise ValueError(f"traversable must be a 2-D bool grid, got shape {trav.shape}")
    if trav.size >= 2**31:
        raise ValueError(f"grid {trav.shape} is too large for int32 cell indices")
    s = _check_cell("start", start, trav.shape)
    g = _check_cell("goal", goal, trav.shape)
    if not trav[g]:
        return None
    padded = np.zeros((trav.shape[0] + 2, trav.shape[1] + 2), dtype=np.uint8)
    padded[1:-1, 1:-1] = trav
    width = padded.shape[1]
    path = _astar_kernel(padded, (s[0] + 1) * width + s[1] + 1, (g[0] + 1) * width + g[1] + 1,
                         *_key_scales(padded.size, max(padded.shape)))
    return path if len(path) else None


def path_length(path: np.ndarray) -> float:
    """Length of an (N, 2) cell path in cells (sum of the step lengths)."""
    steps = np.diff(np.asarray(path, dtype=np.float64), axis=0)
    return float(np.hypot(steps[:, 0], steps[:, 1]).sum())
