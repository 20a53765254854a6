"""The Sweet Home 3D furniture catalog as a source of :class:`FurnitureModel`.

Reads the ``*.sh3f`` libraries of the Debian package ``sweethome3d-furniture`` (zip files
with a ``PluginFurnitureCatalog.properties`` and one folder of OBJ + MTL + textures per
model), maps each entry onto our furniture categories, and turns a model into a
:class:`~pointnav_env.scenes.furniture_model.FurnitureModel`:

1. the OBJ is read straight from the zip (textures too), all parts concatenated;
2. albedo per vertex: a textured part samples its texture at the vertex UVs (from a
   box-filtered copy of at most ``TEXTURE_SAMPLE_SIZE`` px, so a vertex gets the local mean
   colour rather than one texel), not multiplied by the diffuse colour, as Sweet Home 3D
   draws it; an untextured part takes its diffuse colour (Kd). Alpha is always 255 (glass
   is drawn opaque);
3. more than ``MAX_FACES`` triangles are decimated when the optional ``fast_simplification``
   is installed (coincident vertices welded first, colours taken from the nearest original
   vertex); without it the model keeps all its triangles (60 of the 260 usable models have
   more, up to 168k, mostly plants);
4. the entry's ``modelRotation`` (a row-major 3 x 3 matrix applied to the Y-up OBJ
   coordinates, as Sweet Home 3D does) and then ``up_axis_rotation("y")``. Sweet Home 3D
   models face +Z in their OBJ frame, which this maps to -Y: the front faces -Y, the back
   (headboard, backrest) is at +Y, as :mod:`~pointnav_env.scenes.furniture_model` requires;
5. a non-uniform scale to the catalog's width (X), depth (Y) and height (Z), the footprint
   box centred on the origin and the lowest point at z = 0 (metres);
6. shading: models of at most ``FLAT_SHADING_MAX_FACES`` triangles get unmerged vertices
   (three per triangle), so that vertex normals are face normals and baked lighting is flat
   and exact on these mostly boxy models (187 of the 260 OBJ files carry no normals, and
   their shared vertices would round every box corner). Larger ones (only without a
   decimator) keep the OBJ's shared vertices and thus smooth normals, which suits their
   dense organic shapes (plants, cushions) and costs a third of the memory.

Processed meshes are cached as ``.npz`` files (see :class:`SweetHomeCatalog`), so a warm
load takes about a millisecond.

Licences: every model gets a :class:`LicenseRecord` naming its creator and its library's
licence (``CC0`` for Blend Swap CC-0, ``CC-BY 3.0`` / ``CC-BY 3.0 US`` for the others).

Command line: ``python -m pointnav_env.scenes.sweethome --list`` prints the entries per
category and library and the excluded ones per reason; ``--prebuild`` loads every model
once into the cache and reports failures.
"""

from __future__ import annotations

import argparse
import collections
import functools
import hashlib
import io
import logging
import os
import posixpath
import re
import sys
import tempfile
import time
import warnings
import zipfile
from collections.abc import Callable, Sequence
from dataclasses import dataclass
from pathlib import Path

import numpy as np
import trimesh
from PIL import Image

from pointnav_env.conventions import up_axis_rotation
from pointnav_env.scenes.furniture_model import FurnitureModel, Placement
from pointnav_env.scenes.scene import LicenseRecord

log = logging.getLogger(__name__)

DEFAULT_CATALOG_DIR = Path("/usr/share/sweethome3d/furniture")
CACHE_ENV_VAR = "INDOPOINTNAV_CACHE"
"""If set, the cache lives in ``$INDOPOINTNAV_CACHE/sweethome3d``."""
EXCLUDED_LIBRARIES: tuple[str, ...] = ("Reallusion",)  # people, not furniture
PROCESSING_VERSION = 3
"""Bump when the mesh processing changes: it invalidates every cached mesh."""
MAX_FACES = 8_000
FLAT_SHADING_MAX_FACES = 20_000
TEXTURE_SAMPLE_SIZE = 32  # px, longest side of the filtered texture that is sampled
MIN_FOOTPRINT = 0.25  # m, smallest max(width, depth) kept
MIN_HEIGHT = 0.10  # m
MAX_HEIGHT = 2.5  # m, taller ones would pierce the ceiling
MAX_ELEVATION = 0.05  # m; higher means wall-mounted (cabinets, basins), not floor-standing
ROOM_TYPES: tuple[str, ...] = ("living_room", "kitchen", "bedroom", "bathroom", "office",
                               "corridor", "dining_room")


# --- catalog entries ------------------------------------------------------------------

