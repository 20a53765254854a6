"""World v2 houses: v1's generator (``house.py``) with what real homes have and v1 lacks.

Added to a v1-style plan, every draw from the one generator:

* open-plan rooms: the living room joined to the kitchen / dining room by a wide opening
  (a beam under the ceiling, no door), other pairs sometimes, which makes L and T rooms;
* corridors down to 0.9 m, more loops between rooms;
* door leaves standing open at 20-110 deg on most doorways (thin, 2 m tall obstacles);
* a corner of some rooms cut off by a wall at an angle (30-70 deg, legs 0.5-1.6 m);
* chairs pulled out from their tables and turned; clutter 0.2-0.6 m tall on the floor
  (boxes, baskets, bins, plants, toys, stools; a messy room has three times as much);
* photographed floors and walls from Sweet Home 3D's texture catalog (procedural ones
  when its jar is absent; the scene metadata says which, and lists each photo's licence);
* lights that vary by room: warm, cold, neutral and dim rooms, daylight at the windows.

Every room stays reachable for the agent: when a whole-house check (:mod:`reachability`)
finds a room cut off, every door leaf is opened wide, then that room's clutter cleared, and
the house is drawn again if that does not do.
"""

from __future__ import annotations

import dataclasses

import numpy as np

from pointnav_env.conventions import AGENT_RADIUS
from pointnav_env.scenes import materials as mats
from pointnav_env.scenes.catalog_choice import HELD_OUT_LIBRARY, TRAIN_LIBRARIES
from pointnav_env.scenes.floorplan import FloorPlanError, FloorPlanParams, generate_floor_plan
from pointnav_env.scenes.house import (
    HouseParams,
    _build_floors,
    _build_walls,
    _Builder,
    _dedup,
    _furnish_rooms,
    _structure,
)
from pointnav_env.scenes.materials import SurfaceMaterial
from pointnav_env.scenes.placement import FurnishParams
from pointnav_env.scenes.reachability import unreachable_rooms
from pointnav_env.scenes.scene import Doorway, Room, Scene, SceneMetadata, SceneObject, Texture
from pointnav_env.scenes.sweethome import textures as photos
from pointnav_env.scenes.v2_features import (
    V2Params,
    corner_mesh,
    cut_corners,
    door_leaves,
    leaf_mesh,
    mood_lights,
    open_plan,
    room_moods,
)

V2_HOUSE = HouseParams(
    plan=FloorPlanParams(corridor_prob=0.6, corridor_width=(0.9, 1.3), extra_door_prob=0.45,
                         cut_corner_prob=0.4),
    furnish=FurnishParams(walk_margin=0.08, chair_pullout=(0.05, 0.45), chair_turn_deg=35.0,
                          clutter_per_m2=0.12, messy_room_prob=0.3,
                          catalog_libraries=TRAIN_LIBRARIES),
    light_intensity=(0.6, 1.1))
"""World v2's default house parameters (the Sweet Home 3D furniture of the training
libraries only)."""

V2_HELDOUT_HOUSE = dataclasses.replace(
    V2_HOUSE, furnish=dataclasses.replace(V2_HOUSE.furnish, catalog_libraries=(HELD_OUT_LIBRARY,),
                                          catalog_prob=0.8),
    material_variant="shifted")
V2_HELDOUT = V2Params(moods=(("sodium", 0.35), ("daylight", 0.35), ("fluorescent", 0.3)))
"""The held-out look (world ``v2_heldout``): furniture from the held-out library, the
held-out photographs and paints, and light moods no standard house has (sodium-orange,
daylight alone with the ceiling lights off, green-tinted fluorescent)."""

LOOK_OF_VARIANT = {"standard": "standard", "shifted": "heldout"}
FLOOR_KINDS_BY_ROOM = {"kitchen": ("tile", "stone"), "bathroom": ("tile",),
                       "corridor": ("wood", "tile", "stone")}
