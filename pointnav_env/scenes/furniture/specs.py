"""What the procedural furniture is made to: overall sizes per category
(:data:`SIZE_RANGES`), named base albedos (:data:`PALETTES`) and each category's palettes,
secondary colours, placement and view blocking, and the seam and handle dimensions."""

from __future__ import annotations

from typing import NamedTuple

from pointnav_env.scenes.furniture_model import Placement

Range = tuple[float, float]
RGB = tuple[int, int, int]


class SizeRange(NamedTuple):
    """Overall bounding-box extents of a category, each ``(min, max)`` in metres."""

    width: Range  # X, left-right
    depth: Range  # Y, front-back
    height: Range  # Z


SIZE_RANGES: dict[str, SizeRange] = {
    "table": SizeRange((1.2, 2.0), (0.75, 1.0), (0.72, 0.78)),
    "desk": SizeRange((1.0, 1.6), (0.55, 0.8), (0.72, 0.77)),
    "chair": SizeRange((0.4, 0.5), (0.42, 0.55), (0.8, 1.0)),
    "bed": SizeRange((0.94, 1.9), (1.95, 2.15), (0.8, 1.2)),
    "nightstand": SizeRange((0.4, 0.55), (0.35, 0.45), (0.45, 0.65)),
    "sofa": SizeRange((1.6, 2.4), (0.8, 1.0), (0.75, 0.95)),
    "armchair": SizeRange((0.7, 0.95), (0.75, 0.95), (0.75, 1.0)),
    "coffee_table": SizeRange((0.8, 1.3), (0.45, 0.8), (0.38, 0.5)),
    "wardrobe": SizeRange((0.8, 2.0), (0.55, 0.65), (1.8, 2.2)),
    "bookcase": SizeRange((0.6, 1.2), (0.28, 0.4), (1.6, 2.2)),
    "kitchen_counter": SizeRange((1.2, 3.0), (0.6, 0.65), (0.87, 0.93)),
    "fridge": SizeRange((0.55, 0.75), (0.6, 0.75), (1.7, 2.0)),
    "toilet": SizeRange((0.36, 0.44), (0.62, 0.75), (0.72, 0.85)),
    "bathtub": SizeRange((1.5, 1.8), (0.7, 0.8), (0.52, 0.6)),
    "sink": SizeRange((0.5, 1.0), (0.42, 0.55), (0.8, 1.06)),
    "plant": SizeRange((0.2, 0.9), (0.2, 0.9), (0.5, 1.8)),
    "tv_stand": SizeRange((1.0, 2.0), (0.35, 0.5), (1.1, 1.3)),
    "dresser": SizeRange((0.8, 1.6), (0.4, 0.55), (0.8, 1.2)),
    "shelf": SizeRange((0.6, 1.2), (0.28, 0.4), (0.7, 1.2)),
    "lamp": SizeRange((0.3, 0.5), (0.3, 0.5), (1.4, 1.8)),
    "rug": SizeRange((1.2, 3.0), (0.8, 2.0), (0.006, 0.02)),
}
"""Overall extents per category (what ``FurnitureModel.width/depth/height`` fall into)."""

PALETTES: dict[str, RGB] = {
    "wood_light": (200, 165, 118),
    "wood_medium": (150, 104, 64),
    "wood_dark": (92, 62, 42),
    "painted_white": (232, 230, 224),
    "painted_grey": (146, 148, 150),
    "painted_black": (50, 50, 52),
    "painted_sage": (150, 164, 140),
    "fabric_grey": (118, 118, 122),
    "fabric_beige": (190, 174, 148),
    "fabric_blue": (72, 90, 118),
    "fabric_green": (92, 112, 84),
    "fabric_red": (138, 66, 60),
    "leather_brown": (112, 72, 46),
    "metal_steel": (172, 174, 176),
    "metal_dark": (68, 68, 72),
    "ceramic_white": (240, 240, 236),
    "stone_light": (214, 208, 198),
    "stone_dark": (64, 64, 66),
    "terracotta": (170, 98, 70),
}
"""Named base albedos (sRGB). A builder jitters the chosen one a little per item."""

_WOODS = ("wood_light", "wood_medium", "wood_dark")
_CASE = _WOODS + ("painted_white", "painted_grey")
_FABRICS = ("fabric_grey", "fabric_beige", "fabric_blue", "fabric_green", "fabric_red")
_MAIN_PALETTES: dict[str, tuple[str, ...]] = {
    "table": _CASE, "desk": _CASE + ("painted_black",), "chair": _CASE + ("painted_black",),
    "bed": _WOODS + ("painted_white",) + _FABRICS[:3], "nightstand": _CASE, "dresser": _CASE,
    "sofa": _FABRICS + ("leather_brown",), "armchair": _FABRICS + ("leather_brown",),
    "coffee_table": _CASE + ("painted_black",), "wardrobe": _CASE, "bookcase": _CASE,
    "shelf": _CASE + ("painted_black",), "tv_stand": _CASE + ("painted_black",),
    "kitchen_counter": ("painted_white", "painted_grey", "painted_sage", "wood_light",
                        "wood_medium"),
    "fridge": ("painted_white", "metal_steel", "painted_black"), "toilet": ("ceramic_white",),
    "bathtub": ("ceramic_white",), "sink": _CASE, "lamp": ("metal_steel", "metal_dark",
                                                          "painted_white", "painted_black"),
    "plant": ("ceramic_white", "terracotta", "painted_grey", "painted_black", "stone_dark"),
    "rug": _FABRICS + ("stone_light",),
}
_FOLIAGE: tuple[RGB, ...] = ((64, 100, 48), (88, 118, 62), (52, 86, 46), (96, 112, 58))
_BOOKS: tuple[RGB, ...] = ((125, 52, 45), (44, 62, 92), (52, 82, 58), (182, 162, 122),
                           (92, 70, 50), (204, 194, 174), (62, 62, 66), (142, 112, 62))
_LINEN: RGB = (236, 234, 228)
_SOIL: RGB = (70, 52, 38)
_SCREEN: RGB = (22, 22, 25)

_PLACEMENT: dict[str, Placement] = {
    **{c: "wall" for c in ("bed", "sofa", "wardrobe", "bookcase", "kitchen_counter", "fridge",
                           "toilet", "tv_stand", "dresser", "desk", "nightstand", "sink",
                           "shelf")},
    **{c: "corner" for c in ("bathtub", "plant", "lamp")},
    **{c: "center" for c in ("table", "coffee_table", "chair", "armchair", "rug")},
}
_BLOCKS_VIEW = frozenset({"wardrobe", "bookcase", "fridge"})

_SEAM = 0.004  # width of a door/drawer seam, m
_PROUD = 0.003  # how far seams stand in front of a cabinet face, m
_BAR = 0.014  # cross-section of a bar handle, m
