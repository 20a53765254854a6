"""The `Scene`: geometry with materials, named semantic objects, lights and metadata.

Everything is in the world frame of :mod:`pointnav_env.conventions` (Z up, metres, floor at
``floor_z``). A scene is plain data: it renders, maps and pickles without a GL context.
"""

from __future__ import annotations

import dataclasses
from dataclasses import dataclass, field
from typing import Any

import numpy as np
import trimesh

# Semantic categories. Structure first, then furniture. A category is a plain string so that
# scene files can bring their own; these are the ones the procedural generator uses.
STRUCTURE_CATEGORIES: tuple[str, ...] = (
    "floor", "ceiling", "wall", "door_frame", "window",
)
FURNITURE_CATEGORIES: tuple[str, ...] = (
    "table", "desk", "chair", "bed", "nightstand", "sofa", "armchair", "coffee_table",
    "wardrobe", "bookcase", "kitchen_counter", "fridge", "toilet", "bathtub", "sink",
    "plant", "tv_stand", "dresser", "shelf", "rug", "lamp", "misc",
)


@dataclass
class Texture:
    """An image texture: (H, W, 3) uint8 sRGB, addressed by per-vertex UVs in [0, 1]
    (wrapping). ``name`` identifies it for caching and for the licence record."""

    name: str
    image: np.ndarray

    def __post_init__(self) -> None:
        img = np.asarray(self.image)
        if img.ndim != 3 or img.shape[2] not in (3, 4) or img.dtype != np.uint8:
            raise ValueError(f"texture {self.name!r} must be (H, W, 3|4) uint8, got "
                             f"{img.shape} {img.dtype}")


@dataclass
class SceneObject:
    """One named object of a scene.

    Attributes:
        name: unique within the scene, e.g. ``"bedroom_1/bed_0"``.
        category: semantic category, e.g. ``"wall"``, ``"table"`` (see the tuples above).
        mesh: world-frame triangle mesh (metres, Z up). ``mesh.visual.vertex_colors`` holds
            the albedo as (N, 4) uint8 RGBA; lighting is *not* baked in here.
        texture: optional image multiplied with the vertex albedo; then ``uv`` is (N, 2).
        uv: per-vertex texture coordinates, or ``None``.
        room: name of the room the object belongs to, if any.
        blocks_view: tall, opaque objects (walls, wardrobes, fridges, bookcases) that stop
            the amodal label's visibility rays; low furniture does not.
        source: where the geometry came from: ``"procedural"``, a catalog model id, a file.
    """

    name: str
    category: str
    mesh: trimesh.Trimesh
    texture: Texture | None = None
    uv: np.ndarray | None = None
    room: str | None = None
    blocks_view: bool = False
    source: str = "procedural"

    def __post_init__(self) -> None:
        n = len(self.mesh.vertices)
        if self.texture is not None:
            if self.uv is None or np.asarray(self.uv).shape != (n, 2):
                raise ValueError(f"object {self.name!r}: a texture needs uv of shape ({n}, 2)")

    @property
    def albedo(self) -> np.ndarray:
        """(N, 3) float32 albedo in [0, 1] per vertex."""
        vc = np.asarray(self.mesh.visual.vertex_colors)
        return vc[:, :3].astype(np.float32) / 255.0


@dataclass(frozen=True)
class Light:
    """A point light (a ceiling lamp), position in world metres, intensity ~ irradiance at
    1 m, linear RGB colour. ``room`` restricts it to one room's surfaces (walls block it)."""

    position: tuple[float, float, float]
    intensity: float = 1.0
    color: tuple[float, float, float] = (1.0, 1.0, 1.0)
    room: str | None = None


@dataclass(frozen=True)
class Room:
    """An axis-aligned room of a procedural house: interior rectangle (wall faces), in m."""

    name: str
    room_type: str
    x0: float
    y0: float
    x1: float
    y1: float

    @property
    def area(self) -> float:
        return (self.x1 - self.x0) * (self.y1 - self.y0)

    def contains(self, xy: np.ndarray, margin: float = 0.0) -> np.ndarray:
        """Boolean (...,) whether points (..., 2) lie inside the rectangle grown by margin."""
        p = np.asarray(xy)
        return ((p[..., 0] >= self.x0 - margin) & (p[..., 0] <= self.x1 + margin)
                & (p[..., 1] >= self.y0 - margin) & (p[..., 1] <= self.y1 + margin))


@dataclass(frozen=True)
class Doorway:
    """An opening between two rooms (or a room and the outside, ``room_b=None``): centre on
    the wall's axis, width along the wall, wall orientation ``"x"`` (wall runs along X) or
    ``"y"``."""

    room_a: str
    room_b: str | None
    center: tuple[float, float]
    width: float
    axis: str
    height: float = 2.05


@dataclass(frozen=True)
class LicenseRecord:
    """Attribution of one third-party asset used in a scene."""

    asset: str
    creator: str
    license: str
    source: str


