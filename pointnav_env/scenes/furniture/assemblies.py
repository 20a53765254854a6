"""Reusable assemblies of primitives: legs and aprons, seams, bar handles, drawer and door
fronts, and open-topped (hollow) boxes."""

from __future__ import annotations

from collections.abc import Sequence

import numpy as np

from pointnav_env.scenes.furniture.primitives import _aabb, _cylinder, _Part
from pointnav_env.scenes.furniture.specs import _BAR, _PROUD, _SEAM


# --- reusable assemblies -------------------------------------------------------------------
def _corners(x_half: float, y0: float, y1: float, inset: float,
             size: float) -> list[tuple[float, float]]:
    """Centres of four legs of ``size`` (m) inset from the rectangle [-x_half, x_half] x
    [y0, y1]."""
    a = x_half - inset - size / 2.0
    return [(sx * a, y) for sx in (-1.0, 1.0)
            for y in (y0 + inset + size / 2.0, y1 - inset - size / 2.0)]


def _legs(centres: Sequence[tuple[float, float]], z0: float, z1: float, size: float,
          round_: bool, color: np.ndarray) -> list[_Part]:
    """Vertical legs of cross-section ``size`` (m; diameter if ``round_``) from z0 to z1."""
    if round_:
        return [_cylinder(c, z0, z1, size / 2.0, color) for c in centres]
    return [_aabb((x - size / 2, y - size / 2, z0), (x + size / 2, y + size / 2, z1), color)
            for x, y in centres]


def _apron(centres: Sequence[tuple[float, float]], z0: float, z1: float, size: float,
           color: np.ndarray, thick: float = 0.02) -> list[_Part]:
    """Rails between four corner legs (as from :func:`_corners`) just under a top."""
    xs = sorted({c[0] for c in centres})
    ys = sorted({c[1] for c in centres})
    h = size / 2.0
    parts = [_aabb((xs[0] + h, y - thick / 2, z0), (xs[1] - h, y + thick / 2, z1), color)
             for y in ys]
    parts += [_aabb((x - thick / 2, ys[0] + h, z0), (x + thick / 2, ys[1] - h, z1), color)
              for x in xs]
    return parts


def _vseam(x: float, z0: float, z1: float, y: float, color: np.ndarray) -> _Part:
    """A vertical seam line standing just in front of the face at ``y``."""
    return _aabb((x - _SEAM / 2, y - _PROUD, z0), (x + _SEAM / 2, y, z1), color)


def _hseam(z: float, x0: float, x1: float, y: float, color: np.ndarray) -> _Part:
    """A horizontal seam line standing just in front of the face at ``y``."""
    return _aabb((x0, y - _PROUD, z - _SEAM / 2), (x1, y, z + _SEAM / 2), color)


def _handle(x: float, z: float, length: float, vertical: bool, y: float, proud: float,
            color: np.ndarray) -> _Part:
    """A bar handle centred at (x, z), ``proud`` m in front of the face at ``y``."""
    sx, sz = (_BAR, length) if vertical else (length, _BAR)
    return _aabb((x - sx / 2, y - proud, z - sz / 2), (x + sx / 2, y, z + sz / 2), color)


def _drawers(x0: float, x1: float, zs: Sequence[float], cols: int, y: float, proud: float,
             seam: np.ndarray, metal: np.ndarray) -> list[_Part]:
    """Drawer fronts on the face at ``y``: rows between consecutive heights ``zs`` (m),
    ``cols`` columns, seams between them and a bar handle on each."""
    xb = np.linspace(x0, x1, cols + 1)
    parts = [_hseam(z, x0, x1, y, seam) for z in zs[1:-1]]
    parts += [_vseam(x, zs[0], zs[-1], y, seam) for x in xb[1:-1]]
    bar = min(0.22, 0.4 * (xb[1] - xb[0]))
    for za, zb in zip(zs[:-1], zs[1:], strict=False):
        zc = zb - min(0.06, 0.4 * (zb - za))
        parts += [_handle((xa + xc) / 2, zc, bar, False, y, proud, metal)
                  for xa, xc in zip(xb[:-1], xb[1:], strict=False)]
    return parts


def _doors(x0: float, x1: float, z0: float, z1: float, n: int, y: float, proud: float,
           handle_z: float, seam: np.ndarray, metal: np.ndarray) -> list[_Part]:
    """``n`` doors side by side on the face at ``y`` with vertical handles near the meeting
    edges of door pairs, centred at ``handle_z`` (m)."""
    xb = np.linspace(x0, x1, n + 1)
    parts = [_vseam(x, z0, z1, y, seam) for x in xb[1:-1]]
    length = min(0.3, 0.35 * (z1 - z0))
    inset = min(0.04, 0.2 * (xb[1] - xb[0]))
    for i in range(n):
        right = i % 2 == 0 and (i + 1 < n or n == 1)
        x = xb[i + 1] - inset if right else xb[i] + inset
        parts.append(_handle(x, handle_z, length, True, y, proud, metal))
    return parts


def _hollow(x0: float, x1: float, y0: float, y1: float, z0: float, z1: float, wall: float,
            bottom: float, color: np.ndarray) -> list[_Part]:
    """An open-topped box (tub, basin): a bottom slab and four walls of thickness ``wall``."""
    zb = z0 + bottom
    return [_aabb((x0, y0, z0), (x1, y1, zb), color),
            _aabb((x0, y0, zb), (x1, y0 + wall, z1), color),
            _aabb((x0, y1 - wall, zb), (x1, y1, z1), color),
            _aabb((x0, y0 + wall, zb), (x0 + wall, y1 - wall, z1), color),
            _aabb((x1 - wall, y0 + wall, zb), (x1, y1 - wall, z1), color)]
