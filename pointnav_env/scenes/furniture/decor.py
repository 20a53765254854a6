"""Builders of decor: potted plant, floor lamp and rug."""

from __future__ import annotations

import numpy as np

from pointnav_env.scenes.furniture.draws import _chance, _jitter, _main_color, _pick, _shade, _u
from pointnav_env.scenes.furniture.primitives import (
    _aabb,
    _cylinder,
    _ellipsoid,
    _finish,
    _frustum,
    _Part,
    _tilted,
)
from pointnav_env.scenes.furniture.specs import _FABRICS, _FOLIAGE, _SOIL, PALETTES, SIZE_RANGES
from pointnav_env.scenes.furniture_model import FurnitureModel


# --- builders: decor -----------------------------------------------------------------------
def _spiky_leaves(rng: np.random.Generator, pr: float, ph: float, h: float,
                  green: np.ndarray) -> list[_Part]:
    """5-9 thin cones rising from the soil at ``ph`` (m), the tallest upright to ``h``, the
    others leaning outward so that their tips stay within 0.25 m of the base."""
    parts = []
    for i in range(int(rng.integers(5, 10))):
        length = (h - ph + 0.02) if i == 0 else _u(rng, 0.5, 1.0) * (h - ph)
        a, r = _u(rng, 0.0, 2 * np.pi), _u(rng, 0.0, 0.6 * pr)
        base = (r * np.cos(a), r * np.sin(a), ph - 0.02)
        lean = float(np.arcsin(min(1.0, 0.25 / length)))
        tilt = 0.0 if i == 0 else min(_u(rng, 0.1, 0.35), lean)
        leaf = _frustum(base[:2], base[2], base[2] + length, (0.04, 0.025), (0.0, 0.0),
                        _shade(green, _u(rng, 0.9, 1.1)))
        parts.append(_tilted(leaf, base, tilt, _u(rng, 0.0, 2 * np.pi)))
    return parts


def _foliage_blobs(rng: np.random.Generator, bush: bool, ph: float, h: float,
                   green: np.ndarray) -> list[_Part]:
    """Icosphere blobs: a bush sitting on the pot (top of the pot at ``ph``, m) or a tree
    crown; the first blob touches ``h``."""
    n = int(rng.integers(3, 7)) if bush else int(rng.integers(2, 5))
    rmax, off = (0.2, 0.15) if bush else (0.28, 0.12)
    parts = []
    for i in range(n):
        rxy = _u(rng, 0.12, rmax)
        rz = min(rxy * _u(rng, 0.8, 1.2), (h - ph) / 1.6)
        if i == 0:
            zc = h - rz
        elif bush:
            zc = _u(rng, ph + 0.6 * rz, h - rz)
        else:
            zc = h - rz - _u(rng, 0.0, 0.25) * h
        a, r = _u(rng, 0.0, 2 * np.pi), 0.0 if i == 0 else _u(rng, 0.0, off)
        radii = (rxy, rxy * _u(rng, 0.85, 1.0), rz)
        parts.append(_ellipsoid((r * np.cos(a), r * np.sin(a), zc), radii,
                                _shade(green, _u(rng, 0.88, 1.1))))
    return parts


def _build_plant(rng: np.random.Generator, palette: str | None = None) -> FurnitureModel:
    """Potted plant (0.5-1.8 m): a pot with soil and foliage of icospheres (bush 0.5-1 m,
    small tree 1-1.8 m) or tilted cones (spiky leaves, 0.5-1.3 m)."""
    pot_c = _main_color(rng, "plant", palette)
    green = _jitter(rng, _pick(rng, _FOLIAGE), 0.08)
    kind = _pick(rng, ("bush", "tree", "spiky"))
    h = _u(rng, *{"bush": (0.5, 1.0), "tree": (1.0, 1.8), "spiky": (0.5, 1.3)}[kind])
    pr, ph = _u(rng, 0.1, 0.2), min(0.4, _u(rng, 0.22, 0.35) * h)
    parts = [_frustum((0.0, 0.0), 0.0, ph, (0.78 * pr, 0.78 * pr), (pr, pr), pot_c),
             _cylinder((0.0, 0.0), ph - 0.01, ph + 0.004, 0.9 * pr, _jitter(rng, _SOIL))]
    if kind == "spiky":
        parts += _spiky_leaves(rng, pr, ph, h, green)
    else:
        if kind == "tree":
            parts.append(_cylinder((0.0, 0.0), ph, 0.75 * h, _u(rng, 0.012, 0.025),
                                   _jitter(rng, PALETTES["wood_dark"])))
        parts += _foliage_blobs(rng, kind == "bush", ph, h, green)
    return _finish("plant", parts)


def _build_lamp(rng: np.random.Generator, palette: str | None = None) -> FurnitureModel:
    """Floor lamp (1.4-1.8 m): base disc, thin pole, fabric shade."""
    c = _main_color(rng, "lamp", palette)
    shade_c = _jitter(rng, PALETTES[_pick(rng, ("fabric_beige", "painted_white", "stone_light"))])
    h, br, bh = _u(rng, 1.4, 1.8), _u(rng, 0.15, 0.2), _u(rng, 0.02, 0.03)
    sh, r0 = _u(rng, 0.2, 0.3), _u(rng, 0.15, 0.25)
    parts = [_cylinder((0.0, 0.0), 0.0, bh, br, c),
             _cylinder((0.0, 0.0), bh, h - 0.4 * sh, _u(rng, 0.01, 0.015), c),
             _frustum((0.0, 0.0), h - sh, h, (r0, r0), (r0 * _u(rng, 0.6, 0.85),) * 2, shade_c)]
    return _finish("lamp", parts)


def _build_rug(rng: np.random.Generator, palette: str | None = None) -> FurnitureModel:
    """Rug: a 6-15 mm thick rectangle with a contrasting field inset from the border."""
    w = _u(rng, *SIZE_RANGES["rug"].width)
    d = _u(rng, 0.8, min(2.0, 0.8 * w))
    c = _main_color(rng, "rug", palette)
    t, b = _u(rng, 0.006, 0.015), _u(rng, 0.05, 0.15)
    field = _shade(c, _u(rng, 0.75, 0.9)) if _chance(rng, 0.5) else _jitter(
        rng, PALETTES[_pick(rng, _FABRICS)])
    parts = [_aabb((-w / 2, -d / 2, 0.0), (w / 2, d / 2, t), c),
             _aabb((-w / 2 + b, -d / 2 + b, t), (w / 2 - b, d / 2 - b, t + 0.0015), field)]
    return _finish("rug", parts)
