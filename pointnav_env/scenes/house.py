"""Procedural houses: floor plan -> walls with doorways, floors, ceilings, windows, lights,
furniture -> a :class:`Scene`.

Everything is drawn from one `numpy.random.Generator`; :func:`generate_house` with the same
seed and parameters gives the same geometry bit for bit.
"""

from __future__ import annotations

import dataclasses
from dataclasses import dataclass, field

import numpy as np
import trimesh

from pointnav_env.scenes import materials as mats
from pointnav_env.scenes.floorplan import FloorPlan, FloorPlanParams, generate_floor_plan
from pointnav_env.scenes.geometry import box_faces, colored_mesh, grid_face, planar_uv
from pointnav_env.scenes.placement import FurnishParams, furnish_room
from pointnav_env.scenes.scene import (
    Doorway,
    Light,
    Room,
    Scene,
    SceneMetadata,
    SceneObject,
    Texture,
)
from pointnav_env.scenes.walls import WallPiece, cut_doors, perpendicular_thickness, wall_pieces

LIGHT_CELL = 0.5  # m: size of the grid cells that carry baked lighting on big surfaces
INSET = 0.002  # m: walls overlap by slightly less than a thickness, so no faces coincide


@dataclass(frozen=True)
class HouseParams:
    """Named parameters of the house generator (metres unless stated).

    ``plan`` controls the footprint and rooms, ``furnish`` the furniture. ``catalog`` is
    used only through :func:`generate_house`'s ``catalog`` argument; here you choose which
    of its libraries may be used (``None``: all)."""

    plan: FloorPlanParams = field(default_factory=FloorPlanParams)
    furnish: FurnishParams = field(default_factory=FurnishParams)
    wall_height: tuple[float, float] = (2.4, 3.0)
    interior_wall_thickness: tuple[float, float] = (0.10, 0.15)
    exterior_wall_thickness: float = 0.2
    door_height: tuple[float, float] = (2.0, 2.1)
    window_prob: float = 0.6
    trim_color: tuple[int, int, int] = (235, 232, 225)
    light_intensity: tuple[float, float] = (0.7, 1.0)
    ambient: tuple[float, float] = (0.42, 0.52)
    material_variant: str = "standard"  # or "shifted": paints and floors never used otherwise

    def __post_init__(self) -> None:
        if self.material_variant not in mats.MATERIAL_VARIANTS:
            raise ValueError(f"unknown material_variant {self.material_variant!r}; valid: "
                             f"{', '.join(mats.MATERIAL_VARIANTS)}")
        lo, hi = self.wall_height
        if not 2.2 <= lo <= hi <= 4.0:
            raise ValueError(f"wall_height must lie within [2.2, 4.0] m, got {self.wall_height}")
        if self.door_height[1] > lo - 0.15:
            raise ValueError(f"door_height {self.door_height} leaves no lintel under walls of "
                             f"{lo} m; lower door_height or raise wall_height")

    def to_dict(self) -> dict:
        return dataclasses.asdict(self)


@dataclass
class _Builder:
    """Accumulates scene objects with unique names."""

    objects: list[SceneObject] = field(default_factory=list)

    def add(self, obj: SceneObject) -> None:
        self.objects.append(obj)


def _quad_object(name: str, category: str, origin, u, v, color, texture: Texture | None,
                 repeat: float, room: str | None) -> SceneObject:
    verts, faces = grid_face(origin, u, v, LIGHT_CELL)
    mesh = colored_mesh(verts, faces, color)
    uv = None
    if texture is not None:
        normal = np.cross(u, v)
        uv = planar_uv(verts, np.repeat(normal[None] / np.linalg.norm(normal), len(verts), 0),
                       repeat)
    return SceneObject(name, category, mesh, texture=texture, uv=uv, room=room)


def _interior(plan: FloorPlan, pieces: list[WallPiece]) -> dict[str, tuple[float, ...]]:
    """Each room's interior rectangle (inner wall faces): (x0, y0, x1, y1)."""
    out = {}
    for r in plan.rooms:
        q = r.rect

        def side(axis: str, const: float, lo: float, hi: float, room: str = r.name) -> float:
            ts = [p.thickness for p in pieces if p.axis == axis and abs(p.const - const) < 1e-6
                  and p.hi > lo + 1e-6 and p.lo < hi - 1e-6 and room in (p.side_neg, p.side_pos)]
            return max(ts, default=0.0) / 2

        out[r.name] = (q.x0 + side("y", q.x0, q.y0, q.y1), q.y0 + side("x", q.y0, q.x0, q.x1),
                       q.x1 - side("y", q.x1, q.y0, q.y1), q.y1 - side("x", q.y1, q.x0, q.x1))
    return out