@dataclass(frozen=True)
class CatalogEntry:
    """One usable model of the catalog. Sizes in metres, as the catalog gives them (the
    loaded model is scaled to exactly these).

    Attributes:
        id: the catalog id, e.g. ``"Blend Swap CC-0#bed1"``; unique over the libraries.
        name: English display name, e.g. ``"Bed"``.
        library: the library's file stem, e.g. ``"BlendSwap-CC-0"``.
        category: our category (one of ``scene.FURNITURE_CATEGORIES``).
        sh3d_category: Sweet Home 3D's category, e.g. ``"Bedroom"``.
        room_types: the room types it suits, e.g. ``("bedroom",)``.
        width, depth, height: extents along the model's X, Y (front-back) and Z.
        creator, license: attribution (license as ``"CC0"``, ``"CC-BY 3.0"``, ...).
        model_path_in_zip: the OBJ's path inside the zip, without a leading slash.
        zip_path: the ``.sh3f`` file.
        blocks_view, placement: as in :class:`FurnitureModel`.
        model_rotation: row-major 3 x 3 rotation of the Y-up OBJ, or ``None``.
        tags: the catalog's tags.
    """

    id: str
    name: str
    library: str
    category: str
    sh3d_category: str
    room_types: tuple[str, ...]
    width: float
    depth: float
    height: float
    creator: str
    license: str
    model_path_in_zip: str
    zip_path: Path
    blocks_view: bool
    placement: Placement
    model_rotation: tuple[float, ...] | None = None
    tags: tuple[str, ...] = ()

    @property
    def license_record(self) -> LicenseRecord:
        return LicenseRecord(asset=self.id, creator=self.creator, license=self.license,
                             source=f"Sweet Home 3D furniture library {self.library}")


class ModelLoadError(RuntimeError):
    """A catalog model could not be turned into a mesh."""


def parse_properties(text: str) -> dict[str, str]:
    """Parse a Java ``.properties`` text (comments, ``key=value`` / ``key: value`` /
    ``key value``, backslash line continuation, ``\\uXXXX`` and other escapes)."""
    out: dict[str, str] = {}
    logical = ""
    for raw in text.splitlines():
        line = raw.lstrip()
        if not logical and (not line or line[0] in "#!"):
            continue
        trailing = len(line) - len(line.rstrip("\\"))
        if trailing % 2 == 1:
            logical += line[:-1]
            continue
        logical += line
        m = re.match(r"((?:[^=:\s\\]|\\.)*)\s*[=:\s]?\s*(.*)$", logical)
        logical = ""
        if m:
            out[_unescape(m.group(1))] = _unescape(m.group(2))
    return out


def _unescape(s: str) -> str:
    table = {"t": "\t", "n": "\n", "r": "\r", "f": "\f"}

    def sub(m: re.Match) -> str:
        g = m.group(1)
        if g.startswith("u"):
            return chr(int(g[1:], 16))
        return table.get(g, g)

    return re.sub(r"\\(u[0-9a-fA-F]{4}|.)", sub, s)


def _license_name(library_license: str, license_file: str) -> str:
    """A short licence name from a library's ``license=`` text, else its LICENSE.TXT."""
    for text in (library_license.lower(), license_file.lower()):
        if "public domain" in text or "creative commons zero" in text or "cc0" in text:
            return "CC0"
        if "attribution 3.0" in text:
            return "CC-BY 3.0 US" if "united states" in text else "CC-BY 3.0"
        if "attribution" in text:
            return "CC-BY"
    return library_license.strip() or "unknown (see LICENSE.TXT)"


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


@dataclass(frozen=True)
class RawEntry:
    """The catalog's fields of one entry as read, sizes in metres (input of
    :func:`classify`)."""

    id: str
    name: str
    sh3d_category: str
    tags: tuple[str, ...]
    width: float
    depth: float
    height: float
    elevation: float
    door_or_window: bool
    light: bool
    creator: str
    model: str
    rotation: tuple[float, ...] | None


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


# --- reading a library --------------------------------------------------------------

def _float(props: dict[str, str], key: str, default: float = 0.0) -> float:
    try:
        return float(props.get(key, default))
    except ValueError:
        return default


def _raw_entries(props: dict[str, str]) -> list[RawEntry]:
    numbers = sorted(int(k.split("#")[1]) for k in props if re.fullmatch(r"id#\d+", k))
    out = []
    for n in numbers:
        g = props.get
        try:
            rotation = tuple(float(x) for x in g(f"modelRotation#{n}", "").split())
        except ValueError:
            rotation = ()  # unreadable: ignored
        out.append(RawEntry(
            id=g(f"id#{n}", ""), name=g(f"name#{n}", ""),
            sh3d_category=g(f"category#{n}", ""),
            tags=tuple(t.strip() for t in g(f"tags#{n}", "").split(",") if t.strip()),
            width=_float(props, f"width#{n}") / 100.0,
            depth=_float(props, f"depth#{n}") / 100.0,
            height=_float(props, f"height#{n}") / 100.0,
            elevation=_float(props, f"elevation#{n}") / 100.0,
            door_or_window=g(f"doorOrWindow#{n}", "false").strip().lower() == "true",
            light=f"lightSourceX#{n}" in props,
            creator=g(f"creator#{n}", "unknown"),
            model=g(f"model#{n}", "").lstrip("/"),
            rotation=rotation if len(rotation) == 9 else None))
    return out


