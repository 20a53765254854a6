"""Scene sets by split, scene ids, and the per-scene bundle the env needs.

Scene ids:
    ``"house/<seed>"``  a procedural house (default :class:`HouseParams`); the splits own
                        disjoint seed ranges, so no house is in two splits;
    ``"house_v2/<seed>"`` a world-v2 house (:mod:`pointnav_env.scenes.house_v2`), same splits;
    any other string    a path to a scene file (.glb, .obj, ...).

A :class:`SceneBundle` holds what the env computes once per scene: the geometry, the
navigability map (5 cm), and the fine top-down layers (2.5 cm) that the ground-truth local
maps are cut from.
"""

from __future__ import annotations

import dataclasses
import functools
from collections import OrderedDict
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from pointnav_env.conventions import (
    AGENT_HEIGHT,
    AGENT_RADIUS,
    GLOBAL_MAP_RESOLUTION,
    LOCAL_MAP_RESOLUTION,
    GridSpec,
)
from pointnav_env.local_maps import pack_label_layers
from pointnav_env.navmap import NavMap
from pointnav_env.scenes.scene import Scene
from pointnav_env.topdown import TopDownMaps, compute_topdown

SPLITS: tuple[str, ...] = ("train", "val", "test")
SPLIT_SEED_OFFSETS: dict[str, int] = {"train": 0, "val": 1_000_000, "test": 2_000_000}
DEFAULT_NUM_SCENES: dict[str, int] = {"train": 200, "val": 20, "test": 20}
HOUSE_PREFIX = "house/"
HOUSE_PREFIXES: dict[str, str] = {"v1": HOUSE_PREFIX, "v2": "house_v2/",
                                  "v2_heldout": "house_v2_heldout/"}
"""Scene-id prefix of each house generator version (:data:`~pointnav_env.scenes.house.WORLDS`)."""


def house_id(seed: int, world: str = "v1") -> str:
    """The scene id of procedural house ``seed`` of ``world``: ``house/3``, ``house_v2/3``."""
    if world not in HOUSE_PREFIXES:
        raise ValueError(f"unknown world {world!r}; valid: {', '.join(HOUSE_PREFIXES)}")
    return f"{HOUSE_PREFIXES[world]}{int(seed)}"


def parse_house_id(scene_id: str) -> tuple[str, int] | None:
    """``(world, seed)`` of a procedural house id, ``None`` for anything else (scene files).

    Raises:
        ValueError: the id has a house prefix but no integer seed."""
    for world, prefix in HOUSE_PREFIXES.items():
        if scene_id.startswith(prefix):
            try:
                return world, int(scene_id[len(prefix):])
            except ValueError:
                raise ValueError(f"bad procedural scene id {scene_id!r}; expected "
                                 f"'{prefix}<seed>'") from None
    return None


def is_house_id(scene_id: str) -> bool:
    """Whether ``scene_id`` names a procedural house (of any world)."""
    return any(scene_id.startswith(p) for p in HOUSE_PREFIXES.values())


def split_scene_ids(split: str, num_scenes: int | None = None, world: str = "v1") -> list[str]:
    """The scene ids of a split: ``num_scenes`` procedural houses of ``world`` (default
    number per split). v1 and v2 splits use the same seeds; they are different houses."""
    if split not in SPLITS:
        raise ValueError(f"unknown split {split!r}; valid splits: {', '.join(SPLITS)}")
    n = DEFAULT_NUM_SCENES[split] if num_scenes is None else int(num_scenes)
    if not 1 <= n < 1_000_000:
        raise ValueError(f"num_scenes must be in [1, 999999], got {n}")
    return [house_id(SPLIT_SEED_OFFSETS[split] + i, world) for i in range(n)]


@dataclass(frozen=True)
class SceneFileOptions:
    """How scene files (not procedural houses) are read; see
    :func:`~pointnav_env.scenes.files.load_scene_file`."""

    up: str = "auto"
    keep_frame: bool = False
    repair: bool = False
    max_triangles: int | None = None  # draw larger files decimated to about this many


