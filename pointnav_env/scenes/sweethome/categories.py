"""Mapping Sweet Home 3D catalog entries onto our furniture categories: :func:`classify`
(name, tag and size rules, the reason an entry is left out), and an entry's placement,
view blocking and room types."""

from __future__ import annotations

import re
from collections.abc import Sequence

from pointnav_env.scenes.furniture_model import Placement
from pointnav_env.scenes.sweethome.entries import RawEntry

MIN_FOOTPRINT = 0.25  # m, smallest max(width, depth) kept
MIN_HEIGHT = 0.10  # m
MAX_HEIGHT = 2.5  # m, taller ones would pierce the ceiling
MAX_ELEVATION = 0.05  # m; higher means wall-mounted (cabinets, basins), not floor-standing
ROOM_TYPES: tuple[str, ...] = ("living_room", "kitchen", "bedroom", "bathroom", "office",
                               "corridor", "dining_room")


# --- mapping onto our categories ----------------------------------------------------

def _rx(words: str) -> re.Pattern:
    return re.compile(rf"\b(?:{words})\b")


_NOT_FURNITURE = "not furniture"
# Name rules, first match wins. A category of None excludes the entry with that reason.
_NAME_RULES: tuple[tuple[re.Pattern, str | None], ...] = (
    (_rx(r"(?:tv|television) (?:stand|cabinet|unit|table)"), "tv_stand"),
    (_rx(r"bedside table|night ?stand|night table"), "nightstand"),
    (_rx(r"coffee table"), "coffee_table"),
    (_rx(r"fridge|refrigerator|freezer"), "fridge"),
    (_rx(r"toilet brush|toilet paper|towel|shower head|shower curtain|shower door|hood"
         r"|curtain|blind|fence|railing|mower|broom|shovel|tools?|hanger|cone|doormat|tv"
         r"|television|projector|dvd|remote control|fan"), None),
    (_rx(r"dressing table|changing table|dresser|chest of drawers|commode|sideboard|chest"),
     "dresser"),
    (_rx(r"opened convertible sofa"), "bed"),
    (_rx(r"sofa|couch|settee|loveseat"), "sofa"),
    (_rx(r"armchair|arm chair|puff|pouf|ottoman"), "armchair"),
    (_rx(r"beds?|crib|cradle|futon"), "bed"),
    (_rx(r"desk|technical table|writing table"), "desk"),
    (_rx(r"pool table|football table|table tennis|workbench|treadmill|wheelchair"
         r"|abdominal bench|washing machine|dryer machine|washer"), "misc"),
    (_rx(r"tables?"), "table"),
    (_rx(r"chairs?|stools?|seat|bench"), "chair"),
    (_rx(r"wardrobe|closet|armoire"), "wardrobe"),
    (_rx(r"bookcase|bookshelf|bookshelves"), "bookcase"),
    (_rx(r"shelf|shelves"), "shelf"),
    (_rx(r"toilets?|wc|bidet|urinal"), "toilet"),
    (_rx(r"bath|bathtub|tub"), "bathtub"),
    (_rx(r"sink|washbasin|basin|lavatory|vanity"), "sink"),
    (_rx(r"plants?|tree|ficus|yucca|bonsai|cactus|orchids?|tulips?|lily|flowers"
         r"|bamboo|spathiphyllum|succulent"), "plant"),
)
# Kitchen furniture (SH3D category "Kitchen" only): the counter run.
_KITCHEN_UNIT = _rx(r"cupboard|cabinet|counter|island|drawers|stove|oven|cooker|range"
                    r"|dishwasher")
_CUPBOARD = _rx(r"cupboard")
# Tag rules, tried when no name rule matched (in this order).
_TAG_RULES: tuple[tuple[frozenset[str], str], ...] = (
    (frozenset({"nightstand"}), "nightstand"),
    (frozenset({"sofa", "couch"}), "sofa"),
    (frozenset({"armchair"}), "armchair"),
    (frozenset({"bed", "crib"}), "bed"),
    (frozenset({"wardrobe", "closet"}), "wardrobe"),
    (frozenset({"bookcase", "bookshelf"}), "bookcase"),
    (frozenset({"shelf", "shelves"}), "shelf"),
    (frozenset({"fridge", "refrigerator", "freezer"}), "fridge"),
    (frozenset({"toilet"}), "toilet"),
    (frozenset({"washbasin", "sink"}), "sink"),
    (frozenset({"plant", "flowers"}), "plant"),
    (frozenset({"desk"}), "desk"),
    (frozenset({"table", "dining"}), "table"),
    (frozenset({"chair", "seat"}), "chair"),
)
_OUTDOOR_TAGS = frozenset({"camping", "swimming", "inflatable"})
_SMALL_THING_TAGS = frozenset({"food", "drink", "cutlery", "clothes", "toy", "tool",
                               "jewelry", "money", "electricity", "electronics", "computer",
                               "shoes", "makeup", "pharmacy", "telephone"})
_EXCLUDED_SH3D = {"Characters": "person", "Doors and windows": "door or window",
                  "Staircases": "staircase", "Vehicles": "vehicle",
                  "Exterior": "outdoor object"}
_FLOOR_LAMP_NO = _rx(r"wall|ceiling|street|park|porch|lamppost|chandelier|pendant|hanging"
                     r"|outdoor|exterior")
