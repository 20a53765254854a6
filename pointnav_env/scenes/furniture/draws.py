"""Random draws of the procedural furniture, all from the generator passed in: numbers,
choices, a category's size, and colours (palettes, jitter, shading, metal)."""

from __future__ import annotations

from collections.abc import Sequence
from typing import TypeVar

import numpy as np

from pointnav_env.scenes.furniture.specs import _MAIN_PALETTES, PALETTES, RGB, SIZE_RANGES

_T = TypeVar("_T")


# --- colours and draws ------------------------------------------------------------------------
def _u(rng: np.random.Generator, lo: float, hi: float) -> float:
    return float(rng.uniform(lo, hi))


def _chance(rng: np.random.Generator, p: float) -> bool:
    return bool(rng.random() < p)


def _pick(rng: np.random.Generator, options: Sequence[_T]) -> _T:
    return options[int(rng.integers(len(options)))]


def _rgba(rgb: np.ndarray) -> np.ndarray:
    """(..., 3) float sRGB in [0, 255] -> (..., 4) uint8 RGBA, opaque."""
    out = np.full(rgb.shape[:-1] + (4,), 255, dtype=np.uint8)
    out[..., :3] = np.clip(np.round(rgb), 0.0, 255.0)
    return out


def _jitter_many(rng: np.random.Generator, rgb: np.ndarray, amount: float) -> np.ndarray:
    """(n, 4) uint8 RGBA: each row of ``rgb`` (n, 3) with a random brightness change of up
    to +-``amount`` and a third of that per channel."""
    n = len(rgb)
    f = (1.0 + rng.uniform(-amount, amount, (n, 1))) * (
        1.0 + rng.uniform(-amount, amount, (n, 3)) / 3.0)
    return _rgba(rgb * f)


def _jitter(rng: np.random.Generator, rgb: Sequence[int], amount: float = 0.06) -> np.ndarray:
    """(4,) uint8 RGBA: ``rgb`` with a random brightness change of up to +-``amount`` and a
    third of that per channel."""
    return _jitter_many(rng, np.asarray(rgb, dtype=float)[None], amount)[0]


def _shade(color: np.ndarray, factor: float) -> np.ndarray:
    """``color`` made darker (factor < 1) or lighter, alpha kept."""
    return _rgba(color[:3].astype(float) * factor)


def _palette_rgb(name: str) -> RGB:
    if name not in PALETTES:
        raise ValueError(f"unknown palette {name!r}; choose one of {sorted(PALETTES)}")
    return PALETTES[name]


def _main_color(rng: np.random.Generator, category: str, palette: str | None) -> np.ndarray:
    """The item's main material: ``palette`` if given, else one of the category's palettes."""
    name = palette if palette is not None else _pick(rng, _MAIN_PALETTES[category])
    return _jitter(rng, _palette_rgb(name))


def _draw_size(rng: np.random.Generator, category: str) -> tuple[float, float, float]:
    r = SIZE_RANGES[category]
    return _u(rng, *r.width), _u(rng, *r.depth), _u(rng, *r.height)


def _metal(rng: np.random.Generator) -> np.ndarray:
    return _jitter(rng, PALETTES[_pick(rng, ("metal_steel", "metal_dark"))], 0.04)
