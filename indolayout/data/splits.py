"""Dataset splits by house, mirroring the thesis' scene sources (thesis ch. 5).

============  ============  ==============================================================
split         subsets       role
============  ============  ==============================================================
``main``      train, val    the reference distribution (Gibson 4+'s role)
``small``     train, val    fewer, smaller houses (Gibson Tiny's role)
``large``     val           bigger houses with more rooms (Matterport3D's role)
``shifted``   val           furniture models and surface materials never used in training
                            (HM3D's role): the Sweet Home 3D library ``Scopia`` and the
                            ``shifted`` material palette are held out of every other split
``nav``       train, val    ``main``'s house distribution, but frames recorded along
                            PointNav-like walks (:mod:`indolayout.data.navwalk`: detours,
                            spins, walls right in front of the camera, collisions) and **not
                            filtered**: the views a navigating agent sees
``main_v2``   train, val    ``main``'s role on world-v2 houses (door leaves, clutter, open
                            plans, cut corners, photographed surfaces, lights by room)
``nav_v2``    train, val    ``nav``'s role on world-v2 houses
``heldout_v2`` val          world v2 in its held-out look (``v2_heldout``): furniture,
                            photographs, paints and light moods no training house uses
``*/select``  select        ``main`` and ``main_v2`` houses of the training distribution set
                            aside for choices (checkpoints, augmentation): train-side data,
                            so that ``val`` stays for reporting
============  ============  ==============================================================

Each split has a house generator version (``world``, one of
:data:`pointnav_env.scenes.house.WORLDS`) and a frame ``source``: ``"explore"`` (the thesis' coverage exploration plus its
sample filters) or ``"navigation"`` (the unfiltered navigation walk).

Every (split, subset) owns a disjoint range of house seeds, so no house is in two splits,
and none is in the env's train / val / test sets either.
"""

from __future__ import annotations

import dataclasses
from dataclasses import dataclass

from pointnav_env.scenes.catalog_choice import HELD_OUT_LIBRARY, TRAIN_LIBRARIES
from pointnav_env.scenes.floorplan import FloorPlanParams
from pointnav_env.scenes.house import WORLDS, HouseParams
from pointnav_env.scenes.house_v2 import V2_HELDOUT_HOUSE, V2_HOUSE
from pointnav_env.scenes.placement import FurnishParams

FRAME_SOURCES = ("explore", "navigation")


@dataclass(frozen=True)
class DatasetSplit:
    """One (split, subset): its house parameters and seed range."""

    name: str
    subset: str
    seed_offset: int
    params: HouseParams
    source: str = "explore"  # "explore" | "navigation" (see the module docstring)
    world: str = "v1"  # the house generator version (pointnav_env.scenes.house.WORLDS)

    def __post_init__(self) -> None:
        if self.source not in FRAME_SOURCES:
            raise ValueError(f"unknown frame source {self.source!r}; valid: "
                             f"{', '.join(FRAME_SOURCES)}")
        if self.world not in WORLDS:
            raise ValueError(f"unknown world {self.world!r}; valid: {', '.join(WORLDS)}")

    @property
    def held_out(self) -> bool:
        """Whether the split's furniture and surfaces are held out of every training split."""
        return self.params.material_variant == "shifted"

    @property
    def key(self) -> str:
        return f"{self.name}/{self.subset}"

    def house_seeds(self, n: int) -> list[int]:
        if not 0 < n < 1_000_000:
            raise ValueError(f"number of houses must be in [1, 999999], got {n}")
        return [self.seed_offset + i for i in range(n)]


def _params(plan: FloorPlanParams, libraries: tuple[str, ...], variant: str = "standard"
            ) -> HouseParams:
    furnish = dataclasses.replace(FurnishParams(), catalog_libraries=libraries)
    return HouseParams(plan=plan, furnish=furnish, material_variant=variant)


_MAIN = FloorPlanParams()
_SMALL = FloorPlanParams(area_range=(35.0, 90.0), area_median=60.0, area_sigma=0.3,
                         num_rooms_range=(2, 4), corridor_prob=0.2, cut_corner_prob=0.1)
_LARGE = FloorPlanParams(area_range=(180.0, 400.0), area_median=250.0, area_sigma=0.25,
                         num_rooms_range=(7, 14), rooms_per_m2=1.0 / 22.0)

DATASET_SPLITS: dict[str, DatasetSplit] = {
    s.key: s for s in (
        DatasetSplit("main", "train", 10_000_000, _params(_MAIN, TRAIN_LIBRARIES)),
        DatasetSplit("main", "val", 11_000_000, _params(_MAIN, TRAIN_LIBRARIES)),
        DatasetSplit("small", "train", 12_000_000, _params(_SMALL, TRAIN_LIBRARIES)),
        DatasetSplit("small", "val", 13_000_000, _params(_SMALL, TRAIN_LIBRARIES)),
        DatasetSplit("large", "val", 14_000_000, _params(_LARGE, TRAIN_LIBRARIES)),
        DatasetSplit("shifted", "val", 15_000_000,
                     _params(_MAIN, (HELD_OUT_LIBRARY,), variant="shifted")),
        DatasetSplit("nav", "train", 16_000_000, _params(_MAIN, TRAIN_LIBRARIES), "navigation"),
        DatasetSplit("nav", "val", 17_000_000, _params(_MAIN, TRAIN_LIBRARIES), "navigation"),
        DatasetSplit("main_v2", "train", 18_000_000, V2_HOUSE, world="v2"),
        DatasetSplit("main_v2", "val", 19_000_000, V2_HOUSE, world="v2"),
        DatasetSplit("nav_v2", "train", 20_000_000, V2_HOUSE, "navigation", "v2"),
        DatasetSplit("nav_v2", "val", 21_000_000, V2_HOUSE, "navigation", "v2"),
        DatasetSplit("heldout_v2", "val", 22_000_000, V2_HELDOUT_HOUSE, world="v2_heldout"),
        DatasetSplit("main_v2", "select", 23_000_000, V2_HOUSE, world="v2"),
        DatasetSplit("main", "select", 24_000_000, _params(_MAIN, TRAIN_LIBRARIES)),
    )
}


def get_split(key: str) -> DatasetSplit:
    """A split by ``"name/subset"``; an unknown key lists the valid ones."""
    if key not in DATASET_SPLITS:
        raise ValueError(f"unknown dataset split {key!r}; valid: {', '.join(DATASET_SPLITS)}")
    return DATASET_SPLITS[key]
