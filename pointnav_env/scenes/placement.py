"""Furniture placement by room type: against walls, in corners, free-standing, with door
clearances and a reachability check that keeps every room walkable.

A room is furnished on a 5 cm occupancy grid of its interior. An item is accepted only if
its footprint stays inside the room, keeps ``gap`` metres from other items, leaves each
doorway's clearance zone empty, and the free space (shrunk by the agent's radius plus a
margin) stays one connected region that touches every doorway.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import cv2
import numpy as np

from pointnav_env.scenes.furniture import make_furniture
from pointnav_env.scenes.furniture_model import FurnitureModel
from pointnav_env.scenes.scene import Doorway, LicenseRecord, Room, SceneObject

CELL = 0.05  # m, placement grid

# room type -> [(category, probability, how many (min, max))]; "dining_set" = table + chairs.
RECIPES: dict[str, tuple[tuple[str, float, tuple[int, int]], ...]] = {
    "living_room": (("sofa", 0.95, (1, 1)), ("tv_stand", 0.8, (1, 1)),
                    ("coffee_table", 0.8, (1, 1)), ("armchair", 0.7, (1, 2)),
                    ("bookcase", 0.5, (1, 2)), ("plant", 0.7, (1, 2)),
                    ("dining_set", 0.3, (1, 1)), ("dresser", 0.3, (1, 1))),
    "kitchen": (("kitchen_counter", 1.0, (1, 2)), ("fridge", 0.9, (1, 1)),
                ("dining_set", 0.6, (1, 1)), ("plant", 0.2, (1, 1))),
    "dining_room": (("dining_set", 1.0, (1, 1)), ("dresser", 0.5, (1, 1)),
                    ("bookcase", 0.3, (1, 1)), ("plant", 0.5, (1, 2))),
    "bedroom": (("bed", 1.0, (1, 1)), ("nightstand", 0.8, (1, 2)), ("wardrobe", 0.8, (1, 2)),
                ("dresser", 0.5, (1, 1)), ("desk_set", 0.3, (1, 1)), ("plant", 0.3, (1, 1)),
                ("armchair", 0.2, (1, 1))),
    "bathroom": (("toilet", 1.0, (1, 1)), ("sink", 1.0, (1, 1)), ("bathtub", 0.7, (1, 1)),
                 ("plant", 0.1, (1, 1))),
    "office": (("desk_set", 1.0, (1, 2)), ("bookcase", 0.8, (1, 2)), ("armchair", 0.3, (1, 1)),
               ("plant", 0.5, (1, 1)), ("wardrobe", 0.2, (1, 1))),
    "corridor": (("plant", 0.3, (1, 1)), ("dresser", 0.2, (1, 1))),
}
# extra items for each further ~EXTRA_AREA_M2 of floor beyond the first, so that big rooms
# are not left empty
EXTRA_AREA_M2 = 14.0
EXTRAS: dict[str, tuple[tuple[str, float, tuple[int, int]], ...]] = {
    "living_room": (("armchair", 0.5, (1, 1)), ("plant", 0.6, (1, 1)), ("shelf", 0.4, (1, 1)),
                    ("bookcase", 0.3, (1, 1)), ("lamp", 0.4, (1, 1)), ("dining_set", 0.3, (1, 1))),
    "kitchen": (("kitchen_counter", 0.5, (1, 1)), ("shelf", 0.3, (1, 1)), ("plant", 0.3, (1, 1))),
    "dining_room": (("dresser", 0.4, (1, 1)), ("plant", 0.5, (1, 1)), ("shelf", 0.4, (1, 1))),
    "bedroom": (("dresser", 0.4, (1, 1)), ("shelf", 0.3, (1, 1)), ("armchair", 0.3, (1, 1)),
                ("plant", 0.4, (1, 1)), ("desk_set", 0.3, (1, 1)), ("lamp", 0.3, (1, 1))),
    "bathroom": (("shelf", 0.3, (1, 1)), ("plant", 0.3, (1, 1)), ("sink", 0.3, (1, 1))),
    "office": (("bookcase", 0.5, (1, 1)), ("shelf", 0.4, (1, 1)), ("plant", 0.4, (1, 1)),
               ("desk_set", 0.4, (1, 1)), ("armchair", 0.3, (1, 1))),
    "corridor": (("plant", 0.3, (1, 1)), ("shelf", 0.3, (1, 1))),
}
# the living room of a house without a kitchen gets an open kitchen
OPEN_KITCHEN = (("kitchen_counter", 1.0, (1, 1)), ("fridge", 0.7, (1, 1)))


@dataclass(frozen=True)
class FurnishParams:
    """Named parameters of furnishing. ``catalog_prob``: chance that an item comes from the
    Sweet Home 3D catalog (when one is given and has the category); ``catalog_libraries``
    restricts the libraries used (``None``: all)."""

    density: float = 1.0  # multiplies each recipe probability (clipped to 1)
    gap: float = 0.04  # m between items and from walls
    door_clearance: float = 0.9  # m kept free in front of each doorway
    agent_radius: float = 0.1
    walk_margin: float = 0.12  # m added to the radius when checking reachability
    tries: int = 40
    catalog_prob: float = 0.5
    catalog_libraries: tuple[str, ...] | None = None
    # world v2 (all off in v1): chairs pulled out (m) and turned (deg, +-) from their
    # table; floor clutter (items per m^2, times messy_factor in a messy room)
    chair_pullout: tuple[float, float] = (0.0, 0.0)
    chair_turn_deg: float = 0.0
    clutter_per_m2: float = 0.0
    messy_room_prob: float = 0.0
    messy_factor: float = 3.0


@dataclass
class _RoomGrid:
    room: Room
    blocked: np.ndarray  # furniture footprints (bool)
    keepout: np.ndarray  # door clearance zones (bool)
    door_cells: list[tuple[int, int]] = field(default_factory=list)

    def rect_cells(self, x0, y0, x1, y1) -> tuple[slice, slice]:
        r = self.room
        c0 = int(math.floor((x0 - r.x0) / CELL))
        c1 = int(math.ceil((x1 - r.x0) / CELL))
        r0 = int(math.floor((r.y1 - y1) / CELL))
        r1 = int(math.ceil((r.y1 - y0) / CELL))
        return slice(max(r0, 0), max(r1, 0)), slice(max(c0, 0), max(c1, 0))


def _grid(room: Room, doorways: list[Doorway], p: FurnishParams) -> _RoomGrid:
    shape = (max(1, int(round((room.y1 - room.y0) / CELL))),
             max(1, int(round((room.x1 - room.x0) / CELL))))
    g = _RoomGrid(room, np.zeros(shape, bool), np.zeros(shape, bool))
    for d in doorways:
        if room.name not in (d.room_a, d.room_b):
            continue
        cx, cy = d.center
        half = d.width / 2 + 0.15
        if d.axis == "x":  # wall at y = cy; the room lies above or below it
            into = 1.0 if abs(cy - room.y0) < abs(cy - room.y1) else -1.0
            y_a, y_b = sorted((cy, cy + into * (p.door_clearance + 0.2)))
            sl = g.rect_cells(cx - half, y_a, cx + half, y_b)
            cell = g.rect_cells(cx - 0.05, min(max(cy, room.y0), room.y1) - 0.05,
                                cx + 0.05, min(max(cy, room.y0), room.y1) + 0.05)
        else:
            into = 1.0 if abs(cx - room.x0) < abs(cx - room.x1) else -1.0
            x_a, x_b = sorted((cx, cx + into * (p.door_clearance + 0.2)))
            sl = g.rect_cells(x_a, cy - half, x_b, cy + half)
            cell = g.rect_cells(min(max(cx, room.x0), room.x1) - 0.05, cy - 0.05,
                                min(max(cx, room.x0), room.x1) + 0.05, cy + 0.05)
        g.keepout[sl] = True
        rr = min(max(cell[0].start, 0), shape[0] - 1)
        cc = min(max(cell[1].start, 0), shape[1] - 1)
        g.door_cells.append((rr, cc))
    return g


def _reachable(g: _RoomGrid, blocked: np.ndarray, p: FurnishParams) -> bool:
    """Free space shrunk by the agent radius + margin is one piece touching every door and
    covering most of the free floor."""
    free = (~blocked).astype(np.uint8)
    free = np.pad(free, 1, constant_values=0)  # walls around the room
    dist = cv2.distanceTransform(free, cv2.DIST_L2, 5)[1:-1, 1:-1] * CELL
    walk = dist > p.agent_radius + p.walk_margin
    walk |= g.keepout & ~blocked  # doorway zones are walkable by construction
    n, labels = cv2.connectedComponents(walk.astype(np.uint8), connectivity=8)
    if n <= 1:
        return False
    ids = {labels[r, c] for r, c in g.door_cells if walk[r, c]}
    if len(g.door_cells) and (len(ids) != 1 or 0 in ids):
        return False
    counts = np.bincount(labels.ravel(), minlength=n)[1:]
    main = (next(iter(ids)) if ids else int(np.argmax(counts)) + 1)
    return counts[main - 1] >= 0.85 * counts.sum()


def _footprint(model: FurnitureModel, yaw: float) -> tuple[float, float]:
    """Axis-aligned extents (x, y) of a model's footprint rotated by ``yaw`` (rad)."""
    quarter = yaw / (math.pi / 2)
    if abs(quarter - round(quarter)) < 1e-9:  # multiples of 90 deg: exact
        return (model.depth, model.width) if int(round(quarter)) % 2 else (model.width,
                                                                            model.depth)
    c, s = abs(math.cos(yaw)), abs(math.sin(yaw))
    return c * model.width + s * model.depth, s * model.width + c * model.depth


