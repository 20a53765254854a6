"""Builders of storage furniture: nightstand, dresser, wardrobe, bookcase, shelf, kitchen
counter, fridge and TV stand."""

from __future__ import annotations

import numpy as np

from pointnav_env.scenes.furniture.assemblies import (
    _corners,
    _doors,
    _drawers,
    _handle,
    _hseam,
    _legs,
    _vseam,
)
from pointnav_env.scenes.furniture.draws import (
    _chance,
    _draw_size,
    _jitter,
    _jitter_many,
    _main_color,
    _metal,
    _pick,
    _shade,
    _u,
)
from pointnav_env.scenes.furniture.primitives import _BOX_TRIS, _aabb, _box, _finish, _Part
from pointnav_env.scenes.furniture.specs import _BOOKS, _PROUD, _SCREEN, PALETTES, SIZE_RANGES
from pointnav_env.scenes.furniture_model import FurnitureModel


# --- builders: storage ---------------------------------------------------------------------
def _build_cabinet(rng: np.random.Generator, category: str, palette: str | None,
                   rows: tuple[int, int], legs_p: float) -> FurnitureModel:
    """Nightstand / dresser: a chest of 1-5 drawer rows, on the floor or on short legs."""
    w, d, h = _draw_size(rng, category)
    c = _main_color(rng, category, palette)
    hp = _u(rng, 0.012, 0.022)
    yf, parts = -d / 2 + hp, []
    z0 = 0.0
    if _chance(rng, legs_p):
        z0, leg = _u(rng, 0.1, 0.18), _u(rng, 0.03, 0.045)
        cs = _corners(w / 2, yf, d / 2, _u(rng, 0.0, 0.03), leg)
        parts += _legs(cs, 0.0, z0, leg, _chance(rng, 0.4), _shade(c, 0.9))
    parts.append(_aabb((-w / 2, yf, z0), (w / 2, d / 2, h), c))
    n = int(rng.integers(rows[0], rows[1] + 1))
    cols = 2 if w >= 1.1 else 1
    plinth = 0.0 if z0 > 0 else _u(rng, 0.04, 0.08)
    zs = list(np.linspace(z0 + plinth, h - 0.02, n + 1))
    if plinth:
        parts.append(_aabb((-w / 2, yf - _PROUD, 0.0), (w / 2, yf, plinth), _shade(c, 0.7)))
    parts += _drawers(-w / 2, w / 2, zs, cols, yf, hp, _shade(c, 0.6), _metal(rng))
    return _finish(category, parts)


def _build_nightstand(rng: np.random.Generator, palette: str | None = None) -> FurnitureModel:
    """Nightstand: 1-2 drawers, standing on the floor or on four 0.1-0.18 m legs."""
    return _build_cabinet(rng, "nightstand", palette, (1, 2), 0.45)


def _build_dresser(rng: np.random.Generator, palette: str | None = None) -> FurnitureModel:
    """Dresser (chest of drawers, 0.8-1.2 m): 3-5 rows, two columns when wide."""
    return _build_cabinet(rng, "dresser", palette, (3, 5), 0.35)


def _build_wardrobe(rng: np.random.Generator, palette: str | None = None) -> FurnitureModel:
    """Wardrobe (1.8-2.2 m): carcass, plinth, 2-4 doors with seams and bar handles, maybe a
    row of top cupboards."""
    w, d, h = _draw_size(rng, "wardrobe")
    c = _main_color(rng, "wardrobe", palette)
    hp, plinth = _u(rng, 0.015, 0.03), _u(rng, 0.05, 0.1)
    yf, seam, metal = -d / 2 + hp, _shade(c, 0.6), _metal(rng)
    n = max(2, int(round(w / 0.5)))
    parts = [_aabb((-w / 2, yf, 0.0), (w / 2, d / 2, h), c),
             _aabb((-w / 2, yf - _PROUD, 0.0), (w / 2, yf, plinth), _shade(c, 0.7))]
    z1 = h - 0.01
    if _chance(rng, 0.5):
        z1 = h - _u(rng, 0.35, 0.45)
        parts.append(_hseam(z1, -w / 2, w / 2, yf, seam))
        xs = np.linspace(-w / 2, w / 2, n + 1)[1:-1]
        parts += [_vseam(x, z1, h - 0.01, yf, seam) for x in xs]
    parts += _doors(-w / 2, w / 2, plinth, z1, n, yf, hp, _u(rng, 1.0, 1.1), seam, metal)
    return _finish("wardrobe", parts)