HABITAT_FILES = SceneFileOptions(up="y", keep_frame=True, repair=True)
"""Habitat datasets: Y-up scans in the frame their episode files use, repaired."""


def load_scene(scene_id: str, catalog="auto", up: str = "auto",
               files: SceneFileOptions | None = None) -> Scene:
    """Build or load the scene named by ``scene_id`` (see the module docstring).

    ``catalog``: a SweetHomeCatalog, ``"auto"`` (the installed one, if any), ``"none"``, or
    a catalog path; used for procedural houses only. ``files`` says how a scene file is
    read (default: ``up``, the floor shifted to z = 0, no repair)."""
    from pointnav_env.scenes.catalog_choice import open_catalog_or_none
    from pointnav_env.scenes.files import load_scene_file
    from pointnav_env.scenes.house import generate_house

    house = parse_house_id(scene_id)
    if house is not None:
        cat = catalog if not isinstance(catalog, (str, Path)) and catalog is not None \
            else open_catalog_or_none(catalog)
        return generate_house(house[1], catalog=cat, world=house[0])
    opts = files or SceneFileOptions(up=up)
    return load_scene_file(scene_id, up=opts.up, keep_frame=opts.keep_frame,
                           repair=opts.repair, max_triangles=opts.max_triangles)


@dataclass
class SceneBundle:
    """A scene and the maps computed once for it (for one storey: ``storey`` indexes
    ``scene.storey_heights``; the maps hold that storey alone)."""

    scene_id: str
    scene: Scene
    navmap: NavMap
    fine: TopDownMaps  # 2.5 cm layers for local maps
    fine_classes: np.ndarray  # (rows, cols) uint8 layout classes of ``fine``
    storey: int = 0

    @property
    def floor_z(self) -> float:
        """Height (m) of this bundle's storey floor."""
        return self.navmap.topdown.floor_z

    @functools.cached_property
    def fine_label_layers(self) -> np.ndarray:
        """(rows, cols) uint8: ``fine_classes`` in bits 0-1 and ``fine.view_blocking`` in
        bit 2, so that one crop serves the amodal label's two layers
        (:func:`pointnav_env.local_maps.amodal_local_map_packed`)."""
        return pack_label_layers(self.fine_classes, self.fine.view_blocking)


def build_bundle(scene_id: str, catalog="auto", agent_radius: float = AGENT_RADIUS,
                 up: str = "auto", agent_height: float = AGENT_HEIGHT) -> SceneBundle:
    """Load a scene and compute its navigability (5 cm) and fine layout (2.5 cm) maps."""
    return bundle_from_scene(scene_id, load_scene(scene_id, catalog=catalog, up=up),
                             agent_radius, agent_height)


def _main_storey(scene: Scene) -> int:
    return scene.storey_heights.index(scene.floor_z) if scene.floor_z in scene.storey_heights \
        else 0