def _wall_pose(rng, room: Room, model: FurnitureModel, p: FurnishParams, corner: bool
               ) -> tuple[float, float, float] | None:
    """A pose with the model's back (+Y in its frame) against one of the room's walls, or
    None if the model is too wide for the wall drawn."""
    side = int(rng.integers(4))
    yaw = (0.0, math.pi, -math.pi / 2, math.pi / 2)[side]  # back toward N, S, E, W
    ex, ey = _footprint(model, yaw)
    if side in (0, 1):
        lo, hi = room.x0 + ex / 2 + p.gap, room.x1 - ex / 2 - p.gap
        if hi < lo:
            return None
        along = (lo if rng.random() < 0.5 else hi) if corner else rng.uniform(lo, hi)
        y = room.y1 - ey / 2 - p.gap if side == 0 else room.y0 + ey / 2 + p.gap
        return along, y, yaw
    lo, hi = room.y0 + ey / 2 + p.gap, room.y1 - ey / 2 - p.gap
    if hi < lo:
        return None
    along = (lo if rng.random() < 0.5 else hi) if corner else rng.uniform(lo, hi)
    x = room.x1 - ex / 2 - p.gap if side == 2 else room.x0 + ex / 2 + p.gap
    return x, along, yaw


def _center_pose(rng, room: Room, model: FurnitureModel, p: FurnishParams):
    yaw = float(rng.integers(4)) * math.pi / 2
    ex, ey = _footprint(model, yaw)
    m = 0.3
    x = rng.uniform(room.x0 + ex / 2 + m, room.x1 - ex / 2 - m) if room.x1 - room.x0 > ex + 2 * m \
        else (room.x0 + room.x1) / 2
    y = rng.uniform(room.y0 + ey / 2 + m, room.y1 - ey / 2 - m) if room.y1 - room.y0 > ey + 2 * m \
        else (room.y0 + room.y1) / 2
    return x, y, yaw