def _books(rng: np.random.Generator, x0: float, x1: float, z0: float, gap: float,
           y_back: float, max_depth: float, max_books: int = 14) -> list[_Part]:
    """Up to ``max_books`` upright book boxes (0.018-0.05 m thick, 60-90 % of the ``gap``
    above the board at ``z0``, m), standing against ``y_back`` in runs with a few gaps;
    a fifth of the shelves stay empty. Drawn in one batch: a single multi-coloured part."""
    if _chance(rng, 0.2):
        return []
    n = max_books
    widths = rng.uniform(0.018, 0.05, n)
    skips = np.where(rng.random(n) < 0.12, rng.uniform(0.04, 0.2, n), 0.0)
    left = x0 + _u(rng, 0.0, 0.15) * (x1 - x0) + np.cumsum(
        skips + np.concatenate([[0.0], widths[:-1] + rng.uniform(0.0, 0.003, n - 1)]))
    heights, depths = gap * rng.uniform(0.6, 0.9, n), rng.uniform(0.14, max_depth, n)
    rgb = np.asarray(_BOOKS, dtype=float)[rng.integers(len(_BOOKS), size=n)]
    colors = _jitter_many(rng, rgb, 0.1)
    keep = left + widths <= x1 - 0.004
    if not keep.any():
        return []
    lo = np.column_stack([left, y_back - depths, np.full(n, z0)])[keep]
    hi = np.column_stack([left + widths, np.full(n, y_back), z0 + heights])[keep]
    tris = _BOX_TRIS[None] * (hi - lo)[:, None, None, :] + ((lo + hi) / 2)[:, None, None, :]
    return [_Part(tris.reshape(-1, 3, 3), np.repeat(colors[keep], 12, axis=0))]


def _build_shelving(rng: np.random.Generator, category: str,
                    palette: str | None) -> FurnitureModel:
    """Bookcase / shelf: sides, top, plinth, back panel, 0.3-0.4 m compartments with books."""
    w, d, h = _draw_size(rng, category)
    c = _main_color(rng, category, palette)
    pt, plinth, bk = _u(rng, 0.016, 0.025), _u(rng, 0.04, 0.09), 0.008
    xi = w / 2 - pt
    parts = [_aabb((-w / 2, -d / 2, 0.0), (-xi, d / 2, h), c),
             _aabb((xi, -d / 2, 0.0), (w / 2, d / 2, h), c),
             _aabb((-xi, -d / 2, h - pt), (xi, d / 2, h), c),
             _aabb((-xi, -d / 2, 0.0), (xi, d / 2, plinth), _shade(c, 0.9)),
             _aabb((-xi, d / 2 - bk, plinth), (xi, d / 2, h - pt), _shade(c, 0.85))]
    inner = h - pt - plinth
    n = max(2, int(round(inner / _u(rng, 0.3, 0.4))))
    bounds = plinth + inner * np.arange(1, n) / n
    parts += [_aabb((-xi, -d / 2, z - pt / 2), (xi, d / 2 - bk, z + pt / 2), c) for z in bounds]
    floors = [plinth] + [z + pt / 2 for z in bounds]
    ceilings = [z - pt / 2 for z in bounds] + [h - pt]
    for z0, z1 in zip(floors, ceilings, strict=False):
        parts += _books(rng, -xi, xi, z0, z1 - z0, d / 2 - bk, min(0.26, d - bk - 0.02))
    return _finish(category, parts)


def _build_bookcase(rng: np.random.Generator, palette: str | None = None) -> FurnitureModel:
    """Tall bookcase (1.6-2.2 m), open shelves with books; blocks the view."""
    return _build_shelving(rng, "bookcase", palette)


def _build_shelf(rng: np.random.Generator, palette: str | None = None) -> FurnitureModel:
    """Low open shelf unit (0.7-1.2 m) with books."""
    return _build_shelving(rng, "shelf", palette)


def _build_kitchen_counter(rng: np.random.Generator,
                           palette: str | None = None) -> FurnitureModel:
    """Kitchen base units (0.9 m high, 0.6 m deep), solid to the floor: a worktop
    overhanging 0.02-0.03 m at the front, drawer and door seams, handles, maybe a hob."""
    w, d, _ = _draw_size(rng, "kitchen_counter")
    c = _main_color(rng, "kitchen_counter", palette)
    top_c = _jitter(rng, PALETTES[_pick(rng, ("stone_light", "stone_dark", "wood_medium",
                                              "wood_light"))])
    h_top, wt, ov = _u(rng, 0.875, 0.915), _u(rng, 0.03, 0.04), _u(rng, 0.02, 0.03)
    hc, dz, plinth = h_top - wt, _u(rng, 0.14, 0.18), _u(rng, 0.08, 0.12)
    yf, seam, metal = -d / 2 + ov, _shade(c, 0.6), _metal(rng)
    n = max(2, int(round(w / 0.6)))
    xs = np.linspace(-w / 2, w / 2, n + 1)
    parts = [_aabb((-w / 2, -d / 2, hc), (w / 2, d / 2, h_top), top_c),
             _aabb((-w / 2, yf, 0.0), (w / 2, d / 2, hc), c),
             _aabb((-w / 2, yf - _PROUD, 0.0), (w / 2, yf, plinth), _shade(c, 0.55)),
             _hseam(hc - dz, -w / 2, w / 2, yf, seam)]
    parts += [_vseam(x, plinth, hc, yf, seam) for x in xs[1:-1]]
    bar, proud = min(0.3, 0.5 * (xs[1] - xs[0])), 0.8 * ov
    for xa, xb in zip(xs[:-1], xs[1:], strict=False):
        parts.append(_handle((xa + xb) / 2, hc - dz / 2, bar, False, yf, proud, metal))
        parts.append(_handle((xa + xb) / 2, hc - dz - 0.06, bar, False, yf, proud, metal))
    if _chance(rng, 0.4):
        i = int(rng.integers(n))
        xc, hw = (xs[i] + xs[i + 1]) / 2, min(0.29, (xs[1] - xs[0]) / 2 - 0.02)
        parts.append(_aabb((xc - hw, -0.25, h_top), (xc + hw, 0.25, h_top + 0.006),
                           _jitter(rng, _SCREEN, 0.05)))
    return _finish("kitchen_counter", parts)