# Lowest height of a floor-standing member of a category (m); lower ones are left out.
_MIN_CATEGORY_HEIGHT = {"kitchen_counter": 0.7, "wardrobe": 1.0, "fridge": 0.5,
                        "bed": 0.15, "sofa": 0.3, "armchair": 0.3, "table": 0.35,
                        "coffee_table": 0.25, "desk": 0.5, "chair": 0.3, "bathtub": 0.3,
                        "sink": 0.25, "toilet": 0.3, "plant": 0.3, "misc": 0.45}
BOOKCASE_MIN_HEIGHT = 1.0  # m; lower "shelves" are a shelf

_PLACEMENT: dict[str, Placement] = {
    "bed": "wall", "sofa": "wall", "wardrobe": "wall", "bookcase": "wall", "shelf": "wall",
    "kitchen_counter": "wall", "fridge": "wall", "toilet": "wall", "desk": "wall",
    "sink": "wall", "tv_stand": "wall", "dresser": "wall", "nightstand": "wall",
    "misc": "wall", "table": "center", "coffee_table": "center", "chair": "center",
    "armchair": "center", "plant": "corner", "bathtub": "corner", "lamp": "corner",
}
_CENTER_MISC = _rx(r"pool table|football table|table tennis|island")

_SH3D_ROOMS: dict[str, tuple[str, ...]] = {
    "Living room": ("living_room",), "Kitchen": ("kitchen",), "Bedroom": ("bedroom",),
    "Bathroom": ("bathroom",), "Office": ("office",),
    "Miscellaneous": ("living_room", "bedroom", "office", "corridor"),
    "Lights": ("living_room", "bedroom", "office"),
}
_EXTRA_ROOMS: dict[str, tuple[str, ...]] = {
    "plant": ("living_room", "office", "corridor", "dining_room"),
    "bookcase": ("living_room", "office"), "shelf": ("living_room", "office"),
    "dresser": ("bedroom", "dining_room", "corridor"),
}


def classify(raw: RawEntry) -> tuple[str | None, str]:
    """Our category for an entry, or ``(None, reason)`` when it is left out."""
    name, tags = raw.name.lower(), {t.lower() for t in raw.tags}
    if raw.door_or_window or raw.sh3d_category == "Doors and windows":
        return None, "door or window"
    if raw.sh3d_category in _EXCLUDED_SH3D:
        return None, _EXCLUDED_SH3D[raw.sh3d_category]
    if raw.elevation > MAX_ELEVATION:
        return None, "mounted above the floor"
    if max(raw.width, raw.depth) < MIN_FOOTPRINT or raw.height < MIN_HEIGHT:
        return None, "too small"
    if raw.height > MAX_HEIGHT:
        return None, "taller than a room"
    if raw.light or raw.sh3d_category == "Lights":
        floor_lamp = raw.height >= 1.0 and not _FLOOR_LAMP_NO.search(
            " ".join([name, *tags]))
        return ("lamp", "") if floor_lamp else (None, "light fixture")
    if tags & _OUTDOOR_TAGS:
        return None, "outdoor object"
    category = _category_by_name(name, raw.sh3d_category)
    if category == _NOT_FURNITURE:
        return None, _NOT_FURNITURE
    if category is None:
        category = next((c for t, c in _TAG_RULES if t & tags), None)
    if category is None:
        return _misc(raw, tags)
    if category == "shelf" and raw.height >= BOOKCASE_MIN_HEIGHT:
        category = "bookcase"
    if raw.height < _MIN_CATEGORY_HEIGHT.get(category, 0.0):
        return None, f"too low for a floor-standing {category}"
    return category, ""


def _category_by_name(name: str, sh3d_category: str) -> str | None:
    """The first name rule's category; in the kitchen, cabinets, stoves and ovens are the
    counter run whatever else their name says (but a sink stays a sink)."""
    kitchen_unit = sh3d_category == "Kitchen" and bool(_KITCHEN_UNIT.search(name))
    for pattern, category in _NAME_RULES:
        if pattern.search(name):
            if category is None:
                return _NOT_FURNITURE
            return "kitchen_counter" if kitchen_unit and category != "sink" else category
    if kitchen_unit:
        return "kitchen_counter"
    return "wardrobe" if _CUPBOARD.search(name) else None


def _misc(raw: RawEntry, tags: set[str]) -> tuple[str | None, str]:
    if tags & _SMALL_THING_TAGS:
        return None, "small object"
    if (raw.height < _MIN_CATEGORY_HEIGHT["misc"] or max(raw.width, raw.depth) < 0.3
            or max(raw.width, raw.depth) > 3.0):
        return None, "unmapped and not furniture-sized"
    return "misc", ""


def _placement(category: str, name: str) -> Placement:
    name = name.lower()
    if "corner" in name or "shower" in name:
        return "corner"
    if _CENTER_MISC.search(name):
        return "center"
    return _PLACEMENT.get(category, "wall")


def _blocks_view(category: str, height: float) -> bool:
    """Tall opaque furniture stops the amodal label's visibility rays."""
    if category == "wardrobe":
        return True
    if category == "fridge":
        return height > 1.0
    if category in ("bookcase", "kitchen_counter"):
        return height > 1.4
    return False


def _room_types(category: str, sh3d_category: str, tags: Sequence[str]) -> tuple[str, ...]:
    rooms = list(_SH3D_ROOMS.get(sh3d_category, ("living_room",)))
    rooms += _EXTRA_ROOMS.get(category, ())
    dining = {"dining", "dinner"} & {t.lower() for t in tags}
    if dining or (category in ("table", "chair") and sh3d_category in ("Living room",
                                                                        "Kitchen")):
        rooms.append("dining_room")
    return tuple(r for r in ROOM_TYPES if r in rooms)
