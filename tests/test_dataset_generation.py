"""Dataset generation: on-disk format, resume, config checks, split disjointness, filters,
coverage exploration. Uses the ``tiny`` preset at 64 x 64 without the furniture catalog."""

from __future__ import annotations

import dataclasses
import json
import shutil

import numpy as np
import pytest

from indolayout.data import format as fmt
from indolayout.data.explore import VALID_ACTIONS, CoverageExplorer, ExploreConfig, make_house_env
from indolayout.data.generate import (
    FILTER_RULES,
    ConfigMismatchError,
    FilterConfig,
    filter_reason,
    generate_dataset,
    get_preset,
    split_dir,
)
from indolayout.data.splits import DATASET_SPLITS, get_split
from pointnav_env.conventions import FREE, OCCUPIED, UNKNOWN

TINY = dataclasses.replace(get_preset("tiny"), catalog="none", frames_per_house=12,
                           houses_per_split={"main/train": 2, "small/val": 1})


def _checksums(out, key):
    folder = split_dir(out, key)
    return {p.name: fmt.read_house_json(p)["sha256"] for p in sorted(folder.glob("house_*"))}


@pytest.fixture(scope="module")
def dataset(tmp_path_factory):
    out = tmp_path_factory.mktemp("ds") / "indoscene"
    manifests = generate_dataset(TINY, out, progress=False)
    return out, manifests


# --- format -------------------------------------------------------------------------------
def test_encodings_round_trip_through_files(tmp_path):
    rng = np.random.default_rng(0)
    depth = rng.uniform(0.0, 70.0, (16, 24, 1)).astype(np.float32)
    depth[0, 0] = 0.0
    depth[0, 1] = np.inf
    sample = {"rgb": rng.integers(0, 256, (16, 24, 3), dtype=np.uint8),
              "depth": depth,
              "local_map": rng.integers(0, 3, (128, 128), dtype=np.uint8),
              "visible_map": rng.integers(0, 3, (128, 128), dtype=np.uint8)}
    sample["rgb"][0, 0] = (255, 0, 0)  # pure red, to catch a BGR swap
    fmt.write_frame(tmp_path, 7, sample)
    back = fmt.read_frame(tmp_path, 7)
    assert (tmp_path / "depth" / "000007.png").exists()
    np.testing.assert_array_equal(back["rgb"], sample["rgb"])
    np.testing.assert_array_equal(back["local_map"], sample["local_map"])
    np.testing.assert_array_equal(back["visible_map"], sample["visible_map"])
    assert back["depth"].shape == (16, 24, 1) and back["depth"].dtype == np.float32
    mm = fmt.encode_depth(depth)
    assert mm[0, 0] == 0 and mm[0, 1] == 0  # no hit
    assert mm.max() == fmt.DEPTH_MAX_MM  # clipped at 65.535 m
    np.testing.assert_array_equal(fmt.encode_depth(back["depth"]), mm)  # exact at mm
    ok = (depth[..., 0] > 0) & (depth[..., 0] < 65.0)
    assert np.abs(back["depth"][..., 0] - depth[..., 0])[ok].max() <= 0.0005 + 1e-6
    lab = np.array([[UNKNOWN, OCCUPIED, FREE]], np.uint8)
    np.testing.assert_array_equal(fmt.encode_label(lab), [[0, 127, 254]])
    with pytest.raises(ValueError):
        fmt.decode_label(np.array([[0, 100]], np.uint8))


