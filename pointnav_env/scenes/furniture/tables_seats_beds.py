"""Builders of tables, seats and beds: table, desk, coffee table, chair, sofa, armchair and
bed."""

from __future__ import annotations

import numpy as np

from pointnav_env.scenes.furniture.assemblies import _apron, _corners, _drawers, _legs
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
from pointnav_env.scenes.furniture.primitives import _aabb, _finish
from pointnav_env.scenes.furniture.specs import _FABRICS, _LINEN, PALETTES, SIZE_RANGES
from pointnav_env.scenes.furniture_model import FurnitureModel


# --- builders: tables, seats, beds ---------------------------------------------------------
def _build_table(rng: np.random.Generator, palette: str | None = None) -> FurnitureModel:
    """Dining table: four legs (0.04-0.06 m) and a 0.025-0.045 m top, maybe an apron whose
    bottom stays above 0.6 m."""
    w, d, h = _draw_size(rng, "table")
    wood = _main_color(rng, "table", palette)
    top_t, leg, inset = _u(rng, 0.025, 0.045), _u(rng, 0.04, 0.06), _u(rng, 0.03, 0.1)
    leg_c = wood if _chance(rng, 0.75) else _jitter(rng, PALETTES["metal_dark"])
    zu = h - top_t
    centres = _corners(w / 2, -d / 2, d / 2, inset, leg)
    parts = [_aabb((-w / 2, -d / 2, zu), (w / 2, d / 2, h), wood)]
    parts += _legs(centres, 0.0, zu, leg, _chance(rng, 0.35), leg_c)
    if _chance(rng, 0.6):
        parts += _apron(centres, zu - _u(rng, 0.05, 0.07), zu, leg, _shade(wood, 0.92))
    return _finish("table", parts)


def _build_desk(rng: np.random.Generator, palette: str | None = None) -> FurnitureModel:
    """Desk: a top on four legs, or on two legs and a drawer pedestal at one side."""
    w, d, h = _draw_size(rng, "desk")
    c = _main_color(rng, "desk", palette)
    top_t, leg, inset = _u(rng, 0.025, 0.04), _u(rng, 0.035, 0.06), _u(rng, 0.02, 0.06)
    zu, round_ = h - top_t, _chance(rng, 0.3)
    parts = [_aabb((-w / 2, -d / 2, zu), (w / 2, d / 2, h), c)]
    centres = _corners(w / 2, -d / 2, d / 2, inset, leg)
    if _chance(rng, 0.5):
        side = 1.0 if _chance(rng, 0.5) else -1.0
        pw = _u(rng, 0.33, 0.4 * w)
        xa, xb = sorted((side * (w / 2 - inset), side * (w / 2 - inset - pw)))
        yf = -d / 2 + 0.03
        parts.append(_aabb((xa, yf, 0.0), (xb, d / 2 - 0.02, zu), c))
        zs = [0.02, 0.45 * zu, 0.72 * zu, zu - 0.005]
        parts += _drawers(xa, xb, zs, 1, yf, 0.015, _shade(c, 0.6), _metal(rng))
        centres = [p for p in centres if p[0] * side < 0]
    parts += _legs(centres, 0.0, zu, leg, round_, c)
    return _finish("desk", parts)


def _build_chair(rng: np.random.Generator, palette: str | None = None) -> FurnitureModel:
    """Chair: four legs (0.03-0.045 m), seat top at 0.43-0.48 m, posts and a panel or slat
    backrest at the back (+Y)."""
    w, d, h = _draw_size(rng, "chair")
    c = _main_color(rng, "chair", palette)
    seat_c = _jitter(rng, PALETTES[_pick(rng, _FABRICS)]) if _chance(rng, 0.4) else c
    st, seat_t = _u(rng, 0.43, 0.48), _u(rng, 0.03, 0.05)
    leg, inset = _u(rng, 0.03, 0.045), _u(rng, 0.005, 0.02)
    centres = _corners(w / 2, -d / 2, d / 2, inset, leg)
    parts = [_aabb((-w / 2, -d / 2, st - seat_t), (w / 2, d / 2, st), seat_c)]
    parts += _legs(centres, 0.0, st - seat_t, leg, _chance(rng, 0.3), c)
    back = [p for p in centres if p[1] > 0]
    parts += _legs(back, st, h, leg, False, c)
    xi, yb = w / 2 - inset - leg, back[0][1]
    if _chance(rng, 0.5):
        z0 = max(st + 0.12, h - _u(rng, 0.15, 0.35))
        parts.append(_aabb((-xi, yb - 0.011, z0), (xi, yb + 0.011, h), c))
    else:
        for z in np.linspace(st + 0.15, h - 0.04, int(rng.integers(2, 4))):
            parts.append(_aabb((-xi, yb - 0.008, z - 0.03), (xi, yb + 0.008, z + 0.03), c))
    return _finish("chair", parts)