def _read_library(zip_path: Path) -> tuple[list[CatalogEntry], list[tuple[str, str]]]:
    """Usable entries of one library and the ``(id, reason)`` of those left out."""
    lib = zip_path.stem
    with zipfile.ZipFile(zip_path) as zf:
        props = parse_properties(zf.read("PluginFurnitureCatalog.properties")
                                 .decode("iso-8859-1"))
        names = {n.upper(): n for n in zf.namelist()}
        lic_file = (zf.read(names["LICENSE.TXT"]).decode("utf-8", "replace")
                    if "LICENSE.TXT" in names else "")
    license_name = _license_name(props.get("license", ""), lic_file)
    entries, excluded = [], []
    for raw in _raw_entries(props):
        category, reason = classify(raw)
        if category is None:
            excluded.append((raw.id, reason))
            continue
        entries.append(CatalogEntry(
            id=raw.id, name=raw.name, library=lib, category=category,
            sh3d_category=raw.sh3d_category,
            room_types=_room_types(category, raw.sh3d_category, raw.tags),
            width=raw.width, depth=raw.depth, height=raw.height, creator=raw.creator,
            license=license_name, model_path_in_zip=raw.model, zip_path=zip_path,
            blocks_view=_blocks_view(category, raw.height),
            placement=_placement(category, raw.name), model_rotation=raw.rotation,
            tags=raw.tags))
    return entries, excluded


# --- turning a model into a mesh ------------------------------------------------------

class _ZipFolderResolver(trimesh.resolvers.Resolver):
    """Resolves an OBJ's MTL and textures inside its zip folder: by relative path, else by
    file name (MTLs often name textures by absolute paths of the author's disk), ignoring
    case."""

    def __init__(self, zf: zipfile.ZipFile, folder: str):
        self.zf, self.folder = zf, folder.strip("/")
        prefix = self.folder + "/" if self.folder else ""
        self.index: dict[str, str] = {}
        for n in zf.namelist():
            if n.startswith(prefix) and not n.endswith("/"):
                self.index[n[len(prefix):].lower()] = n
        for n in list(self.index.values()):
            self.index.setdefault(posixpath.basename(n).lower(), n)

    def get(self, name):
        if isinstance(name, bytes):
            name = name.decode("utf-8", "replace")
        key = str(name).replace("\\", "/").strip().lower().removeprefix("./")
        hit = self.index.get(key) or self.index.get(posixpath.basename(key))
        if hit is None:
            raise KeyError(f"{name!r} not in {self.folder}/")
        return self.zf.read(hit)

    def write(self, name, data):
        raise NotImplementedError("the catalog is read-only")

    def namespaced(self, namespace):
        return _ZipFolderResolver(self.zf, posixpath.join(self.folder, namespace))

    def keys(self):
        return list(self.index)


def _sample_texture(image: Image.Image, uv: np.ndarray) -> np.ndarray:
    """(N, 3) uint8 colours of a box-filtered copy of ``image`` at UVs (N, 2) (wrapping;
    v = 0 is the image's bottom row)."""
    img = image.convert("RGB")
    w, h = img.size
    scale = TEXTURE_SAMPLE_SIZE / max(w, h)
    if scale < 1.0:
        size = (max(1, round(w * scale)), max(1, round(h * scale)))
        img = img.resize(size, Image.Resampling.BOX)
    arr = np.asarray(img)
    uv = np.nan_to_num(np.asarray(uv, dtype=np.float64))
    frac = uv - np.floor(uv)
    frac[(frac == 0) & (uv > 0)] = 1.0 - 1e-9  # u = 1 is the last texel, not the first
    rows = np.clip(((1.0 - frac[:, 1]) * arr.shape[0]).astype(int), 0, arr.shape[0] - 1)
    cols = np.clip((frac[:, 0] * arr.shape[1]).astype(int), 0, arr.shape[1] - 1)
    return arr[rows, cols]