def _fits(g: _RoomGrid, model: FurnitureModel, pose, p: FurnishParams,
          extra: list[tuple[FurnitureModel, tuple]] = ()) -> np.ndarray | None:
    """The new blocked mask if the model(s) fit at the pose(s), else None."""
    if pose is None:
        return None
    blocked = g.blocked.copy()
    for m, (x, y, yaw) in [(model, pose), *extra]:
        ex, ey = _footprint(m, yaw)
        r = g.room
        if (x - ex / 2 < r.x0 + p.gap - 1e-6 or x + ex / 2 > r.x1 - p.gap + 1e-6
                or y - ey / 2 < r.y0 + p.gap - 1e-6 or y + ey / 2 > r.y1 - p.gap + 1e-6):
            return None
        sl = g.rect_cells(x - ex / 2 - p.gap, y - ey / 2 - p.gap, x + ex / 2 + p.gap,
                          y + ey / 2 + p.gap)
        if blocked[sl].any() or g.keepout[sl].any():
            return None
        blocked[g.rect_cells(x - ex / 2, y - ey / 2, x + ex / 2, y + ey / 2)] = True
    return blocked if _reachable(g, blocked, p) else None


class _Source:
    """Draws a model for a category: from the catalog (with probability) or procedurally."""

    def __init__(self, rng, catalog, p: FurnishParams, room_type: str):
        self.rng, self.catalog, self.p, self.room_type = rng, catalog, p, room_type

    def model(self, category: str) -> FurnitureModel:
        if self.catalog is not None and self.rng.random() < self.p.catalog_prob:
            entries = self.catalog.entries_for(category, self.p.catalog_libraries)
            fitting = [e for e in entries if self.room_type in e.room_types] or entries
            if fitting:
                model = self.catalog.try_load(fitting[int(self.rng.integers(len(fitting)))])
                if model is not None:  # a broken model is recorded in catalog.failures
                    return model
        return make_furniture(category, self.rng)


