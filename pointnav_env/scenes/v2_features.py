"""The pieces world v2 adds to a v1 floor plan: open-plan openings, door leaves standing open,
cut (angled) corners, and lights that vary by room.

Pure geometry in metres, world frame (Z up); every draw comes from the generator passed in.
:mod:`pointnav_env.scenes.house_v2` puts them together.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, replace

import numpy as np
import trimesh

from pointnav_env.scenes.floorplan import FloorPlan, PlanDoor, _shared_edge
from pointnav_env.scenes.geometry import colored_mesh, grid_face, planar_uv
from pointnav_env.scenes.scene import Doorway, Light, Room

LIGHT_CELL = 0.5  # m, as the house's big surfaces (baked lighting per vertex)


@dataclass(frozen=True)
class V2Params:
    """What world v2 adds, with its rates (metres and degrees unless stated)."""

    open_plan_prob: float = 0.8  # living room joined to an adjacent kitchen / dining room
    merge_prob: float = 0.2  # any other adjacent pair (no bathroom) joined: L and T rooms
    open_min_edge: float = 2.0  # shared wall needed for an opening
    open_margin: float = 0.3  # wall kept at each end of an opening
    open_max_width: float = 4.5
    beam_depth: float = 0.25  # the beam left under the ceiling over an opening
    door_leaf_prob: float = 0.85
    door_angle_deg: tuple[float, float] = (20.0, 110.0)
    leaf_thickness: float = 0.04
    min_passage: float = 0.6  # leaf tip to far jamb, on doors the plan cannot do without
    corner_prob: float = 0.35  # per room: one corner cut by a wall at an angle
    corner_legs: tuple[float, float] = (0.5, 1.6)
    corner_door_margin: float = 0.3
    photo_floor_prob: float = 0.75
    photo_wall_prob: tuple[tuple[str, float], ...] = (("bathroom", 0.7), ("kitchen", 0.5))
    accent_wall_prob: float = 0.12  # other rooms: brick, stone or marble walls
    moods: tuple[tuple[str, float], ...] = (("neutral", 0.4), ("warm", 0.3), ("cold", 0.15),
                                            ("dim", 0.15))
    daylight: tuple[float, float] = (0.8, 1.4)  # intensity of a window's light
    reach_margin: float = 0.05  # beyond the agent radius, in the whole-house check


MOOD_COLOURS = {"neutral": (1.0, 0.97, 0.92), "warm": (1.0, 0.82, 0.62),
                "cold": (0.88, 0.95, 1.0), "dim": (1.0, 0.88, 0.74),
                # the held-out look's moods (never in a standard house)
                "sodium": (1.0, 0.7, 0.42), "fluorescent": (0.86, 1.0, 0.9),
                "daylight": (1.0, 1.0, 1.0)}
NO_CEILING_LIGHTS = ("daylight",)  # moods lit by their windows and ambient alone
DAYLIGHT_COLOUR = (0.86, 0.93, 1.0)
OPEN_PAIRS = ({"living_room", "kitchen"}, {"living_room", "dining_room"},
              {"kitchen", "dining_room"})


# --- open plan ---------------------------------------------------------------------------
def open_plan(rng: np.random.Generator, plan: FloorPlan, v: V2Params
              ) -> tuple[FloorPlan, list[PlanDoor]]:
    """Join some adjacent rooms by a wide opening in place of their door (or none): the
    living room with the kitchen or dining room (``open_plan_prob`` each), other pairs
    without a bathroom by ``merge_prob``. Returns the new plan and its openings."""
    openings = []
    doors = list(plan.doors)
    for i, a in enumerate(plan.rooms):
        for b in plan.rooms[i + 1:]:
            edge = _shared_edge(a.rect, b.rect)
            if edge is None or edge[3] - edge[2] < v.open_min_edge:
                continue
            types = {a.room_type, b.room_type}
            if "bathroom" in types:
                continue
            prob = v.open_plan_prob if types in OPEN_PAIRS else v.merge_prob
            if rng.random() >= prob:
                continue
            axis, const, lo, hi = edge
            width = round(min(hi - lo - 2 * v.open_margin, v.open_max_width), 3)
            mid = (lo + hi) / 2
            center = (round(mid, 3), const) if axis == "x" else (const, round(mid, 3))
            doors = [d for d in doors if {d.a, d.b} != {a.name, b.name}]
            opening = PlanDoor(a.name, b.name, center, width, axis)
            doors.append(opening)
            openings.append(opening)
    return replace(plan, doors=doors), openings


# --- door leaves -------------------------------------------------------------------------
def bridges(plan: FloorPlan) -> set[int]:
    """Indices of the plan's interior doors whose loss would cut a room off."""
    names = [r.name for r in plan.rooms]
    inner = [k for k, d in enumerate(plan.doors) if d.b is not None]

    def connected(without: int) -> bool:
        seen, todo = {names[0]}, [names[0]]
        while todo:
            n = todo.pop()
            for k in inner:
                d = plan.doors[k]
                if k != without and n in (d.a, d.b):
                    other = d.b if n == d.a else d.a
                    if other not in seen:
                        seen.add(other)
                        todo.append(other)
        return len(seen) == len(names)

    return {k for k in inner if not connected(k)}