def _wall_box(piece: WallPiece, a: float, b: float, z0: float, z1: float, pieces, at_lo: bool,
              at_hi: bool) -> tuple[np.ndarray, np.ndarray]:
    """Corner bounds of one solid wall box; X-running walls reach into the corners."""
    t = piece.thickness / 2
    if piece.axis == "x":
        ext_lo = perpendicular_thickness(pieces, "x", a, piece.const) / 2 - INSET if at_lo else 0
        ext_hi = perpendicular_thickness(pieces, "x", b, piece.const) / 2 - INSET if at_hi else 0
        return (np.array([a - max(ext_lo, 0), piece.const - t, z0]),
                np.array([b + max(ext_hi, 0), piece.const + t, z1]))
    sh_lo = perpendicular_thickness(pieces, "y", piece.const, a) / 2 - INSET if at_lo else 0
    sh_hi = perpendicular_thickness(pieces, "y", piece.const, b) / 2 - INSET if at_hi else 0
    return (np.array([piece.const - t, a + max(sh_lo, 0), z0]),
            np.array([piece.const + t, b - max(sh_hi, 0), z1]))


def _wall_faces(lo, hi, piece: WallPiece, paint: dict, exterior_rgb, bottom: bool,
                repeat: dict | None = None) -> list[tuple[str | None, trimesh.Trimesh, np.ndarray]]:
    """The faces of a closed wall box (so that top-down rays see its inside as solid), each
    coloured by the room it faces, as (room, mesh, uv) in face order; faces toward the
    outside are left out. ``repeat``: metres per texture repeat by room (default 1.5)."""
    neg_face, pos_face = ("-y", "+y") if piece.axis == "x" else ("-x", "+x")
    out = []
    for face in ("-x", "+x", "-y", "+y", "-z", "+z"):
        if face == "-z" and not bottom:
            continue
        room = piece.side_neg if face == neg_face else piece.side_pos if face == pos_face else (
            piece.side_neg or piece.side_pos)
        if face in (neg_face, pos_face) and room is None:
            continue  # faces the outside: nobody sees it, and the top closes the solid
        skip = tuple(f for f in ("-x", "+x", "-y", "+y", "-z", "+z") if f != face)
        v, f = box_faces(lo, hi, LIGHT_CELL, skip=skip)
        m = colored_mesh(v, f, paint.get(room, exterior_rgb))
        out.append((room, m, planar_uv(v, m.face_normals[np.arange(len(v)) // 3],
                                       (repeat or {}).get(room, 1.5))))
    return out


def _wall_mesh(lo, hi, piece: WallPiece, paint: dict, exterior_rgb, bottom: bool
               ) -> tuple[trimesh.Trimesh, np.ndarray]:
    """A closed wall box as one mesh (see :func:`_wall_faces`) and its UVs."""
    parts = _wall_faces(lo, hi, piece, paint, exterior_rgb, bottom)
    return (trimesh.util.concatenate([m for _, m, _ in parts]),
            np.concatenate([uv for _, _, uv in parts]))


def _add_wall_box(b: _Builder, name: str, category: str, lo, hi, piece: WallPiece, paint: dict,
                  plaster: Texture, owner: str | None, looks: dict | None) -> None:
    """One wall box as scene objects: a single object (v1), or, with ``looks`` (room ->
    SurfaceMaterial of photographed walls, world v2), one object per room faced, so that
    each room's side carries its own texture."""
    if looks is None:
        mesh, uv = _wall_mesh(lo, hi, piece, paint, (200, 200, 200), bottom=True)
        b.add(SceneObject(name, category, mesh, texture=plaster, uv=uv, room=owner,
                          blocks_view=True))
        return
    groups: dict[str | None, list] = {}
    for room, m, uv in _wall_faces(lo, hi, piece, paint, (200, 200, 200), True,
                                   {r: look.repeat_m for r, look in looks.items()}):
        groups.setdefault(room, []).append((m, uv))
    for k, (room, parts) in enumerate(groups.items()):
        look = looks.get(room)
        b.add(SceneObject(f"{name}_{k}", category,
                          trimesh.util.concatenate([m for m, _ in parts]),
                          texture=plaster if look is None else look.texture,
                          uv=np.concatenate([uv for _, uv in parts]), room=room or owner,
                          blocks_view=True))


def _build_walls(b: _Builder, plan: FloorPlan, pieces: list[WallPiece], height: float,
                 door_h: float, paint: dict, plaster: Texture, trim_rgb, rng,
                 window_prob: float, openings: dict | None = None,
                 looks: dict | None = None) -> None:
    """Walls, lintels, door casings and windows. World v2 only: ``openings`` maps the
    plan's wide openings (open-plan rooms, by door centre) to the height of the beam over
    them (no casing); ``looks`` gives photographed rooms their wall texture."""
    openings = openings or {}
    for k, piece in enumerate(pieces):
        solid, doors = cut_doors(piece, plan.doors)
        owner = piece.side_neg or piece.side_pos
        for j, (a, c) in enumerate(solid):
            lo, hi = _wall_box(piece, a, c, 0.0, height, pieces, abs(a - piece.lo) < 1e-6,
                               abs(c - piece.hi) < 1e-6)
            _add_wall_box(b, f"wall_{k}_{j}", "wall", lo, hi, piece, paint, plaster, owner, looks)
        for j, d in enumerate(doors):
            c = d.center[0] if piece.axis == "x" else d.center[1]
            top = openings.get(d.center, door_h)
            lo, hi = _wall_box(piece, c - d.width / 2, c + d.width / 2, top, height, pieces,
                               False, False)
            if hi[2] - lo[2] > 1e-3:
                _add_wall_box(b, f"lintel_{k}_{j}", "door_frame", lo, hi, piece, paint, plaster,
                              owner, looks)
            if d.center not in openings:
                b.add(SceneObject(f"door_trim_{k}_{j}", "door_frame",
                                  _door_trim(piece, c, d.width, door_h, trim_rgb), room=owner))
        if piece.exterior and piece.length > 1.6 and rng.random() < window_prob:
            _add_window(b, piece, k, rng, solid, owner)


def _door_trim(piece: WallPiece, c: float, width: float, door_h: float, rgb) -> trimesh.Trimesh:
    """Jamb and head casings: thin boxes 1.5 cm proud of both wall faces."""
    t, w = piece.thickness / 2 + 0.015, 0.06
    boxes = [(c - width / 2 - w, c - width / 2, 0.0, door_h + w),
             (c + width / 2, c + width / 2 + w, 0.0, door_h + w),
             (c - width / 2, c + width / 2, door_h, door_h + w)]
    parts = []
    for a0, a1, z0, z1 in boxes:
        if piece.axis == "x":
            lo, hi = [a0, piece.const - t, z0], [a1, piece.const + t, z1]
        else:
            lo, hi = [piece.const - t, a0, z0], [piece.const + t, a1, z1]
        v, f = box_faces(lo, hi, None)
        parts.append(colored_mesh(v, f, rgb))
    # the inner faces of the casing cover the doorway sides; the wall's jamb faces remain
    return trimesh.util.concatenate(parts)


def _add_window(b: _Builder, piece: WallPiece, k: int, rng, solid, room: str | None) -> None:
    """A window: a bright glazed panel with a frame, 1 cm proud of the wall's inner face."""
    spans = [(a, c) for a, c in solid if c - a > 1.6]
    if not spans or room is None:
        return
    a, c = spans[int(rng.integers(len(spans)))]
    width = min(c - a - 0.6, rng.uniform(0.9, 1.8))
    lo, hi = a + 0.3 + width / 2, c - 0.3 - width / 2
    # a window as wide as the span leaves lo == hi, which rounding can turn into hi < lo
    # (numpy then raises "high - low < 0"): it is centred, and no draw is made
    mid = rng.uniform(lo, hi) if hi > lo else (a + c) / 2
    sill, top = rng.uniform(0.8, 1.0), rng.uniform(2.0, 2.2)
    inward = +1 if piece.side_pos == room else -1  # room side of the wall
    face = piece.const + inward * (piece.thickness / 2)
    glass = np.array([0.72, 0.82, 0.95]) * rng.uniform(0.95, 1.0) * 255
    if piece.axis == "x":
        o = np.array([mid - width / 2, face + inward * 0.01, sill])
        u, v = np.array([width, 0, 0]), np.array([0, 0, top - sill])
    else:
        o = np.array([face + inward * 0.01, mid - width / 2, sill])
        u, v = np.array([0, width, 0]), np.array([0, 0, top - sill])
    if np.cross(u, v) @ np.array([0, inward, 0] if piece.axis == "x" else [inward, 0, 0]) < 0:
        o, u = o + u, -u
    verts, faces = grid_face(o, u, v, None)
    b.add(SceneObject(f"window_{k}", "window", colored_mesh(verts, faces, glass), room=room))
    frame = []
    for s0, s1, z0, z1 in ((-0.05, 0.0, sill - 0.05, top + 0.05),
                           (1.0, 1.05, sill - 0.05, top + 0.05),
                           (0.0, 1.0, sill - 0.05, sill), (0.0, 1.0, top, top + 0.05),
                           (0.48, 0.52, sill, top)):
        p0 = o + s0 * u
        p1 = o + s1 * u
        lo = np.minimum(p0, p1)
        hi = np.maximum(p0, p1)
        lo[2], hi[2] = z0, z1
        n = np.array([0, inward, 0] if piece.axis == "x" else [inward, 0, 0], float)
        lo, hi = np.minimum(lo, lo + 0.04 * n) - 0.0 * n, np.maximum(hi, hi + 0.04 * n)
        v2, f2 = box_faces(lo, hi, None)
        frame.append(colored_mesh(v2, f2, (240, 240, 238)))
    b.add(SceneObject(f"window_frame_{k}", "window", trimesh.util.concatenate(frame), room=room))


def _build_floors(b: _Builder, plan: FloorPlan, interior: dict, pieces, height: float,
                  floors: dict, ceiling_rgb) -> None:
    for r in plan.rooms:
        x0, y0, x1, y1 = interior[r.name]
        m = floors[r.name]
        b.add(_quad_object(f"{r.name}/floor", "floor", [x0, y0, 0.0], [x1 - x0, 0, 0],
                           [0, y1 - y0, 0], m.color, m.texture, m.repeat_m, r.name))
        b.add(_quad_object(f"{r.name}/ceiling", "ceiling", [x0, y0, height], [0, y1 - y0, 0],
                           [x1 - x0, 0, 0], ceiling_rgb, None, 1.0, r.name))
    for k, d in enumerate(plan.doors):  # threshold under each doorway
        t = max(p.thickness for p in pieces if p.axis == d.axis and abs(
            p.const - (d.center[1] if d.axis == "x" else d.center[0])) < 1e-3) / 2 + 0.002
        cx, cy = d.center
        m = floors[d.a]
        if d.axis == "x":
            o, u, v = [cx - d.width / 2, cy - t, 0.0], [d.width, 0, 0], [0, 2 * t, 0]
        else:
            o, u, v = [cx - t, cy - d.width / 2, 0.0], [2 * t, 0, 0], [0, d.width, 0]
        b.add(_quad_object(f"threshold_{k}", "floor", o, u, v, m.color, m.texture, m.repeat_m,
                           d.a))


def _lights(rng, plan: FloorPlan, interior: dict, height: float, intensity) -> list[Light]:
    out = []
    for r in plan.rooms:
        x0, y0, x1, y1 = interior[r.name]
        nx = max(1, round((x1 - x0) / 4.0))
        ny = max(1, round((y1 - y0) / 4.0))
        warm = rng.uniform(0.0, 0.12)
        for i in range(nx):
            for j in range(ny):
                p = (x0 + (i + 0.5) * (x1 - x0) / nx, y0 + (j + 0.5) * (y1 - y0) / ny,
                     height - 0.15)
                out.append(Light(p, float(rng.uniform(*intensity)),
                                 (1.0, 1.0 - 0.4 * warm, 1.0 - warm), r.name))
    return out


WORLDS: tuple[str, ...] = ("v1", "v2", "v2_heldout")
"""House generator versions: v1 (tidy rectangular rooms, kept bit for bit), v2
(:mod:`pointnav_env.scenes.house_v2`: open plans, door leaves, clutter, angled corners,
photographed surfaces, lights by room), and v2 in its held-out look (furniture, photographs,
paints and light moods no v1 or v2 house uses)."""


def generate_house(seed: int | np.random.Generator, params: HouseParams | None = None,
                   catalog=None, world: str = "v1") -> Scene:
    """Build one procedural house.

    Args:
        seed: an int seed, or the `numpy.random.Generator` to draw from.
        params: generator parameters (defaults: Gibson-like sizes; v2's own defaults are
            :data:`~pointnav_env.scenes.house_v2.V2_HOUSE`).
        catalog: an optional :class:`~pointnav_env.scenes.sweethome.SweetHomeCatalog`; its
            models furnish the house alongside the procedural library.
        world: the generator version, one of :data:`WORLDS`.

    Returns a :class:`Scene` with rooms, doorways, lights and licence records filled in.
    Raises :class:`~pointnav_env.scenes.floorplan.FloorPlanError` if ``params`` cannot be met,
    ValueError for an unknown ``world``.
    """
    if world not in WORLDS:
        raise ValueError(f"unknown world {world!r}; valid: {', '.join(WORLDS)}")
    if world in ("v2", "v2_heldout"):
        from pointnav_env.scenes.house_v2 import V2_HELDOUT, V2_HELDOUT_HOUSE, generate_house_v2

        if world == "v2_heldout":
            return generate_house_v2(seed, params or V2_HELDOUT_HOUSE, catalog, V2_HELDOUT)
        return generate_house_v2(seed, params, catalog)
    p = params or HouseParams()
    rng = seed if isinstance(seed, np.random.Generator) else np.random.default_rng(seed)
    plan = generate_floor_plan(rng, p.plan)
    height, door_h, t_in, pieces, interior, plaster = _structure(rng, p, plan)
    v = p.material_variant
    paint = {r.name: mats.wall_material(rng, r.name, plaster, v).color for r in plan.rooms}
    floors = {r.name: mats.floor_material(rng, r.room_type, r.name, v) for r in plan.rooms}
    b = _Builder()
    _build_walls(b, plan, pieces, height, door_h, paint, plaster, p.trim_color, rng, p.window_prob)
    _build_floors(b, plan, interior, pieces, height, floors, (246, 246, 244))
    rooms = [Room(r.name, r.room_type, *interior[r.name]) for r in plan.rooms]
    doorways = [Doorway(d.a, d.b, d.center, d.width, d.axis, door_h) for d in plan.doors]
    furnished, licenses, report = _furnish_rooms(rng, rooms, doorways, p.furnish, catalog)
    b.objects.extend(furnished)
    seed_value = seed if isinstance(seed, (int, np.integer)) else None
    meta = SceneMetadata(
        source="procedural", seed=None if seed_value is None else int(seed_value),
        params={"house": p.to_dict(), "wall_height": height, "door_height": door_h,
                "interior_wall_thickness": t_in, "area_m2": plan.area,
                "num_rooms": len(plan.rooms), "unplaced_furniture": report},
        licenses=_dedup(licenses))
    return Scene(b.objects, meta, floor_z=0.0, lights=_lights(rng, plan, interior, height,
                                                               p.light_intensity),
                 ambient=float(rng.uniform(*p.ambient)), rooms=rooms, doorways=doorways)


def _structure(rng: np.random.Generator, p: HouseParams, plan: FloorPlan) -> tuple:
    """The house's drawn sizes and wall layout: (wall height, door height, interior wall
    thickness (m), wall pieces, each room's interior rectangle, the plaster texture)."""
    height = round(float(rng.uniform(*p.wall_height)), 3)
    door_h = round(float(rng.uniform(*p.door_height)), 3)
    t_in = round(float(rng.uniform(*p.interior_wall_thickness)), 3)
    pieces = wall_pieces(plan, t_in, p.exterior_wall_thickness)
    interior = _interior(plan, pieces)
    return height, door_h, t_in, pieces, interior, Texture("plaster", mats.plaster_texture(rng))


def _furnish_rooms(rng: np.random.Generator, rooms: list[Room], doorways: list[Doorway],
                   furnish: FurnishParams, catalog, obstacles: dict | None = None
                   ) -> tuple[list[SceneObject], list, dict[str, list[str]]]:
    """Every room furnished in turn: the objects, the catalog models' licence records, and
    per room the categories that did not fit. ``obstacles``: room name -> polygons already
    standing there (world v2)."""
    objects, licenses, report = [], [], {}
    has_kitchen = any(r.room_type == "kitchen" for r in rooms)
    for room in rooms:
        objs, lic, unplaced = furnish_room(rng, room, doorways, furnish, catalog, has_kitchen,
                                           obstacles=(obstacles or {}).get(room.name, ()))
        objects.extend(objs)
        licenses.extend(lic)
        if unplaced:
            report[room.name] = unplaced
    return objects, licenses, report


def _dedup(records: list) -> list:
    seen, out = set(), []
    for r in records:
        if r.asset not in seen:
            seen.add(r.asset)
            out.append(r)
    return out
