"""Builders of bathroom fixtures: toilet, bathtub and sink."""

from __future__ import annotations

import numpy as np

from pointnav_env.scenes.furniture.assemblies import _doors, _hollow
from pointnav_env.scenes.furniture.draws import (
    _chance,
    _draw_size,
    _jitter,
    _main_color,
    _metal,
    _pick,
    _shade,
    _u,
)
from pointnav_env.scenes.furniture.primitives import _aabb, _cylinder, _finish, _frustum
from pointnav_env.scenes.furniture.specs import PALETTES
from pointnav_env.scenes.furniture_model import FurnitureModel


# --- builders: bathroom --------------------------------------------------------------------
def _build_toilet(rng: np.random.Generator, palette: str | None = None) -> FurnitureModel:
    """Toilet: pedestal, elliptic bowl and seat at 0.38-0.43 m, cistern at the back (+Y)."""
    w, d, h = _draw_size(rng, "toilet")
    c = _main_color(rng, "toilet", palette)
    seat_c = c if _chance(rng, 0.8) else _jitter(rng, PALETTES["wood_light"])
    td, bz = _u(rng, 0.15, 0.2), _u(rng, 0.35, 0.39)
    back = d / 2 - td + 0.05
    ry, yc, rx = (back + d / 2) / 2, (back - d / 2) / 2, w / 2 * _u(rng, 0.85, 0.95)
    pz = _u(rng, 0.18, 0.24)
    parts = [_frustum((0.0, yc + 0.05), 0.0, pz, (0.55 * rx, 0.6 * ry), (0.6 * rx, 0.7 * ry), c),
             _frustum((0.0, yc), pz, bz, (0.75 * rx, 0.8 * ry), (rx, ry), c),
             _frustum((0.0, yc), bz, bz + 0.03, (rx, ry), (rx, ry), seat_c),
             _aabb((-0.1, d / 2 - td, 0.0), (0.1, d / 2, bz), c),
             _aabb((-w / 2, d / 2 - td, bz + 0.01), (w / 2, d / 2, h), c)]
    return _finish("toilet", parts)


def _build_bathtub(rng: np.random.Generator, palette: str | None = None) -> FurnitureModel:
    """Bathtub (1.5-1.8 x 0.7-0.8 m, ~0.55 m high): hollow top, 0.06-0.1 m rim, a drain."""
    w, d, h = _draw_size(rng, "bathtub")
    c = _main_color(rng, "bathtub", palette)
    wall, bottom = _u(rng, 0.06, 0.1), _u(rng, 0.1, 0.15)
    parts = _hollow(-w / 2, w / 2, -d / 2, d / 2, 0.0, h, wall, bottom, c)
    side = 1.0 if _chance(rng, 0.5) else -1.0
    parts.append(_cylinder((side * (w / 2 - wall - 0.12), 0.0), bottom, bottom + 0.004, 0.03,
                           _metal(rng)))
    return _finish("bathtub", parts)


def _build_sink(rng: np.random.Generator, palette: str | None = None) -> FurnitureModel:
    """Bathroom sink: vanity cabinet with 1-2 doors, countertop, vessel basin, tap."""
    w, d, _ = _draw_size(rng, "sink")
    c = _main_color(rng, "sink", palette)
    ceramic = _jitter(rng, PALETTES["ceramic_white"], 0.03)
    top_c = _jitter(rng, PALETTES[_pick(rng, ("stone_light", "stone_dark", "ceramic_white"))])
    cab_h, ct = _u(rng, 0.66, 0.76), _u(rng, 0.02, 0.035)
    zt, yf, metal = cab_h + ct, -d / 2 + 0.025, _metal(rng)
    bw, bd = _u(rng, 0.35, min(0.5, w - 0.1)), _u(rng, 0.3, min(0.4, d - 0.1))
    bh = _u(rng, 0.12, 0.16)
    by0 = -d / 2 + 0.04
    parts = [_aabb((-w / 2 + 0.01, yf, 0.0), (w / 2 - 0.01, d / 2, cab_h), c),
             _aabb((-w / 2, -d / 2, cab_h), (w / 2, d / 2, zt), top_c)]
    parts += _doors(-w / 2 + 0.01, w / 2 - 0.01, 0.05, cab_h - 0.02, 1 if w < 0.7 else 2, yf,
                    0.015, cab_h - 0.16, _shade(c, 0.6), metal)
    parts += _hollow(-bw / 2, bw / 2, by0, by0 + bd, zt, zt + bh, 0.015, 0.02, ceramic)
    ty, tz = by0 + bd + 0.03, zt + bh + _u(rng, 0.04, 0.1)
    parts += [_cylinder((0.0, ty), zt, tz, 0.014, metal),
              _aabb((-0.01, ty - _u(rng, 0.08, 0.12), tz - 0.02), (0.01, ty, tz), metal)]
    return _finish("sink", parts)
