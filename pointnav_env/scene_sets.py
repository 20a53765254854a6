"""Scene sets by split, scene ids, and the per-scene bundle the env needs.

Scene ids:
    ``"house/<seed>"``  a procedural house (default :class:`HouseParams`); the splits own
                        disjoint seed ranges, so no house is in two splits;
    any other string    a path to a scene file (.glb, .obj, ...).

A :class:`SceneBundle` holds what the env computes once per scene: the geometry, the
navigability map (5 cm), and the fine top-down layers (2.5 cm) that the ground-truth local
maps are cut from.
"""

from __future__ import annotations

from collections import OrderedDict
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from pointnav_env.conventions import (AGENT_HEIGHT, AGENT_RADIUS, GLOBAL_MAP_RESOLUTION,
                                      LOCAL_MAP_RESOLUTION, GridSpec)
from pointnav_env.navmap import NavMap
from pointnav_env.scenes.scene import Scene
from pointnav_env.topdown import TopDownMaps, compute_topdown

SPLITS: tuple[str, ...] = ("train", "val", "test")
SPLIT_SEED_OFFSETS: dict[str, int] = {"train": 0, "val": 1_000_000, "test": 2_000_000}
DEFAULT_NUM_SCENES: dict[str, int] = {"train": 200, "val": 20, "test": 20}
HOUSE_PREFIX = "house/"


def split_scene_ids(split: str, num_scenes: int | None = None) -> list[str]:
    """The scene ids of a split: ``num_scenes`` procedural houses (default per split)."""
    if split not in SPLITS:
        raise ValueError(f"unknown split {split!r}; valid splits: {', '.join(SPLITS)}")
    n = DEFAULT_NUM_SCENES[split] if num_scenes is None else int(num_scenes)
    if not 1 <= n < 1_000_000:
        raise ValueError(f"num_scenes must be in [1, 999999], got {n}")
    return [f"{HOUSE_PREFIX}{SPLIT_SEED_OFFSETS[split] + i}" for i in range(n)]


def split_of(scene_id: str) -> str | None:
    """The split a procedural house belongs to, ``None`` for scene files."""
    if not scene_id.startswith(HOUSE_PREFIX):
        return None
    seed = int(scene_id[len(HOUSE_PREFIX):])
    return max((s for s in SPLITS if seed >= SPLIT_SEED_OFFSETS[s]),
               key=lambda s: SPLIT_SEED_OFFSETS[s])


def load_scene(scene_id: str, catalog="auto", up: str = "auto") -> Scene:
    """Build or load the scene named by ``scene_id`` (see the module docstring).

    ``catalog``: a SweetHomeCatalog, ``"auto"`` (the installed one, if any), ``"none"``, or
    a catalog path; used for procedural houses only."""
    from pointnav_env.scenes.catalog_choice import open_catalog_or_none  # noqa: PLC0415
    from pointnav_env.scenes.files import load_scene_file  # noqa: PLC0415
    from pointnav_env.scenes.house import generate_house  # noqa: PLC0415

    if scene_id.startswith(HOUSE_PREFIX):
        try:
            seed = int(scene_id[len(HOUSE_PREFIX):])
        except ValueError:
            raise ValueError(f"bad procedural scene id {scene_id!r}; expected 'house/<seed>'"
                             ) from None
        cat = catalog if not isinstance(catalog, (str, Path)) and catalog is not None \
            else open_catalog_or_none(catalog)
        return generate_house(seed, catalog=cat)
    return load_scene_file(scene_id, up=up)


@dataclass
class SceneBundle:
    """A scene and the maps computed once for it."""

    scene_id: str
    scene: Scene
    navmap: NavMap
    fine: TopDownMaps  # 2.5 cm layers for local maps
    fine_classes: np.ndarray  # (rows, cols) uint8 layout classes of ``fine``


def build_bundle(scene_id: str, catalog="auto", agent_radius: float = AGENT_RADIUS,
                 up: str = "auto", agent_height: float = AGENT_HEIGHT) -> SceneBundle:
    """Load a scene and compute its navigability (5 cm) and fine layout (2.5 cm) maps."""
    return bundle_from_scene(scene_id, load_scene(scene_id, catalog=catalog, up=up),
                             agent_radius, agent_height)


def bundle_from_scene(scene_id: str, scene: Scene, agent_radius: float = AGENT_RADIUS,
                      agent_height: float = AGENT_HEIGHT) -> SceneBundle:
    """The maps of an already built ``scene`` (e.g. a house with its own HouseParams)."""
    mesh = scene.combined_mesh()
    navmap = NavMap.from_mesh(mesh, resolution=GLOBAL_MAP_RESOLUTION, agent_radius=agent_radius,
                              floor_z=scene.floor_z, agent_height=agent_height)
    b = mesh.bounds
    grid = GridSpec.covering(b[0, :2], b[1, :2], LOCAL_MAP_RESOLUTION, margin=3.5)
    fine = compute_topdown(mesh, grid, scene.floor_z)
    return SceneBundle(scene_id, scene, navmap, fine, fine.layout_classes())


class BundleCache:
    """A small LRU of scene bundles (scenes are expensive to build: ~1 s)."""

    def __init__(self, capacity: int = 4, catalog="auto", agent_radius: float = AGENT_RADIUS,
                 agent_height: float = AGENT_HEIGHT):
        self.capacity, self.catalog = capacity, catalog
        self.agent_radius, self.agent_height = agent_radius, agent_height
        self._items: OrderedDict[str, SceneBundle] = OrderedDict()

    def get(self, scene_id: str) -> SceneBundle:
        if scene_id in self._items:
            self._items.move_to_end(scene_id)
            return self._items[scene_id]
        bundle = build_bundle(scene_id, self.catalog, self.agent_radius,
                              agent_height=self.agent_height)
        self._items[scene_id] = bundle
        while len(self._items) > self.capacity:
            self._items.popitem(last=False)
        return bundle

    def put(self, bundle: SceneBundle) -> None:
        """Add a bundle built elsewhere (it counts toward the capacity like any other)."""
        self._items[bundle.scene_id] = bundle
        self._items.move_to_end(bundle.scene_id)
        while len(self._items) > self.capacity:
            self._items.popitem(last=False)

    def clear(self) -> None:
        self._items.clear()