def _part_colors(mesh: trimesh.Trimesh) -> np.ndarray:
    """(N, 4) uint8 albedo per vertex of one OBJ part."""
    n = len(mesh.vertices)
    vis = mesh.visual
    material = getattr(vis, "material", None)
    if material is None:
        if getattr(vis, "kind", None) in ("vertex", "face"):
            colors = vis.vertex_colors  # type: ignore[union-attr]
            return np.asarray(colors, dtype=np.uint8).copy()
        return np.full((n, 4), 200, dtype=np.uint8)
    image, uv = getattr(material, "image", None), getattr(vis, "uv", None)
    if image is not None and uv is not None and len(uv) == n:
        # the texture alone, not times Kd: Sweet Home 3D draws it so (its icons match
        # the texture's colour even where Kd is a dark brown)
        rgb = _sample_texture(image, uv).astype(np.float64)
    else:
        diffuse = getattr(material, "diffuse", None)
        if diffuse is None:
            diffuse = getattr(material, "main_color", (200, 200, 200, 255))
        rgb = np.broadcast_to(np.asarray(diffuse, dtype=np.float64).ravel()[:3], (n, 3))
    out = np.full((n, 4), 255, dtype=np.uint8)
    out[:, :3] = np.clip(np.rint(rgb), 0, 255)
    return out


def _read_obj(zf: zipfile.ZipFile, path: str) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """All parts of an OBJ in the zip, concatenated: vertices (N, 3) float64 in the OBJ's
    frame (Y up, the file's unit), faces (M, 3) int64, colours (N, 4) uint8."""
    try:
        data = zf.read(path)
    except KeyError as e:
        raise ModelLoadError(f"no {path!r} in {zf.filename}") from e
    resolver = _ZipFolderResolver(zf, posixpath.dirname(path))
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", RuntimeWarning)
        scene = trimesh.load(io.BytesIO(data), file_type="obj", resolver=resolver,
                             force="scene", process=False)
    if not isinstance(scene, trimesh.Scene):
        raise ModelLoadError(f"{path!r} did not load as a scene of parts")
    verts, faces, colors, offset = [], [], [], 0
    for node in scene.graph.nodes_geometry:
        transform, name = scene.graph[node]
        part = scene.geometry[name]
        if not isinstance(part, trimesh.Trimesh) or len(part.faces) == 0:
            continue
        verts.append(trimesh.transform_points(part.vertices, transform))
        faces.append(np.asarray(part.faces, dtype=np.int64) + offset)
        colors.append(_part_colors(part))
        offset += len(part.vertices)
    if not faces:
        raise ModelLoadError(f"{path!r} has no triangles")
    return np.concatenate(verts), np.concatenate(faces), np.concatenate(colors)


def _proportion_error(extents: np.ndarray, target: np.ndarray) -> float:
    """Spread of log(extent / target) over the axes: 0 when the proportions match."""
    return float(np.ptp(np.log(np.maximum(extents, 1e-9) / target)))


def _model_rotation(entry: CatalogEntry, v_obj: np.ndarray) -> np.ndarray:
    """The entry's 3 x 3 model rotation, or the identity where the OBJ is evidently stored
    already rotated (its own proportions match the catalog's and the rotated ones do not;
    two Scopia tables)."""
    if entry.model_rotation is None:
        return np.eye(3)
    rot = np.array(entry.model_rotation, dtype=np.float64).reshape(3, 3)
    target = np.array([entry.width, entry.height, entry.depth])  # OBJ axes x, y, z
    ext = np.ptp(v_obj, axis=0)
    if _proportion_error(ext, target) < 0.05 and _proportion_error(
            np.ptp(v_obj @ rot.T, axis=0), target) > 0.15:
        log.debug("%s: ignoring modelRotation, the OBJ already fits", entry.id)
        return np.eye(3)
    return rot


def _to_model_frame(entry: CatalogEntry, v_obj: np.ndarray) -> np.ndarray:
    """OBJ (Y up, any unit) -> model frame (Z up, m, front -Y, footprint centred, z >= 0),
    scaled to the catalog's width x depth x height."""
    rot = np.eye(4)
    rot[:3, :3] = _model_rotation(entry, v_obj)
    v = trimesh.transform_points(v_obj, up_axis_rotation("y") @ rot)
    lo, hi = v.min(axis=0), v.max(axis=0)
    ext = hi - lo
    if np.any(ext <= 1e-9) or not np.all(np.isfinite(ext)):
        raise ModelLoadError(f"degenerate geometry (extents {ext})")
    target = np.array([entry.width, entry.depth, entry.height])
    centre = np.array([(lo[0] + hi[0]) / 2, (lo[1] + hi[1]) / 2, lo[2]])
    return (v - centre) * (target / ext)


@functools.cache
def _decimator() -> Callable | None:
    """``fast_simplification.simplify`` when it is installed (an optional dependency)."""
    try:
        import fast_simplification  # type: ignore[import-not-found]
    except ImportError:
        return None
    return fast_simplification.simplify