LEAF_COLOURS = ((238, 236, 230), (176, 128, 84), (120, 84, 56), (214, 206, 190))
MAX_TRIES = 5


def generate_house_v2(seed: int | np.random.Generator, params: HouseParams | None = None,
                      catalog=None, v2: V2Params | None = None) -> Scene:
    """Build one world-v2 house (see the module docstring); arguments as
    :func:`~pointnav_env.scenes.house.generate_house`, ``v2`` the rates of what v2 adds.

    Raises :class:`FloorPlanError` if no draw of ``MAX_TRIES`` keeps every room reachable.
    """
    p, v = params or V2_HOUSE, v2 or V2Params()
    rng = seed if isinstance(seed, np.random.Generator) else np.random.default_rng(seed)
    textures = photos.open_textures()
    for _ in range(MAX_TRIES):
        scene = _try_house(rng, p, v, catalog, textures)
        if scene is not None:
            if isinstance(seed, (int, np.integer)):
                scene.metadata.seed = int(seed)
            return scene
    raise FloorPlanError(f"no house in {MAX_TRIES} draws kept every room reachable")


def _surfaces(rng, plan, v: V2Params, variant: str, textures, plaster: Texture):
    """Per room: paint colour, floor material and (photographed rooms) wall material."""
    look = LOOK_OF_VARIANT[variant]
    paint, floors, walls = {}, {}, {}
    wall_prob = dict(v.photo_wall_prob)
    for r in plan.rooms:
        paint[r.name] = mats.wall_material(rng, r.name, plaster, variant).color
        floors[r.name] = mats.floor_material(rng, r.room_type, r.name, variant)
        if textures is None:
            continue
        if rng.random() < v.photo_floor_prob:
            kinds = FLOOR_KINDS_BY_ROOM.get(r.room_type, ("wood", "stone", "tile"))
            photo = photos.choose(textures, kinds, look, rng)
            if photo is not None:
                floors[r.name] = SurfaceMaterial(photo.texture, photo.size_m, (255, 255, 255))
        if rng.random() < wall_prob.get(r.room_type, v.accent_wall_prob):
            kinds = (("wall_tile", "marble") if r.room_type in wall_prob
                     else ("brick", "stone_wall", "marble", "plaster"))
            photo = photos.choose(textures, kinds, look, rng)
            if photo is not None:
                walls[r.name] = SurfaceMaterial(photo.texture, photo.size_m, (255, 255, 255))
                paint[r.name] = (255, 255, 255)
    return paint, floors, walls


def _licences(objects: list[SceneObject], textures) -> list:
    used = {o.texture.name for o in objects if o.texture is not None}
    return [t.license for t in textures or () if t.texture.name in used]