def _place_group(rng, g: _RoomGrid, src: _Source, kind: str, p: FurnishParams
                 ) -> list[tuple[FurnitureModel, tuple]] | None:
    """Place one recipe entry (a single item, or a table/desk with its chairs)."""
    if kind in ("dining_set", "desk_set"):
        return _place_set(rng, g, src, kind, p)
    model = src.model(kind)
    for _ in range(p.tries):
        if model.placement == "center":
            pose = _center_pose(rng, g.room, model, p)
        else:
            pose = _wall_pose(rng, g.room, model, p, corner=model.placement == "corner")
        new = _fits(g, model, pose, p)
        if new is not None:
            g.blocked = new
            return [(model, pose)]
    return None


def _place_set(rng, g: _RoomGrid, src: _Source, kind: str, p: FurnishParams):
    table = src.model("table" if kind == "dining_set" else "desk")
    n_chairs = int(rng.integers(2, 7)) if kind == "dining_set" else 1
    chair = src.model("chair")
    for _ in range(p.tries):
        pose = (_center_pose(rng, g.room, table, p) if kind == "dining_set"
                else _wall_pose(rng, g.room, table, p, corner=False))
        if pose is None:
            continue
        chairs = _chairs_around(table, chair, pose, n_chairs, kind == "desk_set")
        if p.chair_pullout[1] > 0 or p.chair_turn_deg > 0:
            chairs = _pulled_out(rng, chairs, pose, p)
        new = _fits(g, table, pose, p, chairs)
        if new is not None:
            g.blocked = new
            return [(table, pose), *chairs]
        if n_chairs > 2:
            n_chairs -= 1
    return None


