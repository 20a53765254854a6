"""Floor clutter for world v2 (category ``"clutter"``): the small things 0.2-0.6 m tall that
stand about real homes: cardboard boxes (sometimes stacked), laundry baskets, bins, small
potted plants, toys, stools. Model frame as every :class:`FurnitureModel`."""

from __future__ import annotations

import numpy as np

from pointnav_env.scenes.furniture.draws import _jitter, _pick, _u
from pointnav_env.scenes.furniture.primitives import (
    _assemble,
    _box,
    _cylinder,
    _ellipsoid,
    _frustum,
    _Part,
)
from pointnav_env.scenes.furniture_model import FurnitureModel

CLUTTER_KINDS: tuple[str, ...] = ("box", "basket", "bin", "small_plant", "toy", "stool")
CLUTTER_HEIGHT: tuple[float, float] = (0.2, 0.6)  # m, every kind stays within it

_CARDBOARD = ((176, 138, 96), (160, 124, 86), (196, 164, 120), (150, 150, 146))
_WICKER = ((170, 130, 80), (140, 104, 66), (220, 214, 200), (90, 110, 140))
_PLASTIC = ((60, 60, 64), (200, 200, 196), (70, 110, 160), (170, 60, 50), (90, 140, 90))
_TOY = ((220, 50, 40), (40, 110, 210), (250, 200, 30), (60, 170, 80), (240, 120, 30))
_POT = ((180, 90, 60), (220, 220, 214), (60, 60, 60), (150, 140, 120))
_LEAF = ((60, 120, 50), (80, 140, 60), (50, 100, 60))
_WOOD = ((170, 124, 80), (120, 84, 54), (200, 170, 130))


def _turned(part: _Part, angle: float) -> _Part:
    """``part`` turned by ``angle`` rad about the vertical axis through the origin."""
    c, s = np.cos(angle), np.sin(angle)
    rot = np.array([[c, -s, 0.0], [s, c, 0.0], [0.0, 0.0, 1.0]])
    return _Part(part.tris @ rot.T, part.color)


def _boxes(rng: np.random.Generator) -> list[_Part]:
    """One to three cardboard boxes, the upper ones smaller and turned a little."""
    parts, z, w, d = [], 0.0, _u(rng, 0.3, 0.6), _u(rng, 0.25, 0.45)
    for k in range(int(rng.integers(1, 4))):
        h = _u(rng, 0.15, 0.3)
        if z + h > CLUTTER_HEIGHT[1]:
            break
        part = _box((w, d, h), (0.0, 0.0, z + h / 2), _jitter(rng, _pick(rng, _CARDBOARD)))
        if k:
            part = _turned(part, _u(rng, -0.5, 0.5))
        parts.append(part)
        z, w, d = z + h, w * _u(rng, 0.7, 1.0), d * _u(rng, 0.7, 1.0)
    if z < CLUTTER_HEIGHT[0]:
        parts.append(_box((w, d, CLUTTER_HEIGHT[0] - z + 0.02),
                          (0, 0, z + (CLUTTER_HEIGHT[0] - z + 0.02) / 2),
                          _jitter(rng, _pick(rng, _CARDBOARD))))
    return parts


def _basket(rng: np.random.Generator) -> list[_Part]:
    r, h = _u(rng, 0.18, 0.3), _u(rng, 0.3, 0.55)
    c = _jitter(rng, _pick(rng, _WICKER))
    return [_frustum((0, 0), 0.0, h, (0.85 * r, 0.7 * r), (r, 0.82 * r), c)]


def _bin(rng: np.random.Generator) -> list[_Part]:
    r, h = _u(rng, 0.12, 0.2), _u(rng, 0.3, 0.55)
    c = _jitter(rng, _pick(rng, _PLASTIC))
    return [_frustum((0, 0), 0.0, h, (0.85 * r, 0.85 * r), (r, r), c),
            _cylinder((0, 0), h, h + 0.02, 1.03 * r, _jitter(rng, c[:3] * 0.8))]


def _small_plant(rng: np.random.Generator) -> list[_Part]:
    pr, ph = _u(rng, 0.1, 0.17), _u(rng, 0.14, 0.24)
    h = _u(rng, max(CLUTTER_HEIGHT[0], ph + 0.1), CLUTTER_HEIGHT[1])
    green = _jitter(rng, _pick(rng, _LEAF), 0.1)
    fr = (h - ph) / 2
    return [_frustum((0, 0), 0.0, ph, (0.78 * pr, 0.78 * pr), (pr, pr),
                     _jitter(rng, _pick(rng, _POT))),
            _ellipsoid((0, 0, ph + fr * 0.9), (1.3 * pr, 1.3 * pr, fr), green)]


def _toy(rng: np.random.Generator) -> list[_Part]:
    """A heap of toys: a ball, blocks, a ride-on's body; bright plastic."""
    parts = []
    ball = _u(rng, 0.1, 0.14)
    parts.append(_ellipsoid((0.0, 0.0, ball), (ball, ball, ball), _jitter(rng, _pick(rng, _TOY))))
    for _ in range(int(rng.integers(2, 5))):
        s = _u(rng, 0.06, 0.12)
        x, y = _u(rng, -0.25, 0.25), _u(rng, -0.2, 0.2)
        parts.append(_box((s, s, s), (x, y, s / 2), _jitter(rng, _pick(rng, _TOY))))
    if rng.random() < 0.5:
        h = _u(rng, 0.25, 0.4)
        parts.append(_box((0.45, 0.22, h), (0.1, 0.0, h / 2), _jitter(rng, _pick(rng, _TOY))))
    return parts


def _stool(rng: np.random.Generator) -> list[_Part]:
    h, r = _u(rng, 0.4, 0.6), _u(rng, 0.14, 0.2)
    wood = _jitter(rng, _pick(rng, _WOOD))
    legs = [_cylinder((0.7 * r * np.cos(a), 0.7 * r * np.sin(a)), 0.0, h - 0.03, 0.018, wood)
            for a in np.linspace(0, 2 * np.pi, 4, endpoint=False) + _u(rng, 0, 1)]
    return [_cylinder((0, 0), h - 0.03, h, r, wood), *legs]


_BUILDERS = {"box": _boxes, "basket": _basket, "bin": _bin, "small_plant": _small_plant,
             "toy": _toy, "stool": _stool}


def make_clutter(rng: np.random.Generator, kind: str | None = None) -> FurnitureModel:
    """One clutter item of ``kind`` (one of :data:`CLUTTER_KINDS`; ``None``: drawn), in the
    model frame, between :data:`CLUTTER_HEIGHT` tall; category ``"clutter"``, free-standing
    (``placement="center"``), not blocking the view."""
    if kind is None:
        kind = _pick(rng, CLUTTER_KINDS)
    if kind not in _BUILDERS:
        raise ValueError(f"unknown clutter kind {kind!r}; valid: {', '.join(CLUTTER_KINDS)}")
    mesh = _assemble(_BUILDERS[kind](rng))
    return FurnitureModel(category="clutter", mesh=mesh, blocks_view=False, placement="center",
                          source=f"procedural:{kind}")