@dataclass(frozen=True)
class DoorLeaf:
    """A door leaf standing open: hinge point (x, y) on the wall face of ``room``'s side;
    shut it would head ``closed_yaw`` (rad) from hinge to far jamb; it is turned by
    ``angle_deg`` (0 = shut) counter-clockwise (``turn`` +1) or clockwise (-1)."""

    door: int
    room: str
    hinge: tuple[float, float]
    closed_yaw: float
    turn: float
    length: float
    angle_deg: float

    @property
    def yaw(self) -> float:
        """Heading (rad) from hinge to tip."""
        return self.closed_yaw + self.turn * math.radians(self.angle_deg)

    def footprint(self, thickness: float) -> np.ndarray:
        """(4, 2) corners of the leaf's top-down rectangle, metres."""
        d = np.array([math.cos(self.yaw), math.sin(self.yaw)])
        n = np.array([-d[1], d[0]]) * thickness / 2
        h = np.asarray(self.hinge)
        tip = h + d * self.length
        return np.array([h - n, tip - n, tip + n, h + n])


def _room_side(plan: FloorPlan, door: PlanDoor, room: str) -> float:
    """+1 if ``room`` lies on the +normal side of the door's wall (+Y for an X wall)."""
    r = plan.room(room).rect
    if door.axis == "x":
        return 1.0 if (r.y0 + r.y1) / 2 > door.center[1] else -1.0
    return 1.0 if (r.x0 + r.x1) / 2 > door.center[0] else -1.0


def door_leaves(rng: np.random.Generator, plan: FloorPlan, openings: list[PlanDoor],
                wall_thickness: float, v: V2Params) -> list[DoorLeaf]:
    """Leaves on most interior doorways (not openings), hinged at a drawn jamb, swung into a
    drawn room (never into a corridor) by ``door_angle_deg``; on a door the plan cannot do without
    (a bridge) the
    angle leaves ``min_passage`` between the leaf's tip and the far jamb."""
    must = bridges(plan)
    out = []
    for k, d in enumerate(plan.doors):
        if d.b is None or d in openings or rng.random() >= v.door_leaf_prob:
            continue
        room = d.a if rng.random() < 0.5 else d.b
        kinds = {plan.room(d.a).room_type: d.a, plan.room(d.b).room_type: d.b}
        if "corridor" in kinds and len(kinds) == 2:  # doors open into rooms, not halls
            room = next(n for t, n in kinds.items() if t != "corridor")
        side = _room_side(plan, d, room)
        hinge_end = -1.0 if rng.random() < 0.5 else 1.0
        length = d.width - 0.02
        lo = v.door_angle_deg[0]
        if k in must and v.min_passage < 2 * length:
            lo = max(lo, math.degrees(2 * math.asin(v.min_passage / (2 * length))))
        angle = float(rng.uniform(lo, max(lo, v.door_angle_deg[1])))
        along = np.array([1.0, 0.0]) if d.axis == "x" else np.array([0.0, 1.0])
        normal = np.array([0.0, side]) if d.axis == "x" else np.array([side, 0.0])
        hinge = (np.asarray(d.center) + along * hinge_end * d.width / 2
                 + normal * wall_thickness / 2)
        closed = -hinge_end * along  # a shut leaf points from the hinge to the far jamb
        turn = 1.0 if closed[0] * normal[1] - closed[1] * normal[0] > 0 else -1.0
        out.append(DoorLeaf(k, room, (float(hinge[0]), float(hinge[1])),
                            math.atan2(closed[1], closed[0]), turn, length, angle))
    return out


def leaf_mesh(leaf: DoorLeaf, height: float, thickness: float, rgb) -> trimesh.Trimesh:
    """The leaf as a closed box from 1 cm above the floor to ``height`` (m)."""
    box = trimesh.creation.box((leaf.length, thickness, height - 0.01))
    c, s = math.cos(leaf.yaw), math.sin(leaf.yaw)
    cx = leaf.hinge[0] + c * leaf.length / 2
    cy = leaf.hinge[1] + s * leaf.length / 2
    box.apply_transform(np.array([[c, -s, 0, cx], [s, c, 0, cy],
                                  [0, 0, 1, 0.01 + (height - 0.01) / 2], [0, 0, 0, 1.0]]))
    faces = box.faces
    return colored_mesh(box.vertices[faces.reshape(-1)], np.arange(faces.size).reshape(-1, 3),
                        rgb)