@dataclass
class SceneMetadata:
    """Provenance: where the scene comes from and how to rebuild it."""

    source: str  # "procedural", "file:<path>", ...
    seed: int | None = None
    params: dict[str, Any] = field(default_factory=dict)
    licenses: list[LicenseRecord] = field(default_factory=list)


@dataclass
class Scene:
    """A world: objects, lights, rooms and doorways (procedural houses), floor height.

    Attributes:
        objects: all geometry, world frame (Z up, metres).
        floor_z: height of the walkable floor (0 for procedural houses).
        lights: point lights used to bake the shading; empty means ambient-only.
        ambient: ambient light level in [0, 1] added to every surface.
        rooms, doorways: the floor plan, when known.
        metadata: provenance and licences.
        lit: bake ``lights`` and ``ambient`` into the colours (procedural houses); ``False``
            renders the albedo as it is (scene files and scans, whose lighting is baked into
            their colours and textures already, as Habitat renders them: unlit).
        storeys: floor heights (m, ascending) of every storey, ``floor_z`` among them;
            empty means one storey at ``floor_z``.
        room_ambient: per room name, its ambient level in place of ``ambient`` (world v2's
            dim and bright rooms); rooms not named, and points in no room, use ``ambient``.
        render_objects: lighter geometry drawn in place of ``objects`` (a decimated scan);
            ``None`` draws ``objects``. Navigability, collisions and every map are built
            from ``objects``, so a simplified mesh changes the pictures, never the task.
    """

    objects: list[SceneObject]
    metadata: SceneMetadata
    floor_z: float = 0.0
    lights: list[Light] = field(default_factory=list)
    ambient: float = 0.45
    rooms: list[Room] = field(default_factory=list)
    doorways: list[Doorway] = field(default_factory=list)
    lit: bool = True
    storeys: tuple[float, ...] = ()
    render_objects: list[SceneObject] | None = None
    room_ambient: dict[str, float] = field(default_factory=dict)

    def __post_init__(self) -> None:
        names = [o.name for o in self.objects]
        if len(set(names)) != len(names):
            dup = sorted({n for n in names if names.count(n) > 1})
            raise ValueError(f"scene object names must be unique; repeated: {dup[:5]}")

    @property
    def bounds(self) -> np.ndarray:
        """(2, 3) world bounding box [[x, y, z] min, max] of all geometry, metres."""
        if not self.objects:
            raise ValueError("scene has no objects")
        b = np.array([o.mesh.bounds for o in self.objects])
        return np.stack([b[:, 0].min(axis=0), b[:, 1].max(axis=0)])

    def drawn(self) -> Scene:
        """The scene as the renderer draws it: ``render_objects`` in place of ``objects``
        when the scene has them, else the scene itself."""
        if self.render_objects is None:
            return self
        return dataclasses.replace(self, objects=self.render_objects, render_objects=None)

    def fingerprint(self) -> str:
        """16 hex digits of sha256 over every object's name, geometry, colours and texture,
        the lights and the ambient level: equal exactly when the scene is."""
        import hashlib

        h = hashlib.sha256()
        for o in self.objects:
            h.update(o.name.encode())
            for a in (np.asarray(o.mesh.vertices, np.float64), np.asarray(o.mesh.faces, np.int64),
                      np.asarray(o.mesh.visual.vertex_colors)):
                h.update(np.ascontiguousarray(a).tobytes())
            if o.texture is not None:
                h.update(np.ascontiguousarray(o.texture.image).tobytes())
        for light in self.lights:
            h.update(repr((light.position, light.intensity, light.color, light.room)).encode())
        h.update(repr((self.ambient, sorted(self.room_ambient.items()))).encode())
        return h.hexdigest()[:16]

    @property
    def storey_heights(self) -> tuple[float, ...]:
        """Floor heights (m, ascending) of the scene's storeys; ``(floor_z,)`` for one."""
        return tuple(self.storeys) or (self.floor_z,)

    @property
    def num_triangles(self) -> int:
        return int(sum(len(o.mesh.faces) for o in self.objects))

    def by_category(self, category: str) -> list[SceneObject]:
        return [o for o in self.objects if o.category == category]

    def get(self, name: str) -> SceneObject:
        for o in self.objects:
            if o.name == name:
                return o
        raise KeyError(f"no object named {name!r} in the scene")

    def combined_mesh(self, categories: tuple[str, ...] | None = None,
                      exclude: tuple[str, ...] = ()) -> trimesh.Trimesh:
        """All (or some categories of) geometry concatenated into one mesh (no visuals)."""
        parts = [trimesh.Trimesh(o.mesh.vertices, o.mesh.faces, process=False)
                 for o in self.objects
                 if (categories is None or o.category in categories)
                 and o.category not in exclude]
        if not parts:
            return trimesh.Trimesh(np.zeros((0, 3)), np.zeros((0, 3), dtype=np.int64))
        return trimesh.util.concatenate(parts)