def _try_house(rng, p: HouseParams, v: V2Params, catalog, textures) -> Scene | None:
    plan, openings = open_plan(rng, generate_floor_plan(rng, p.plan), v)
    height, door_h, t_in, pieces, interior, plaster = _structure(rng, p, plan)
    paint, floors, looks = _surfaces(rng, plan, v, p.material_variant, textures, plaster)
    b = _Builder()
    beams = {o.center: round(height - v.beam_depth, 3) for o in openings}
    _build_walls(b, plan, pieces, height, door_h, paint, plaster, p.trim_color, rng,
                 p.window_prob, openings=beams, looks=looks)
    _build_floors(b, plan, interior, pieces, height, floors, (246, 246, 244))
    rooms = [Room(r.name, r.room_type, *interior[r.name]) for r in plan.rooms]
    doorways = [Doorway(d.a, d.b, d.center, d.width, d.axis,
                        beams.get(d.center, door_h)) for d in plan.doors]
    corners = cut_corners(rng, rooms, doorways, v)
    for name, tri in corners.items():
        look = looks.get(name)
        mesh, uv = corner_mesh(tri, height, paint[name], 1.5 if look is None else look.repeat_m)
        b.add(SceneObject(f"{name}/cut_corner", "wall", mesh,
                          texture=plaster if look is None else look.texture, uv=uv, room=name,
                          blocks_view=True))
    leaves = door_leaves(rng, plan, openings, t_in, v)
    leaf_rgb = LEAF_COLOURS[int(rng.integers(len(LEAF_COLOURS)))]
    obstacles: dict[str, list[np.ndarray]] = {n: [t] for n, t in corners.items()}
    for leaf in leaves:
        obstacles.setdefault(leaf.room, []).append(leaf.footprint(v.leaf_thickness + 0.04))
    furnished, licenses, report = _furnish_rooms(rng, rooms, doorways, p.furnish, catalog,
                                                 obstacles)
    leaf_objs = [SceneObject(f"door_leaf_{leaf.door}", "door",
                             leaf_mesh(leaf, door_h - 0.01, v.leaf_thickness, leaf_rgb),
                             room=leaf.room) for leaf in leaves]
    fixes = _keep_reachable(b.objects, furnished, leaf_objs, leaves, rooms, door_h, v, leaf_rgb)
    if fixes is None:
        return None
    objects = b.objects + furnished + leaf_objs
    moods = room_moods(rng, rooms, v)
    lights, ambient = mood_lights(rng, rooms, moods, height, p.light_intensity,
                                  _windows(b.objects, rng, v))
    meta = SceneMetadata(
        source="procedural", params={
            "world": "v2", "house": p.to_dict(), "v2": dataclasses.asdict(v),
            "wall_height": height, "door_height": door_h, "interior_wall_thickness": t_in,
            "area_m2": plan.area, "num_rooms": len(plan.rooms), "unplaced_furniture": report,
            "textures": "sh3d" if textures is not None else "procedural",
            "openings": len(openings), "door_leaves": len(leaf_objs),
            "cut_corners": len(corners), "moods": moods, "reachability_fixes": fixes,
            "clutter": sum(o.category == "clutter" for o in furnished)},
        licenses=_dedup(licenses + _licences(objects, textures)))
    return Scene(objects, meta, floor_z=0.0, lights=lights,
                 ambient=float(rng.uniform(*p.ambient)), rooms=rooms, doorways=doorways,
                 room_ambient=ambient)


def _keep_reachable(structure, furnished, leaf_objs, leaves, rooms, door_h, v: V2Params,
                    leaf_rgb) -> list[str] | None:
    """Make every room reachable in place: when a room is cut off, open every door leaf to
    100 deg (a leaf can cut off a room it does not stand in), then clear the cut-off rooms'
    clutter. Returns what was done, or ``None`` if rooms stay cut off."""
    fixes = []
    for step in ("open doors", "clear clutter"):
        stuck = unreachable_rooms(structure + furnished + leaf_objs, rooms, AGENT_RADIUS,
                                  v.reach_margin)
        if not stuck:
            return fixes
        fixes.append(f"{step}: {', '.join(stuck)}")
        if step == "open doors":
            for k, leaf in enumerate(leaves):
                leaves[k] = dataclasses.replace(leaf, angle_deg=100.0)
                leaf_objs[k] = dataclasses.replace(
                    leaf_objs[k], mesh=leaf_mesh(leaves[k], door_h - 0.01, v.leaf_thickness,
                                                 leaf_rgb))
        else:
            furnished[:] = [o for o in furnished
                            if not (o.category == "clutter" and o.room in stuck)]
    stuck = unreachable_rooms(structure + furnished + leaf_objs, rooms, AGENT_RADIUS,
                              v.reach_margin)
    return fixes if not stuck else None


def _windows(objects: list[SceneObject], rng, v: V2Params) -> list[tuple]:
    """(room, centre (3,), inward normal (3,), daylight intensity) of every window pane."""
    out = []
    for o in objects:
        if o.category == "window" and o.name.startswith("window_") and o.room is not None:
            m = o.mesh
            normal = np.asarray(m.face_normals[0])
            out.append((o.room, np.asarray(m.vertices).mean(0), normal,
                        float(rng.uniform(*v.daylight))))
    return out