def _build_fridge(rng: np.random.Generator, palette: str | None = None) -> FurnitureModel:
    """Fridge-freezer (1.7-2.0 m): body, door split (freezer at the top or bottom), long
    vertical handles on one side; blocks the view."""
    w, d, h = _draw_size(rng, "fridge")
    c = _main_color(rng, "fridge", palette)
    hp = _u(rng, 0.03, 0.05)
    yf, seam = -d / 2 + hp, _shade(c, 0.55)
    handle_c = _metal(rng) if _chance(rng, 0.6) else _shade(c, 0.85)
    split = _u(rng, 0.6, 0.8) if _chance(rng, 0.5) else h - _u(rng, 0.45, 0.55)
    side = 1.0 if _chance(rng, 0.5) else -1.0
    x = side * (w / 2 - 0.05)
    lo, up = min(0.5, 0.5 * split), min(0.5, 0.5 * (h - split))
    parts = [_aabb((-w / 2, yf, 0.0), (w / 2, d / 2, h), c),
             _hseam(split, -w / 2, w / 2, yf, seam),
             _aabb((-w / 2 + 0.03, yf - _PROUD, 0.0), (w / 2 - 0.03, yf, 0.06), seam),
             _handle(x, split - 0.06 - lo / 2, lo, True, yf, hp, handle_c),
             _handle(x, split + 0.06 + up / 2, up, True, yf, hp, handle_c)]
    return _finish("fridge", parts)


def _build_tv_stand(rng: np.random.Generator, palette: str | None = None) -> FurnitureModel:
    """TV stand: low cabinet (0.4-0.55 m) with doors, and a flat TV on a foot whose top is
    at 1.1-1.3 m; the screen faces -Y."""
    tv_top, cab_h, foot = _u(rng, 1.1, 1.3), _u(rng, 0.4, 0.55), _u(rng, 0.05, 0.12)
    panel_h = tv_top - cab_h - foot
    panel_w = (panel_h - 0.03) / 0.5625
    w = _u(rng, max(1.0, panel_w + 0.1), 2.0)
    d = _u(rng, *SIZE_RANGES["tv_stand"].depth)
    c = _main_color(rng, "tv_stand", palette)
    hp = 0.015
    yf = -d / 2 + hp
    parts, z0 = [], 0.0
    if _chance(rng, 0.3):
        z0, leg = _u(rng, 0.08, 0.15), _u(rng, 0.03, 0.045)
        parts += _legs(_corners(w / 2, yf, d / 2, 0.02, leg), 0.0, z0, leg, True, _shade(c, 0.9))
    parts.append(_aabb((-w / 2, yf, z0), (w / 2, d / 2, cab_h), c))
    n = max(2, int(round(w / 0.5)))
    parts += _doors(-w / 2, w / 2, z0 + 0.02, cab_h - 0.02, n, yf, hp, (z0 + cab_h) / 2,
                    _shade(c, 0.6), _metal(rng))
    body, pt = _jitter(rng, (38, 38, 41), 0.05), _u(rng, 0.03, 0.06)
    bez, z1 = _u(rng, 0.01, 0.02), cab_h + foot
    parts += [_box((0.34, 0.2, 0.012), (0.0, 0.0, cab_h + 0.006), body),
              _aabb((-0.04, pt / 2, cab_h + 0.012), (0.04, pt / 2 + 0.03, z1 + 0.15), body),
              _aabb((-panel_w / 2, -pt / 2, z1), (panel_w / 2, pt / 2, tv_top), body),
              _aabb((-panel_w / 2 + bez, -pt / 2 - 0.002, z1 + 1.5 * bez),
                    (panel_w / 2 - bez, -pt / 2, tv_top - bez), _jitter(rng, _SCREEN, 0.03))]
    return _finish("tv_stand", parts)