def test_generated_dataset_layout(dataset):
    out, manifests = dataset
    man = json.loads((split_dir(out, "main/train") / "manifest.json").read_text())
    assert man["format"] == "indoscene-v1" and man["split"] == "main/train"
    assert man["config"]["num_houses"] == 2 and man["provenance"]["config"] == man["config"]
    assert man["totals"]["houses"] == 2 and man["totals"]["frames"] > 0
    for name, entry in man["houses"].items():
        folder = split_dir(out, "main/train") / name
        assert fmt.verify_house(folder) == []
        assert entry["sha256_house_json"] == fmt.sha256_file(folder / "house.json")
        info = fmt.read_house_json(folder)
        poses = fmt.read_poses(folder)
        assert info["num_frames"] == len(poses) == entry["num_frames"]
        assert [p["frame"] for p in poses] == list(range(len(poses)))
        f = fmt.read_frame(folder, len(poses) - 1)
        assert f["rgb"].shape == (64, 64, 3) and f["local_map"].shape == (128, 128)
    assert not list(out.rglob("*.tmp"))


def test_filter_counts_add_up(dataset):
    _, manifests = dataset
    for man in manifests.values():
        t = man["totals"]["filter"]
        assert t["recorded"] == t["kept"] + sum(t[r] for r in FILTER_RULES)
        assert t["kept"] == man["totals"]["frames"]


def test_each_filter_rule_removes_its_frame():
    rules = FilterConfig()
    rng = np.random.default_rng(1)
    good_depth = rng.uniform(0.5, 4.0, (32, 32, 1)).astype(np.float32)
    label = np.full((128, 128), FREE, np.uint8)
    assert filter_reason({"depth": good_depth, "local_map": label}, rules) is None
    near = good_depth.copy()
    near[:, :4] = 0.1  # > 5 % of the pixels closer than 0.3 m
    assert filter_reason({"depth": near, "local_map": label}, rules) == "near_obstacle"
    flat = np.full_like(good_depth, 1.2) + rng.uniform(0, 0.01, good_depth.shape)
    assert filter_reason({"depth": flat, "local_map": label}, rules) == "low_depth_variance"
    unknown = np.full((128, 128), UNKNOWN, np.uint8)
    unknown[:10] = FREE  # ~92 % unknown
    assert filter_reason({"depth": good_depth, "local_map": unknown}, rules) == "mostly_unknown"
    # a frame failing several rules counts under the first
    assert filter_reason({"depth": near, "local_map": unknown}, rules) == "near_obstacle"


# --- resume and config checks -------------------------------------------------------------
def test_resume_after_interrupt_matches_uninterrupted(dataset, tmp_path):
    out_ref, _ = dataset
    cfg = dataclasses.replace(TINY, houses_per_split={"main/train": 2})
    out = tmp_path / "ds"

    def interrupt(house, k):
        if house == "house_10000001" and k == 3:
            raise KeyboardInterrupt

    with pytest.raises(KeyboardInterrupt):
        generate_dataset(cfg, out, ["main/train"], on_frame=interrupt, progress=False)
    folder = split_dir(out, "main/train")
    assert (folder / "house_10000001.tmp").is_dir()
    assert fmt.read_house_json(folder / "house_10000000") is not None
    done_first = (folder / "house_10000000" / "house.json").stat().st_mtime_ns
    generate_dataset(cfg, out, ["main/train"], progress=False)
    assert (folder / "house_10000000" / "house.json").stat().st_mtime_ns == done_first  # skipped
    assert not (folder / "house_10000001.tmp").exists()
    assert _checksums(out, "main/train") == _checksums(out_ref, "main/train")


def test_different_config_raises_naming_the_key(dataset, tmp_path):
    out_ref, _ = dataset
    out = tmp_path / "ds"
    shutil.copytree(split_dir(out_ref, "small/val"), split_dir(out, "small/val"))
    other = dataclasses.replace(TINY, frames_per_house=13)
    with pytest.raises(ConfigMismatchError, match="frames_per_house"):
        generate_dataset(other, out, ["small/val"], progress=False)
    other = dataclasses.replace(TINY, filter=FilterConfig(near_depth=0.25))
    with pytest.raises(ConfigMismatchError, match=r"filter\.near_depth"):
        generate_dataset(other, out, ["small/val"], progress=False)