def _build_bed(rng: np.random.Generator, palette: str | None = None) -> FurnitureModel:
    """Bed, single (0.9-1.0 m mattress) or double (1.4-1.8 m): base box to 0.3-0.42 m,
    mattress, pillows, a duvet and a headboard at the back (+Y)."""
    double = _chance(rng, 0.5)
    mw = _u(rng, 1.4, 1.8) if double else _u(rng, 0.9, 1.0)
    ml, fm, ht = _u(rng, 1.9, 2.0), _u(rng, 0.02, 0.05), _u(rng, 0.04, 0.08)
    w, d, h = mw + 2 * fm, ml + fm + ht, _u(rng, *SIZE_RANGES["bed"].height)
    c = _main_color(rng, "bed", palette)
    bh, mt = _u(rng, 0.3, 0.42), _u(rng, 0.15, 0.22)
    yb, top = d / 2 - ht, bh + mt
    linen = _jitter(rng, _LINEN, 0.03)
    parts = [_aabb((-w / 2, -d / 2, 0.0), (w / 2, yb, bh), c),
             _aabb((-w / 2, yb, 0.0), (w / 2, d / 2, h), _shade(c, 0.95)),
             _aabb((-mw / 2, -d / 2 + fm, bh), (mw / 2, yb, top), linen)]
    n = 2 if double else 1
    pw, pd, pt = min(_u(rng, 0.5, 0.7), (mw - 0.1) / n), _u(rng, 0.35, 0.45), _u(rng, 0.1, 0.14)
    py1 = yb - 0.04
    for x in np.linspace(-(mw / 2) + mw / (2 * n), mw / 2 - mw / (2 * n), n):
        parts.append(_aabb((x - pw / 2, py1 - pd, top), (x + pw / 2, py1, top + pt), linen))
    drape = 0.8 * fm
    duvet = _jitter(rng, PALETTES[_pick(rng, _FABRICS + ("painted_white",))])
    parts.append(_aabb((-mw / 2 - drape, -d / 2 + fm - drape, top - min(0.12, mt - 0.02)),
                       (mw / 2 + drape, py1 - pd - _u(rng, 0.03, 0.15), top + 0.03), duvet))
    return _finish("bed", parts)


def _build_seating(rng: np.random.Generator, category: str, palette: str | None,
                   seats: int) -> FurnitureModel:
    """Sofa / armchair: solid base, ``seats`` seat cushions at 0.40-0.48 m, back, arms."""
    w, d, h = _draw_size(rng, category)
    fab = _main_color(rng, category, palette)
    cush = _shade(fab, _u(rng, 0.92, 1.06))
    aw = _u(rng, 0.1, 0.22 if seats > 1 else 0.16)
    ah, bt = _u(rng, 0.55, min(0.7, h - 0.08)), _u(rng, 0.15, 0.25)
    st, ct = _u(rng, 0.4, 0.48), _u(rng, 0.1, 0.16)
    bz, parts = 0.0, []
    if _chance(rng, 0.5):
        bz, foot = _u(rng, 0.05, 0.12), _u(rng, 0.04, 0.06)
        feet_c = _jitter(rng, PALETTES[_pick(rng, ("wood_dark", "metal_dark", "wood_medium"))])
        parts += _legs(_corners(w / 2, -d / 2, d / 2, 0.03, foot), 0.0, bz, foot,
                       _chance(rng, 0.5), feet_c)
    xi = w / 2 - aw
    parts += [_aabb((-w / 2, -d / 2, bz), (-xi, d / 2, ah), fab),
              _aabb((xi, -d / 2, bz), (w / 2, d / 2, ah), fab),
              _aabb((-xi, -d / 2, bz), (xi, d / 2 - bt, st - ct), fab),
              _aabb((-xi, d / 2 - bt, bz), (xi, d / 2, h), fab)]
    gap, yb = 0.012, d / 2 - bt
    xs = np.linspace(-xi, xi, seats + 1)
    parts += [_aabb((xa + gap / 2, -d / 2, st - ct), (xb - gap / 2, yb - 0.005, st), cush)
              for xa, xb in zip(xs[:-1], xs[1:], strict=False)]
    if _chance(rng, 0.7):
        t, ztop = _u(rng, 0.1, 0.15), h - _u(rng, 0.04, 0.1)
        parts += [_aabb((xa + gap / 2, yb - t, st), (xb - gap / 2, yb, ztop), cush)
                  for xa, xb in zip(xs[:-1], xs[1:], strict=False)]
    return _finish(category, parts)


def _build_sofa(rng: np.random.Generator, palette: str | None = None) -> FurnitureModel:
    """Sofa with 2-3 seats."""
    return _build_seating(rng, "sofa", palette, int(rng.integers(2, 4)))


def _build_armchair(rng: np.random.Generator, palette: str | None = None) -> FurnitureModel:
    """Armchair: a one-seat sofa."""
    return _build_seating(rng, "armchair", palette, 1)


def _build_coffee_table(rng: np.random.Generator, palette: str | None = None) -> FurnitureModel:
    """Coffee table: four legs (0.035-0.06 m) and a 0.02-0.05 m top at 0.38-0.5 m."""
    w, d, h = _draw_size(rng, "coffee_table")
    c = _main_color(rng, "coffee_table", palette)
    top_t, leg, inset = _u(rng, 0.02, 0.05), _u(rng, 0.035, 0.06), _u(rng, 0.02, 0.08)
    leg_c = c if _chance(rng, 0.7) else _jitter(rng, PALETTES["metal_dark"])
    parts = [_aabb((-w / 2, -d / 2, h - top_t), (w / 2, d / 2, h), c)]
    parts += _legs(_corners(w / 2, -d / 2, d / 2, inset, leg), 0.0, h - top_t, leg,
                   _chance(rng, 0.4), leg_c)
    return _finish("coffee_table", parts)