# --- cut corners -------------------------------------------------------------------------
def cut_corners(rng: np.random.Generator, rooms: list[Room], doorways: list[Doorway],
                v: V2Params) -> dict[str, np.ndarray]:
    """Per room (not corridors, by ``corner_prob``), one corner cut off by a wall at an
    angle: the triangle (3, 2) between the corner and points ``corner_legs`` along its two
    walls (each at most 0.4 of the wall), kept clear of every doorway of the room."""
    out = {}
    for room in rooms:
        if room.room_type == "corridor" or room.area < 7.0 or rng.random() >= v.corner_prob:
            continue
        cx = room.x0 if rng.random() < 0.5 else room.x1
        cy = room.y0 if rng.random() < 0.5 else room.y1
        ax = min(rng.uniform(*v.corner_legs), 0.4 * (room.x1 - room.x0))
        ay = min(rng.uniform(*v.corner_legs), 0.4 * (room.y1 - room.y0))
        sx, sy = (1.0 if cx == room.x0 else -1.0), (1.0 if cy == room.y0 else -1.0)
        tri = np.array([[cx, cy], [cx + sx * ax, cy], [cx, cy + sy * ay]])
        if not any(_near_corner(d, room, tri, v.corner_door_margin) for d in doorways):
            out[room.name] = tri
    return out


def _near_corner(d: Doorway, room: Room, tri: np.ndarray, margin: float) -> bool:
    """Whether doorway ``d`` of ``room`` opens within ``margin`` of the cut triangle."""
    if room.name not in (d.room_a, d.room_b):
        return False
    lo, hi = tri.min(0) - margin, tri.max(0) + margin
    half = d.width / 2
    if d.axis == "x":
        return d.center[0] + half > lo[0] and d.center[0] - half < hi[0] and \
            lo[1] - 0.2 < d.center[1] < hi[1] + 0.2
    return d.center[1] + half > lo[1] and d.center[1] - half < hi[1] and \
        lo[0] - 0.2 < d.center[0] < hi[0] + 0.2


def corner_mesh(tri: np.ndarray, height: float, rgb, repeat_m: float
                ) -> tuple[trimesh.Trimesh, np.ndarray]:
    """A closed prism over the triangle (3, 2) from 1 mm above the floor to 1 mm under the
    ceiling (no face coincides with theirs), its angled face gridded for baked light.
    Returns the mesh (outward normals) and its UVs (N, 2)."""
    z0, z1 = 0.001, height - 0.001
    p = [np.array([x, y, 0.0]) for x, y in tri]
    if np.cross(p[1] - p[0], p[2] - p[0])[2] < 0:  # counter-clockwise seen from above
        p[1], p[2] = p[2], p[1]
    up = np.array([0.0, 0.0, z1 - z0])
    base = [q + [0, 0, z0] for q in p]
    parts = [grid_face(base[i], base[(i + 1) % 3] - base[i], up, LIGHT_CELL) for i in range(3)]
    top = np.array([q + [0, 0, z1] for q in p])
    bottom = np.array(base)
    parts += [(top, np.array([[0, 1, 2]])), (bottom, np.array([[0, 2, 1]]))]
    verts, faces, n = [], [], 0
    for vv, ff in parts:
        vv = vv[ff.reshape(-1)]
        verts.append(vv)
        faces.append(np.arange(len(vv)).reshape(-1, 3) + n)
        n += len(vv)
    mesh = colored_mesh(np.concatenate(verts), np.concatenate(faces), rgb)
    normals = mesh.face_normals[np.arange(len(mesh.vertices)) // 3]
    return mesh, planar_uv(mesh.vertices, normals, repeat_m)


# --- lights ------------------------------------------------------------------------------
def room_moods(rng: np.random.Generator, rooms: list[Room], v: V2Params) -> dict[str, str]:
    names = [m for m, _ in v.moods]
    w = np.array([p for _, p in v.moods], float)
    return {r.name: names[int(rng.choice(len(names), p=w / w.sum()))] for r in rooms}


def mood_lights(rng: np.random.Generator, rooms: list[Room], moods: dict[str, str],
                height: float, intensity: tuple[float, float], windows: list[tuple]
                ) -> tuple[list[Light], dict[str, float]]:
    """Ceiling lights coloured and dimmed by each room's mood, a daylight source inside
    every window (``windows``: (room, centre (3,), inward normal (3,), intensity)), and
    each room's ambient level (dim rooms darker)."""
    out, ambient = [], {}
    for r in rooms:
        mood = moods[r.name]
        scale = rng.uniform(0.35, 0.6) if mood == "dim" else rng.uniform(0.9, 1.2)
        ambient[r.name] = float(rng.uniform(0.18, 0.3) if mood == "dim"
                                else rng.uniform(0.32, 0.5))
        nx, ny = max(1, round((r.x1 - r.x0) / 4.0)), max(1, round((r.y1 - r.y0) / 4.0))
        if mood in NO_CEILING_LIGHTS:
            nx = ny = 0
        for i in range(nx):
            for j in range(ny):
                p = (r.x0 + (i + 0.5) * (r.x1 - r.x0) / nx, r.y0 + (j + 0.5) * (r.y1 - r.y0) / ny,
                     height - 0.15)
                out.append(Light(p, float(rng.uniform(*intensity) * scale),
                                 MOOD_COLOURS[mood], r.name))
    for room, centre, inward, level in windows:
        p = np.asarray(centre) + 0.7 * np.asarray(inward)
        out.append(Light((float(p[0]), float(p[1]), float(p[2])), float(level),
                         DAYLIGHT_COLOUR, room))
    return out, ambient
