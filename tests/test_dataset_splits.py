"""Dataset splits: disjoint houses, the sizes they promise, held-out furniture and materials."""

from __future__ import annotations

import itertools

import numpy as np
import pytest

from indolayout.data.splits import DATASET_SPLITS, HELD_OUT_LIBRARY, DatasetSplit, get_split
from pointnav_env.scene_sets import SPLIT_SEED_OFFSETS
from pointnav_env.scenes import materials as mats
from pointnav_env.scenes.floorplan import generate_floor_plan
from pointnav_env.scenes.house import HouseParams, generate_house


def test_splits_share_no_house_with_each_other_or_the_env():
    seeds = {k: set(s.house_seeds(5000)) for k, s in DATASET_SPLITS.items()}
    for a, b in itertools.combinations(seeds, 2):
        assert not seeds[a] & seeds[b], (a, b)
    env_seeds = {off + i for off in SPLIT_SEED_OFFSETS.values() for i in range(5000)}
    assert not set().union(*seeds.values()) & env_seeds


def test_split_sizes_follow_their_roles():
    def areas(key):
        s = get_split(key)
        return [generate_floor_plan(np.random.default_rng(seed), s.params.plan).area
                for seed in s.house_seeds(25)]

    small, main, large = np.median(areas("small/train")), np.median(areas("main/train")), \
        np.median(areas("large/val"))
    assert small < 0.7 * main and large > 1.5 * main


def test_shifted_split_holds_out_a_library_and_materials():
    for key, s in DATASET_SPLITS.items():
        libs = s.params.furnish.catalog_libraries
        if key in ("shifted/val", "heldout_v2/val"):
            assert libs == (HELD_OUT_LIBRARY,) and s.params.material_variant == "shifted"
            assert s.held_out and s.subset == "val"
        else:
            assert HELD_OUT_LIBRARY not in libs and s.params.material_variant == "standard"
            assert not s.held_out
    assert not set(mats.SHIFTED_WALL_PAINTS) & set(mats.WALL_PAINTS)
    shifted = generate_house(
        get_split("shifted/val").house_seeds(1)[0], get_split("shifted/val").params
    )
    kinds = {o.texture.name.split(":")[1] for o in shifted.by_category("floor")}
    assert kinds <= {"diagonal_wood", "checker", "terrazzo"}
    standard = generate_house(1, HouseParams())
    assert {o.texture.name.split(":")[1] for o in standard.by_category("floor")} <= set(
        mats.FLOOR_KINDS
    )


def test_v2_splits_build_v2_houses_under_v2_ids(tmp_path):
    worlds = {k: s.world for k, s in DATASET_SPLITS.items()}
    assert {k for k, w in worlds.items() if w != "v1"} == {
        "main_v2/train",
        "main_v2/val",
        "nav_v2/train",
        "nav_v2/val",
        "heldout_v2/val",
        "main_v2/select",
    }
    assert worlds["heldout_v2/val"] == "v2_heldout"
    s = get_split("main_v2/train")
    v2 = generate_house(s.house_seeds(1)[0], s.params, world="v2")
    assert v2.by_category("door") and v2.metadata.params["world"] == "v2"
    with pytest.raises(ValueError, match="world"):
        DatasetSplit("x", "train", 30_000_000, s.params, world="v3")


def test_unknown_split_and_variant():
    with pytest.raises(ValueError, match="main/train"):
        get_split("gibson/train")
    with pytest.raises(ValueError, match="material_variant"):
        HouseParams(material_variant="neon")