def bundle_from_scene(scene_id: str, scene: Scene, agent_radius: float = AGENT_RADIUS,
                      agent_height: float = AGENT_HEIGHT, storey: int | None = None,
                      cache_params: dict | None = None) -> SceneBundle:
    """The maps of an already built ``scene`` (e.g. a house with its own HouseParams) for
    one storey (default: the one at ``scene.floor_z``). ``cache_params``: how the scene
    file was read, to cache its maps on disk (:mod:`pointnav_env.map_cache`); ``None``
    builds them without the cache."""
    from pointnav_env.storeys import ceiling_of

    storeys = scene.storey_heights
    index = _main_storey(scene) if storey is None else storey
    floor_z, ceiling_z = storeys[index], ceiling_of(storeys, index)
    key = None
    if cache_params is not None:
        from pointnav_env import map_cache

        key = map_cache.cache_key(scene_id, {**cache_params, "floor_z": floor_z,
                                             "ceiling_z": ceiling_z, "radius": agent_radius,
                                             "height": agent_height})
        cached = map_cache.load_maps(key)
        if cached is not None:
            coarse, fine = cached
            return SceneBundle(scene_id, scene, NavMap(coarse, agent_radius), fine,
                               fine.layout_classes(), index)
    mesh = scene.combined_mesh()
    b = mesh.bounds
    grid = GridSpec.covering(b[0, :2], b[1, :2], GLOBAL_MAP_RESOLUTION, margin=0.5)
    navmap = NavMap(compute_topdown(mesh, grid, floor_z, body_height=agent_height,
                                    ceiling_z=ceiling_z), agent_radius)
    fine_grid = GridSpec.covering(b[0, :2], b[1, :2], LOCAL_MAP_RESOLUTION, margin=3.5)
    fine = compute_topdown(mesh, fine_grid, floor_z, ceiling_z=ceiling_z)
    if key is not None:
        map_cache.save_maps(key, navmap.topdown, fine)
    return SceneBundle(scene_id, scene, navmap, fine, fine.layout_classes(), index)


class BundleCache:
    """A small LRU of scene bundles (scenes are expensive to build: ~1 s), one per storey
    of a scene; the last scene loaded is kept so that its other storeys reuse it.
    ``files`` says how scene files are read."""

    def __init__(self, capacity: int = 4, catalog="auto", agent_radius: float = AGENT_RADIUS,
                 agent_height: float = AGENT_HEIGHT, files: SceneFileOptions | None = None):
        self.capacity, self.catalog = capacity, catalog
        self.agent_radius, self.agent_height = agent_radius, agent_height
        self.files = files or SceneFileOptions()
        self._items: OrderedDict[tuple[str, int], SceneBundle] = OrderedDict()
        self._last_scene: tuple[str, Scene] | None = None
        self.evictions = 0  # bundles dropped to make room, since construction

    def scene(self, scene_id: str) -> Scene:
        """The scene itself (loaded once while it is the latest one asked for, or taken
        from a cached bundle)."""
        for (sid, _), bundle in self._items.items():
            if sid == scene_id:
                return bundle.scene
        if self._last_scene is None or self._last_scene[0] != scene_id:
            self._last_scene = (scene_id, load_scene(scene_id, self.catalog, files=self.files))
        return self._last_scene[1]

    def get(self, scene_id: str, z: float | None = None) -> SceneBundle:
        """The bundle of the storey of ``scene_id`` that an agent at height ``z`` (m)
        stands on (default: the main floor). Raises
        :class:`~pointnav_env.storeys.StoreyError` when no storey's floor is at ``z``."""
        from pointnav_env.storeys import storey_index

        for key, bundle in self._items.items():
            if key[0] == scene_id and (
                    (z is None and bundle.floor_z == bundle.scene.floor_z) or
                    (z is not None and storey_index(bundle.scene.storey_heights, z) == key[1])):
                self._items.move_to_end(key)
                return bundle
        scene = self.scene(scene_id)
        storey = None if z is None else storey_index(scene.storey_heights, z)
        is_file = not is_house_id(scene_id)
        # maps come from the full mesh: decimation for drawing does not change them
        params = ({k: v for k, v in dataclasses.asdict(self.files).items()
                   if k != "max_triangles"} if is_file else None)
        bundle = bundle_from_scene(scene_id, scene, self.agent_radius, self.agent_height,
                                   storey, cache_params=params)
        self.put(bundle)
        return bundle

    def put(self, bundle: SceneBundle) -> None:
        """Add a bundle built elsewhere (it counts toward the capacity like any other)."""
        key = (bundle.scene_id, bundle.storey)
        self._items[key] = bundle
        self._items.move_to_end(key)
        while len(self._items) > self.capacity:
            self._items.popitem(last=False)
            self.evictions += 1

    def clear(self) -> None:
        self._items.clear()
        self._last_scene = None