def _chairs_around(table: FurnitureModel, chair: FurnitureModel, pose, n: int, desk: bool):
    """Chairs facing the table: front (-Y in the model) toward the table, 8 cm clear of it."""
    x, y, yaw = pose
    c, s = math.cos(yaw), math.sin(yaw)
    hw, hd = table.width / 2, table.depth / 2
    off = 0.08 + chair.depth / 2
    # (local x, local y, chair yaw in table frame) for the long sides then the ends
    slots = [(0.0, -hd - off, 0.0)] if desk else []
    if not desk:
        per_side = max(1, min(3, int(table.width // 0.6)))
        xs = np.linspace(-hw, hw, per_side + 2)[1:-1]
        slots = [(sx, -hd - off, 0.0) for sx in xs] + [(sx, hd + off, math.pi) for sx in xs]
        slots += [(-hw - off, 0.0, -math.pi / 2), (hw + off, 0.0, math.pi / 2)]
    out = []
    for lx, ly, lyaw in slots[:n]:
        out.append((chair, (x + c * lx - s * ly, y + s * lx + c * ly, yaw + lyaw)))
    return out


def _pulled_out(rng, chairs, table_pose, p: FurnishParams):
    """Chairs moved away from the table centre by a drawn ``chair_pullout`` and turned by
    up to +-``chair_turn_deg``, each on its own draw."""
    tx, ty, _ = table_pose
    out = []
    for chair, (x, y, yaw) in chairs:
        d = np.array([x - tx, y - ty])
        d = d / (np.linalg.norm(d) + 1e-9) * rng.uniform(*p.chair_pullout)
        turn = math.radians(rng.uniform(-p.chair_turn_deg, p.chair_turn_deg))
        out.append((chair, (x + float(d[0]), y + float(d[1]), yaw + turn)))
    return out


def _block_polygons(g: _RoomGrid, polygons) -> None:
    """Mark cells under world-frame polygons (K, 2) metres as blocked."""
    for poly in polygons:
        px = np.column_stack([(np.asarray(poly)[:, 0] - g.room.x0) / CELL,
                              (g.room.y1 - np.asarray(poly)[:, 1]) / CELL])
        mask = np.zeros(g.blocked.shape, np.uint8)
        cv2.fillPoly(mask, [np.round(px).astype(np.int32)], 1)
        g.blocked |= mask.astype(bool)


def _clutter_pose(rng, room: Room, model: FurnitureModel, p: FurnishParams):
    """Anywhere in the room, at any heading."""
    yaw = float(rng.uniform(-math.pi, math.pi))
    ex, ey = _footprint(model, yaw)
    if room.x1 - room.x0 < ex + 2 * p.gap or room.y1 - room.y0 < ey + 2 * p.gap:
        return None
    return (float(rng.uniform(room.x0 + ex / 2 + p.gap, room.x1 - ex / 2 - p.gap)),
            float(rng.uniform(room.y0 + ey / 2 + p.gap, room.y1 - ey / 2 - p.gap)), yaw)


def _place_clutter(rng, g: _RoomGrid, p: FurnishParams) -> tuple[list, int]:
    """Clutter items for the room (Poisson, ``clutter_per_m2`` x area, more when messy).
    Returns the placed (model, pose) pairs and how many did not fit."""
    from pointnav_env.scenes.furniture.clutter import make_clutter

    rate = p.clutter_per_m2 * (p.messy_factor if rng.random() < p.messy_room_prob else 1.0)
    placed, missed = [], 0
    for _ in range(int(rng.poisson(rate * g.room.area))):
        model = make_clutter(rng)
        for _ in range(p.tries // 4):
            pose = _clutter_pose(rng, g.room, model, p)
            new = _fits(g, model, pose, p)
            if new is not None:
                g.blocked = new
                placed.append((model, pose))
                break
        else:
            missed += 1
    return placed, missed


def furnish_room(rng: np.random.Generator, room: Room, doorways: list[Doorway],
                 p: FurnishParams, catalog=None, has_kitchen: bool = True,
                 obstacles=()) -> tuple[list[SceneObject], list[LicenseRecord], list[str]]:
    """Furnish one room following :data:`RECIPES` (then clutter, when ``p`` asks for it).

    ``obstacles``: world-frame polygons (K, 2) metres already standing in the room (world
    v2's cut corners and door leaves); nothing is placed on them.

    Returns the placed objects (world frame), the licence records of catalog models used,
    and the categories that did not fit (reported in the scene metadata, never silent)."""
    g = _grid(room, doorways, p)
    _block_polygons(g, obstacles)
    src = _Source(rng, catalog, p, room.room_type)
    recipe = RECIPES.get(room.room_type, ())
    if room.room_type == "living_room" and not has_kitchen:
        recipe = OPEN_KITCHEN + recipe
    extra_passes = max(0, int(room.area // EXTRA_AREA_M2) - 1)
    recipe = recipe + EXTRAS.get(room.room_type, ()) * extra_passes
    placed, unplaced = [], []
    for kind, prob, (lo, hi) in recipe:
        if rng.random() >= min(1.0, prob * p.density):
            continue
        for _ in range(int(rng.integers(lo, hi + 1))):
            group = _place_group(rng, g, src, kind, p)
            if group is None:
                unplaced.append(kind)
            else:
                placed.extend(group)
    if p.clutter_per_m2 > 0:
        clutter, missed = _place_clutter(rng, g, p)
        placed.extend(clutter)
        unplaced.extend(["clutter"] * missed)
    objects, licenses = [], []
    for k, (model, (x, y, yaw)) in enumerate(placed):
        objects.append(SceneObject(
            f"{room.name}/{model.category}_{k}", model.category, model.placed(x, y, yaw),
            texture=model.texture, uv=model.uv, room=room.name, blocks_view=model.blocks_view,
            source=model.source))
        if model.license is not None:
            licenses.append(model.license)
    return objects, licenses, unplaced