def test_zero_samples_raise_naming_the_split(tmp_path):
    cfg = dataclasses.replace(TINY, houses_per_split={"small/val": 1}, frames_per_house=3,
                              filter=FilterConfig(max_unknown=-1.0))
    with pytest.raises(ValueError, match=r"small/val.*zero samples.*mostly_unknown"):
        generate_dataset(cfg, tmp_path / "ds", progress=False)


# --- splits -------------------------------------------------------------------------------
def test_splits_share_no_house(dataset):
    seeds = {k: set(s.house_seeds(1000)) for k, s in DATASET_SPLITS.items()}
    keys = list(seeds)
    for i, a in enumerate(keys):
        for b in keys[i + 1:]:
            assert not seeds[a] & seeds[b], (a, b)
    out, _ = dataset
    names = {k: {p.name for p in split_dir(out, k).glob("house_*")}
             for k in TINY.houses_per_split}
    assert all(names.values())
    assert not names["main/train"] & names["small/val"]
    for k, ns in names.items():  # every folder belongs to its split's seed range
        assert {int(n.split("_")[1]) for n in ns} <= seeds[k]


# --- exploration --------------------------------------------------------------------------
def test_exploration_covers_a_small_house():
    from pointnav_env.scenes.house import generate_house

    split = get_split("small/val")
    seed = split.house_seeds(1)[0]
    scene = generate_house(seed, split.params)
    env = make_house_env(f"house/{seed}", scene, image_size=16, sensors=("pose",))
    cfg = ExploreConfig(coverage_target=0.9, max_steps=1500)
    try:
        ex = CoverageExplorer(env, f"house/{seed}", np.random.default_rng(0), cfg)
        steps = list(ex.run())
        nav = env.sim.bundle.navmap
        assert ex.coverage >= 0.85
        assert set(ex.actions) <= set(VALID_ACTIONS) and len(ex.actions) == len(steps) - 1
        assert [s.step for s in steps] == list(range(len(steps)))
        for s in steps:  # the agent stays on the navigable area
            assert nav.is_navigable((s.x, s.y))
        ex2 = CoverageExplorer(env, f"house/{seed}", np.random.default_rng(0), cfg)
        assert [(s.x, s.y, s.yaw) for s in ex2.run()] == [(s.x, s.y, s.yaw) for s in steps]
    finally:
        env.close()


def test_downsample_obs_areas_rgb_and_point_samples_depth():
    from indolayout.data.generate import downsample_obs

    rgb = np.zeros((4, 4, 3), np.uint8)
    rgb[:2, :2] = 200  # one 2x2 block
    depth = np.arange(16, dtype=np.float32).reshape(4, 4, 1)
    labels = np.full((128, 128), 2, np.uint8)
    out = downsample_obs({"rgb": rgb, "depth": depth, "local_map": labels}, 2)
    assert out["rgb"].shape == (2, 2, 3) and out["rgb"][0, 0, 0] == 200 and out["rgb"][1, 1, 0] == 0
    np.testing.assert_array_equal(out["depth"][..., 0], [[5, 7], [13, 15]])
    assert out["local_map"] is labels
    assert downsample_obs({"rgb": rgb}, 1)["rgb"] is rgb


def test_v2_split_records_v2_houses_under_their_ids(tmp_path):
    cfg = dataclasses.replace(TINY, houses_per_split={"main_v2/select": 1})
    man = generate_dataset(cfg, tmp_path, ["main_v2/select"], progress=False)["main_v2/select"]
    assert man["config"]["world"] == "v2"
    folder = next(split_dir(tmp_path, "main_v2/select").glob("house_*"))
    info = fmt.read_house_json(folder)
    seed = get_split("main_v2/select").house_seeds(1)[0]
    assert info["scene_id"] == f"house_v2/{seed}" and info["num_frames"] > 0
    v1 = generate_dataset(dataclasses.replace(TINY, houses_per_split={"main/select": 1}),
                          tmp_path, ["main/select"], progress=False)["main/select"]
    assert "world" not in v1["config"]  # v1 manifests are written as before
