"""The furniture builders by category (:data:`FURNITURE_BUILDERS`) and
:func:`make_furniture`, which checks its arguments and calls one."""

from __future__ import annotations

from typing import Protocol

import numpy as np

from pointnav_env.scenes.furniture.bathroom import _build_bathtub, _build_sink, _build_toilet
from pointnav_env.scenes.furniture.decor import _build_lamp, _build_plant, _build_rug
from pointnav_env.scenes.furniture.draws import _palette_rgb
from pointnav_env.scenes.furniture.storage import (
    _build_bookcase,
    _build_dresser,
    _build_fridge,
    _build_kitchen_counter,
    _build_nightstand,
    _build_shelf,
    _build_tv_stand,
    _build_wardrobe,
)
from pointnav_env.scenes.furniture.tables_seats_beds import (
    _build_armchair,
    _build_bed,
    _build_chair,
    _build_coffee_table,
    _build_desk,
    _build_sofa,
    _build_table,
)
from pointnav_env.scenes.furniture_model import FurnitureModel


# --- public API ----------------------------------------------------------------------------
class FurnitureBuilder(Protocol):
    """``builder(rng)`` or ``builder(rng, palette="wood_dark")`` -> a new model."""

    def __call__(self, rng: np.random.Generator,
                 palette: str | None = None) -> FurnitureModel: ...


FURNITURE_BUILDERS: dict[str, FurnitureBuilder] = {
    "table": _build_table, "desk": _build_desk, "chair": _build_chair, "bed": _build_bed,
    "nightstand": _build_nightstand, "sofa": _build_sofa, "armchair": _build_armchair,
    "coffee_table": _build_coffee_table, "wardrobe": _build_wardrobe,
    "bookcase": _build_bookcase, "kitchen_counter": _build_kitchen_counter,
    "fridge": _build_fridge, "toilet": _build_toilet, "bathtub": _build_bathtub,
    "sink": _build_sink, "plant": _build_plant, "tv_stand": _build_tv_stand,
    "dresser": _build_dresser, "shelf": _build_shelf, "lamp": _build_lamp, "rug": _build_rug,
}
"""Category name -> builder. Each builder takes the generator (and optionally a palette)."""


def make_furniture(category: str, rng: np.random.Generator, *,
                   palette: str | None = None) -> FurnitureModel:
    """Build one random piece of furniture of ``category`` in the model frame.

    Args:
        category: one of :data:`FURNITURE_BUILDERS` (e.g. ``"table"``, ``"wardrobe"``).
        rng: the generator every size, variant and colour is drawn from.
        palette: name of the main material in :data:`PALETTES` (e.g. ``"wood_light"``);
            ``None`` picks one that suits the category. Secondary materials (legs, handles,
            linen, books, foliage) are chosen by the builder.

    Returns:
        A :class:`FurnitureModel`; sizes in metres within ``SIZE_RANGES[category]``.

    Raises:
        ValueError: unknown category or palette (the message lists the valid names).
        TypeError: ``rng`` is not a ``numpy.random.Generator``.
    """
    if category not in FURNITURE_BUILDERS:
        raise ValueError(f"unknown furniture category {category!r}; choose one of "
                         f"{sorted(FURNITURE_BUILDERS)}")
    if not isinstance(rng, np.random.Generator):
        raise TypeError(f"rng must be a numpy.random.Generator (np.random.default_rng(seed)), "
                        f"got {type(rng).__name__}")
    if palette is not None:
        _palette_rgb(palette)
    return FURNITURE_BUILDERS[category](rng, palette=palette)