@functools.cache
def _decimator_name() -> str:
    """Part of the cache key: meshes decimated or not are cached apart."""
    if _decimator() is None:
        return "none"
    try:
        from importlib.metadata import version
        return f"fast_simplification-{version('fast_simplification')}"
    except Exception:  # noqa: BLE001 - an installed module without metadata
        return "fast_simplification"


def _decimate(v: np.ndarray, f: np.ndarray, c: np.ndarray
              ) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Quadric decimation to about ``MAX_FACES`` triangles, colours from the nearest
    original vertex; unchanged when no decimator is installed."""
    simplify = _decimator()
    if simplify is None or len(f) <= MAX_FACES:
        return v, f, c
    from scipy.spatial import cKDTree

    # weld coincident vertices first: split seams would let parts crumble
    key = np.round(v / (np.ptp(v, axis=0).max() * 1e-6)).astype(np.int64)
    _, first, inverse = np.unique(key, axis=0, return_index=True, return_inverse=True)
    welded = inverse.reshape(-1)[f]
    welded = welded[(welded[:, 0] != welded[:, 1]) & (welded[:, 1] != welded[:, 2])
                    & (welded[:, 0] != welded[:, 2])]
    if len(welded) <= MAX_FACES:
        return v, f, c
    v2, f2 = simplify(v[first].astype(np.float32), welded.astype(np.int32),
                      target_reduction=1.0 - MAX_FACES / len(welded))
    if len(f2) == 0:
        return v, f, c
    nearest = cKDTree(v).query(v2)[1]
    return np.asarray(v2, dtype=np.float64), np.asarray(f2, dtype=np.int64), c[nearest]


def _clean(v: np.ndarray, f: np.ndarray, c: np.ndarray
           ) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Drop zero-area triangles and the vertices no triangle uses (they would count in
    the bounding box)."""
    size = float(np.ptp(v, axis=0).max()) if len(v) else 0.0
    area2 = np.linalg.norm(np.cross(v[f[:, 1]] - v[f[:, 0]], v[f[:, 2]] - v[f[:, 0]]), axis=1)
    f = f[area2 > 1e-12 * max(size, 1e-9) ** 2]
    if len(f) == 0:
        raise ModelLoadError("all triangles are degenerate")
    used, inverse = np.unique(f, return_inverse=True)
    return v[used], inverse.reshape(-1, 3), c[used]


def _finish(v: np.ndarray, f: np.ndarray, c: np.ndarray
            ) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Unmerge vertices (flat shading) for at most ``FLAT_SHADING_MAX_FACES`` triangles;
    cast to float32 / int32 / uint8."""
    if len(f) <= FLAT_SHADING_MAX_FACES:
        v, c = v[f].reshape(-1, 3), c[f].reshape(-1, 4)
        f = np.arange(len(v)).reshape(-1, 3)
    return (np.ascontiguousarray(v, np.float32), np.ascontiguousarray(f, np.int32),
            np.ascontiguousarray(c, np.uint8))


def process_model(entry: CatalogEntry, zf: zipfile.ZipFile | None = None
                  ) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """The model-frame mesh of an entry: vertices (N, 3) float32 m, faces (M, 3) int32,
    vertex colours (N, 4) uint8 RGBA. Raises :class:`ModelLoadError` (or what the OBJ
    parser raises) when the model is broken."""
    if zf is None:
        with zipfile.ZipFile(entry.zip_path) as own:
            return process_model(entry, own)
    v_obj, f, c = _clean(*_read_obj(zf, entry.model_path_in_zip))
    v_obj, f, c = _decimate(v_obj, f, c)  # before scaling, so the extents stay exact
    return _finish(_to_model_frame(entry, v_obj), f, c)


def _model(entry: CatalogEntry, v: np.ndarray, f: np.ndarray, c: np.ndarray
           ) -> FurnitureModel:
    mesh = trimesh.Trimesh(vertices=v, faces=f, vertex_colors=c, process=False,
                           validate=False)
    return FurnitureModel(category=entry.category, mesh=mesh, blocks_view=entry.blocks_view,
                          placement=entry.placement, source=entry.id,
                          license=entry.license_record)


# --- the on-disk cache ----------------------------------------------------------------

def default_cache_dir() -> Path:
    """``$INDOPOINTNAV_CACHE/sweethome3d`` if the variable is set, else
    ``~/.cache/indopointnav/sweethome3d``."""
    root = os.environ.get(CACHE_ENV_VAR)
    base = Path(root).expanduser() if root else Path.home() / ".cache" / "indopointnav"
    return base / "sweethome3d"


def _cache_key(entry: CatalogEntry) -> str:
    st = entry.zip_path.stat()
    return "|".join(map(str, (
        entry.id, entry.model_path_in_zip, st.st_size, st.st_mtime_ns, PROCESSING_VERSION,
        _decimator_name(), entry.width, entry.depth, entry.height, entry.model_rotation)))


def _cache_path(cache_dir: Path, entry: CatalogEntry, key: str) -> Path:
    slug = re.sub(r"[^A-Za-z0-9_.-]+", "_", entry.id)[:80]
    return cache_dir / f"{slug}-{hashlib.sha1(key.encode()).hexdigest()[:16]}.npz"


def _read_cache(path: Path, key: str) -> tuple[np.ndarray, np.ndarray, np.ndarray] | None:
    """The cached arrays, or ``None`` when the file is absent, stale or corrupt."""
    if not path.exists():
        return None
    try:
        # our own handle: np.load leaks the one it opens when the zip is corrupt
        with open(path, "rb") as fh, np.load(fh, allow_pickle=False) as z:
            if int(z["version"]) != PROCESSING_VERSION or str(z["key"]) != key:
                raise ValueError("stale key")
            v, f, c = z["vertices"], z["faces"], z["colors"]
        ok = (v.dtype == np.float32 and v.ndim == 2 and v.shape[1] == 3
              and f.dtype == np.int32 and f.ndim == 2 and f.shape[1] == 3 and len(f) > 0
              and c.dtype == np.uint8 and c.shape == (len(v), 4)
              and 0 <= f.min() and f.max() < len(v) and np.isfinite(v).all())
        if not ok:
            raise ValueError("bad arrays")
        return v, f, c
    except Exception as e:  # noqa: BLE001 - any unreadable file is rebuilt
        log.warning("rebuilding corrupt or stale cache file %s (%s)", path, e)
        path.unlink(missing_ok=True)
        return None


def _write_cache(path: Path, key: str, v: np.ndarray, f: np.ndarray, c: np.ndarray
                 ) -> None:
    """Write atomically: a temporary file in the same folder, then ``os.replace``."""
    path.parent.mkdir(parents=True, exist_ok=True)
    fd, tmp = tempfile.mkstemp(dir=path.parent, prefix=path.stem, suffix=".tmp")
    try:
        with os.fdopen(fd, "wb") as fh:
            np.savez(fh, vertices=v, faces=f, colors=c, key=np.array(key),
                     version=np.array(PROCESSING_VERSION))
        os.replace(tmp, path)
    except BaseException:
        Path(tmp).unlink(missing_ok=True)
        raise


def _build_into_cache(entry: CatalogEntry, cache_dir: Path) -> str | None:
    """Process one entry into the cache (for worker processes); the failure reason or
    ``None``."""
    try:
        key = _cache_key(entry)
        path = _cache_path(cache_dir, entry, key)
        if _read_cache(path, key) is None:
            _write_cache(path, key, *process_model(entry))
        return None
    except Exception as e:  # noqa: BLE001 - reported, not raised
        return f"{type(e).__name__}: {e}"


# --- the catalog ------------------------------------------------------------------------

class SweetHomeCatalog:
    """The usable furniture of the installed Sweet Home 3D libraries.

    Attributes:
        entries: usable entries (those whose model failed to load are removed).
        libraries: library stems read, e.g. ``["BlendSwap-CC-0", ...]``.
        excluded: ``(id, reason)`` of catalog entries left out by the category mapping.
        failures: ``(id, reason)`` of models that failed to load.
        catalog_dir, cache_dir: where the ``.sh3f`` files and the ``.npz`` cache live.

    Loaded models are cached on disk, one ``.npz`` per model (``vertices`` float32,
    ``faces`` int32, ``colors`` uint8, ``key`` and ``version``), keyed by the entry id,
    the zip's size and mtime and ``PROCESSING_VERSION``, and in memory (an LRU of
    ``memory_cache_size`` models). The in-memory models are shared: treat them as
    read-only (``FurnitureModel.placed`` copies).
    """

    def __init__(self, entries: list[CatalogEntry], libraries: list[str],
                 excluded: list[tuple[str, str]], catalog_dir: Path, cache_dir: Path,
                 memory_cache_size: int = 128):
        self.entries = entries
        self.libraries = libraries
        self.excluded = excluded
        self.failures: list[tuple[str, str]] = []
        self.catalog_dir = catalog_dir
        self.cache_dir = cache_dir
        self.memory_cache_size = memory_cache_size
        self._memory: collections.OrderedDict[str, FurnitureModel] = collections.OrderedDict()
        self._zips: dict[Path, zipfile.ZipFile] = {}

    @staticmethod
    def _library_files(path: Path) -> list[Path]:
        return sorted(p for p in path.glob("*.sh3f")
                      if p.stem.lower() not in {x.lower() for x in EXCLUDED_LIBRARIES})

    @staticmethod
    def available(path: str | Path | None = None) -> bool:
        """Whether a catalog folder with at least one ``.sh3f`` library exists."""
        p = Path(path) if path is not None else DEFAULT_CATALOG_DIR
        return p.is_dir() and any(p.glob("*.sh3f"))

    @classmethod
    def open(cls, path: str | Path | None = None, *,
             libraries: Sequence[str] | None = None,
             cache_dir: str | Path | None = None) -> SweetHomeCatalog:
        """Read the libraries' properties (no model is loaded yet).

        Args:
            path: the folder of ``.sh3f`` files; ``None`` for ``DEFAULT_CATALOG_DIR``.
            libraries: library stems to read (case-insensitive), ``None`` for all but the
                excluded ``Reallusion`` (people).
            cache_dir: ``None`` for :func:`default_cache_dir`.
        """
        root = Path(path) if path is not None else DEFAULT_CATALOG_DIR
        if not root.is_dir():
            raise FileNotFoundError(
                f"Sweet Home 3D furniture catalog not found at {root}: install it with "
                "'apt-get install -y sweethome3d-furniture' or pass catalog_path=...")
        files = cls._library_files(root)
        if not files:
            raise FileNotFoundError(f"no .sh3f furniture library in {root}: install "
                                    "'sweethome3d-furniture' or pass catalog_path=...")
        if libraries is not None:
            wanted = {x.lower() for x in libraries}
            unknown = wanted - {p.stem.lower() for p in files}
            if unknown:
                raise ValueError(f"unknown Sweet Home 3D libraries {sorted(unknown)}; "
                                 f"choose from {[p.stem for p in files]}")
            files = [p for p in files if p.stem.lower() in wanted]
        entries, excluded = [], []
        for f in files:
            e, x = _read_library(f)
            entries += e
            excluded += x
        cache = Path(cache_dir).expanduser() if cache_dir is not None else default_cache_dir()
        return cls(entries, [f.stem for f in files], excluded, root, cache)

    def entries_for(self, category: str, libraries: Sequence[str] | None = None
                    ) -> list[CatalogEntry]:
        """Usable entries of one of our categories, optionally from some libraries only."""
        libs = None if libraries is None else {x.lower() for x in libraries}
        return [e for e in self.entries if e.category == category
                and (libs is None or e.library.lower() in libs)]

    def get(self, entry_id: str) -> CatalogEntry:
        for e in self.entries:
            if e.id == entry_id:
                return e
        raise KeyError(f"no usable catalog entry {entry_id!r}")

    def load(self, entry: CatalogEntry) -> FurnitureModel:
        """The model of an entry in the model frame (see the module docstring), from the
        memory cache, the disk cache, or the zip.

        Raises:
            ModelLoadError: the model is broken; it is then recorded in ``failures``,
                removed from ``entries`` and a warning names it.
        """
        hit = self._memory.get(entry.id)
        if hit is not None:
            self._memory.move_to_end(entry.id)
            return hit
        try:
            key = _cache_key(entry)
            path = _cache_path(self.cache_dir, entry, key)
            arrays = _read_cache(path, key)
            if arrays is None:
                arrays = process_model(entry, self._zip(entry.zip_path))
                self._store(path, key, arrays)
        except Exception as e:  # noqa: BLE001 - recorded and re-raised as one type
            reason = f"{type(e).__name__}: {e}"
            self._record_failure(entry, reason)
            raise ModelLoadError(f"Sweet Home 3D model {entry.id!r} failed to load: "
                                 f"{reason}") from e
        model = _model(entry, *arrays)
        self._memory[entry.id] = model
        while len(self._memory) > self.memory_cache_size:
            self._memory.popitem(last=False)
        return model

    def try_load(self, entry: CatalogEntry) -> FurnitureModel | None:
        """Like :meth:`load`, but ``None`` for a broken model (still recorded)."""
        try:
            return self.load(entry)
        except ModelLoadError:
            return None

    def _store(self, path: Path, key: str, arrays: tuple[np.ndarray, ...]) -> None:
        try:
            _write_cache(path, key, *arrays)
        except OSError as e:  # a read-only cache must not stop loading
            log.warning("could not write the cache file %s: %s", path, e)

    def _record_failure(self, entry: CatalogEntry, reason: str) -> None:
        if all(fid != entry.id for fid, _ in self.failures):
            self.failures.append((entry.id, reason))
            warnings.warn(f"Sweet Home 3D model {entry.id!r} ({entry.zip_path.name}:"
                          f"{entry.model_path_in_zip}) failed to load and is excluded: "
                          f"{reason}", RuntimeWarning, stacklevel=3)
        self.entries = [e for e in self.entries if e.id != entry.id]

    def _zip(self, path: Path) -> zipfile.ZipFile:
        zf = self._zips.get(path)
        if zf is None:
            zf = self._zips[path] = zipfile.ZipFile(path)
        return zf

    def close(self) -> None:
        """Close the open zip files (idempotent; they reopen on demand)."""
        for zf in self._zips.values():
            zf.close()
        self._zips.clear()

    def __getstate__(self) -> dict:
        state = self.__dict__.copy()  # without open zips and cached meshes
        state["_zips"] = {}
        state["_memory"] = collections.OrderedDict()
        return state

    def __len__(self) -> int:
        return len(self.entries)


def prebuild_cache(catalog: SweetHomeCatalog, workers: int = 1, progress: bool = True
                   ) -> list[tuple[str, str]]:
    """Process every entry of ``catalog`` into its disk cache, with a progress bar.

    ``workers > 1`` uses that many processes. Failures are recorded in
    ``catalog.failures`` (with a warning each) and returned.
    """
    from tqdm import tqdm

    entries = list(catalog.entries)
    bar = tqdm(total=len(entries), desc="Sweet Home 3D models", unit="model",
               disable=not progress)
    before = len(catalog.failures)
    if workers <= 1:
        for e in entries:
            reason = _build_into_cache(e, catalog.cache_dir)
            if reason is not None:
                catalog._record_failure(e, reason)
            bar.update()
    else:
        from concurrent.futures import ProcessPoolExecutor

        with ProcessPoolExecutor(max_workers=workers) as pool:
            reasons = pool.map(_build_into_cache, entries,
                               [catalog.cache_dir] * len(entries), chunksize=4)
            for e, reason in zip(entries, reasons, strict=True):
                if reason is not None:
                    catalog._record_failure(e, reason)
                bar.update()
    bar.close()
    return catalog.failures[before:]


# --- command line -----------------------------------------------------------------------

def _print_counts(catalog: SweetHomeCatalog, show_excluded: bool) -> None:
    libs = catalog.libraries
    counts = collections.Counter((e.category, e.library) for e in catalog.entries)
    cats = sorted({e.category for e in catalog.entries})
    width = max(len(x) for x in libs)
    print(f"{'category':16s}" + "".join(f"{x:>{width + 1}s}" for x in libs) + "   total")
    for c in cats:
        row = [counts[(c, x)] for x in libs]
        print(f"{c:16s}" + "".join(f"{n:>{width + 1}d}" for n in row) + f"{sum(row):8d}")
    totals = [sum(counts[(c, x)] for c in cats) for x in libs]
    print(f"{'total':16s}" + "".join(f"{n:>{width + 1}d}" for n in totals)
          + f"{sum(totals):8d}")
    reasons = collections.Counter(r for _, r in catalog.excluded)
    print(f"\nexcluded {len(catalog.excluded)} entries (and the libraries "
          f"{list(EXCLUDED_LIBRARIES)}):")
    for r, n in reasons.most_common():
        print(f"  {n:4d}  {r}")
    if show_excluded:
        for eid, r in catalog.excluded:
            print(f"    {eid}: {r}")


def main(argv: Sequence[str] | None = None) -> int:
    ap = argparse.ArgumentParser(prog="python -m pointnav_env.scenes.sweethome",
                                 description=__doc__.splitlines()[0])
    ap.add_argument("--list", action="store_true", help="counts per category and library")
    ap.add_argument("--prebuild", action="store_true", help="load every model into the cache")
    ap.add_argument("--catalog-path", type=Path, default=None)
    ap.add_argument("--cache-dir", type=Path, default=None)
    ap.add_argument("--libraries", nargs="*", default=None)
    ap.add_argument("--workers", type=int, default=1)
    ap.add_argument("--show-excluded", action="store_true")
    args = ap.parse_args(argv)
    catalog = SweetHomeCatalog.open(args.catalog_path, libraries=args.libraries,
                                    cache_dir=args.cache_dir)
    if args.list or not args.prebuild:
        _print_counts(catalog, args.show_excluded)
    if args.prebuild:
        t0 = time.perf_counter()
        failures = prebuild_cache(catalog, workers=args.workers)
        print(f"\nprebuilt {len(catalog.entries)} models into {catalog.cache_dir} in "
              f"{time.perf_counter() - t0:.1f} s; {len(failures)} failed")
        for eid, reason in failures:
            print(f"  {eid}: {reason}")
        return 1 if failures else 0
    return 0


if __name__ == "__main__":
    sys.exit(main())
