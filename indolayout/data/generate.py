"""Generate the IndoScene-style layout dataset (thesis ch. 5) in the format of
:mod:`indolayout.data.format`.

For every house of every requested split (:data:`indolayout.data.splits.DATASET_SPLITS`),
build the house with the split's HouseParams, walk it with the split's frame source (the
coverage exploration of :mod:`indolayout.data.explore`, or the navigation walk of
:mod:`indolayout.data.navwalk`), record every ``record_every``-th step, drop frames that
fail the thesis' filters (:class:`FilterConfig`; explore splits only: navigation splits keep
every frame and count in ``house.json["unfiltered"]`` the ones the filters would have
dropped), and write up to ``frames_per_house`` kept frames.

Resumable: a house is written into ``house_<seed>.tmp/`` and renamed to ``house_<seed>/``
once its house.json is written, so a finished house is skipped on the next run and an
interrupt loses only the houses in progress (their .tmp folders are deleted on restart). The
manifest of each split is rebuilt from all finished house.json files at the end, so shards
(``shard=(i, n)``: houses with index % n == i) are merged by one more run without a shard.
"""

from __future__ import annotations

import dataclasses
import json
import multiprocessing
import os
import shutil
import time
from collections.abc import Callable, Iterable, Sequence
from concurrent.futures import ProcessPoolExecutor, as_completed
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from indolayout.data import format as fmt
from indolayout.data.explore import CoverageExplorer, ExploreConfig, make_house_env
from indolayout.data.navwalk import NavigationWalker, NavWalkConfig
from indolayout.data.splits import DATASET_SPLITS, DatasetSplit, get_split
from pointnav_env.conventions import UNKNOWN
from pointnav_env.provenance import provenance, write_json
from pointnav_env.scene_sets import house_id

FILTER_RULES = ("near_obstacle", "low_depth_variance", "mostly_unknown")


@dataclass(frozen=True)
class FilterConfig:
    """The thesis' sample filters, applied in this order; a frame counts under the first
    rule it fails.

    near_obstacle: the ``near_percentile``-th percentile of the valid depth (> 0) is below
    ``near_depth`` m (an obstacle fills part of the view close to the camera; a frame with no
    valid depth at all fails it too). low_depth_variance: the std of the valid depth is
    below ``min_depth_std`` m (a wall filling the view). mostly_unknown: more than
    ``max_unknown`` of the amodal label is UNKNOWN."""

    near_percentile: float = 5.0
    near_depth: float = 0.3
    min_depth_std: float = 0.1
    max_unknown: float = 0.9


def filter_reason(sample: dict[str, np.ndarray], rules: FilterConfig) -> str | None:
    """The first rule of :data:`FILTER_RULES` that ``sample`` fails (``depth`` in m,
    ``local_map`` classes), or ``None`` to keep it."""
    d = np.asarray(sample["depth"], np.float64).reshape(-1)
    d = d[np.isfinite(d) & (d > 0)]
    if d.size == 0 or np.percentile(d, rules.near_percentile) < rules.near_depth:
        return "near_obstacle"
    if float(d.std()) < rules.min_depth_std:
        return "low_depth_variance"
    if float(np.mean(np.asarray(sample["local_map"]) == UNKNOWN)) > rules.max_unknown:
        return "mostly_unknown"
    return None


@dataclass(frozen=True)
class DatasetConfig:
    """Everything that determines the dataset's content (stored in every manifest)."""

    preset: str = "cpu"
    image_size: int = 128  # RGB and depth, square
    houses_per_split: dict[str, int] = field(default_factory=dict)
    frames_per_house: int = 250  # at most this many kept frames per house
    record_every: int = 2  # record one exploration step in this many
    seed: int = 0  # exploration seed (houses come from the split's seeds)
    catalog: str = "auto"  # Sweet Home 3D: "auto" (if installed), "none", or a path
    explore: ExploreConfig = field(default_factory=ExploreConfig)
    navwalk: NavWalkConfig = field(default_factory=NavWalkConfig)  # "navigation" splits
    filter: FilterConfig = field(default_factory=FilterConfig)
    # render at render_scale x image_size: the visible-only label is projected from the
    # finer depth (at 128 px depth the floor beyond ~2 m is too sparse to label), and the
    # RGB saved is the area-downsampled (anti-aliased) render
    render_scale: int = 2

    def __post_init__(self) -> None:
        unknown = set(self.houses_per_split) - set(DATASET_SPLITS)
        if unknown:
            raise ValueError(f"unknown dataset splits {sorted(unknown)}; valid: "
                             f"{', '.join(DATASET_SPLITS)}")
        if self.image_size < 8 or self.frames_per_house < 1 or self.record_every < 1:
            raise ValueError("image_size >= 8, frames_per_house >= 1 and record_every >= 1 "
                             f"required, got {self.image_size}, {self.frames_per_house}, "
                             f"{self.record_every}")

    def num_houses(self, key: str) -> int:
        if key not in self.houses_per_split:
            raise ValueError(f"no house count for split {key!r} in preset {self.preset!r}")
        return int(self.houses_per_split[key])


_ALL = tuple(DATASET_SPLITS)
PRESETS: dict[str, DatasetConfig] = {
    # ~15k train / 2.5k val samples in main at 128 x 128: a main house yields ~210 kept
    # frames (107-250 measured), a small one ~100
    "cpu": DatasetConfig(
        "cpu", 128, {"main/train": 70, "main/val": 12, "small/train": 30, "small/val": 8,
                     "large/val": 6, "shifted/val": 8, "nav/train": 30, "nav/val": 6,
                     "main_v2/train": 40, "main_v2/val": 10, "nav_v2/train": 16,
                     "nav_v2/val": 4, "heldout_v2/val": 10, "main_v2/select": 6,
                     "main/select": 6},
        frames_per_house=250, record_every=2),
    # the thesis' order: Gibson 4+ 72 / 12 scenes, ~18k / 3k images at 512 x 512
    "paper": DatasetConfig(
        "paper", 512, {"main/train": 72, "main/val": 12, "small/train": 25, "small/val": 5,
                       "large/val": 11, "shifted/val": 20, "nav/train": 30, "nav/val": 6,
                       "main_v2/train": 72, "main_v2/val": 12, "nav_v2/train": 30,
                       "nav_v2/val": 6, "heldout_v2/val": 20, "main_v2/select": 8,
                       "main/select": 8},
        frames_per_house=256,
        record_every=2, render_scale=1),
    # tests and smoke runs
    "tiny": DatasetConfig(
        "tiny", 64, dict.fromkeys(_ALL, 2), frames_per_house=20, record_every=1,
        explore=ExploreConfig(max_steps=200)),
}


def downsample_obs(obs: dict, scale: int) -> dict:
    """RGB area-averaged and depth point-sampled (cell centres; 0 stays "no hit") by an
    integer ``scale``; the 128 x 128 labels are unchanged."""
    if scale == 1:
        return obs
    import cv2

    rgb = np.asarray(obs["rgb"])
    h, w = rgb.shape[0] // scale, rgb.shape[1] // scale
    out = dict(obs)
    out["rgb"] = cv2.resize(rgb, (w, h), interpolation=cv2.INTER_AREA)
    out["depth"] = np.ascontiguousarray(np.asarray(obs["depth"])[scale // 2::scale, scale // 2::scale])
    return out


def get_preset(name: str) -> DatasetConfig:
    if name not in PRESETS:
        raise ValueError(f"unknown preset {name!r}; valid: {', '.join(PRESETS)}")
    return PRESETS[name]


class ConfigMismatchError(ValueError):
    """The output folder holds a dataset made with a different config."""


def resolve_catalog(choice: str) -> str:
    """``"none"`` or the folder of the Sweet Home 3D catalog that ``choice`` opens."""
    from pointnav_env.scenes.catalog_choice import open_catalog_or_none

    cat = open_catalog_or_none(choice)
    return "none" if cat is None else str(cat.catalog_dir)


def split_config(config: DatasetConfig, split: DatasetSplit, catalog_resolved: str
                 ) -> dict[str, Any]:
    """The JSON config stored in (and compared against) a split's manifest."""
    d = dataclasses.asdict(config)
    d.pop("houses_per_split")
    if split.source == "explore":  # the walk's rules do not shape these splits
        d.pop("navwalk")
    else:
        d["source"] = split.source
    d.update(num_houses=config.num_houses(split.key), catalog_resolved=catalog_resolved,
             house_params=split.params.to_dict())
    if split.world != "v1":  # v1 manifests stay as they were written
        d["world"] = split.world
    return json.loads(json.dumps(d, default=str))  # tuples -> lists, as read back


def _diff(a: Any, b: Any, prefix: str = "") -> list[str]:
    if isinstance(a, dict) and isinstance(b, dict):
        out = []
        for k in sorted(set(a) | set(b)):
            out += _diff(a.get(k), b.get(k), f"{prefix}{k}.")
        return out
    return [] if a == b else [prefix.rstrip(".")]


def split_dir(out: str | Path, key: str) -> Path:
    name, subset = key.split("/")
    return Path(out) / name / subset


# --- one house ----------------------------------------------------------------------------
@dataclass
class HouseResult:
    name: str
    num_frames: int
    recorded: int
    seconds: float


def build_house(key: str, seed: int, config: DatasetConfig, folder: str | Path,
                catalog_resolved: str, on_frame: Callable[[str, int], None] | None = None,
                progress: bool = False) -> HouseResult:
    """Explore one house and write ``<folder>/house_<seed>/`` (via ``.tmp``)."""
    from pointnav_env.scenes.catalog_choice import open_catalog_or_none
    from pointnav_env.scenes.house import generate_house

    t0 = time.perf_counter()
    split = get_split(key)
    name = fmt.house_dirname(seed)
    final, tmp = Path(folder) / name, Path(folder) / f"{name}.tmp"
    if tmp.exists():
        shutil.rmtree(tmp)
    tmp.mkdir(parents=True)
    scene = generate_house(seed, split.params, catalog=open_catalog_or_none(catalog_resolved),
                           world=split.world)
    scene_id = house_id(seed, split.world)
    env = make_house_env(scene_id, scene, image_size=config.image_size * config.render_scale)
    counts = dict.fromkeys(FILTER_RULES, 0)
    filtered = split.source == "explore"
    poses, recorded, coverage, collisions = [], 0, 0.0, 0
    bar = None
    if progress:
        from tqdm import tqdm

        bar = tqdm(total=config.frames_per_house, desc=name, unit="frame", leave=False)
    try:
        rng = np.random.default_rng([config.seed, seed])
        walker = (CoverageExplorer(env, scene_id, rng, config.explore) if filtered
                  else NavigationWalker(env, scene_id, rng, config.navwalk))
        for st in walker.run():
            coverage = st.coverage
            collisions += st.collided
            if st.step % config.record_every:
                continue
            recorded += 1
            obs = downsample_obs(st.obs, config.render_scale)
            reason = filter_reason(obs, config.filter)
            if reason is not None:
                counts[reason] += 1
                if filtered:
                    continue
            k = len(poses)
            fmt.write_frame(tmp, k, obs)
            pose = {"frame": k, "x": st.x, "y": st.y, "yaw": st.yaw, "step": st.step}
            if not filtered:
                pose.update(collided=bool(st.collided), unfiltered=reason)
            poses.append(pose)
            if bar is not None:
                bar.update(1)
            if on_frame is not None:
                on_frame(name, k)
            if len(poses) >= config.frames_per_house:
                break
    finally:
        env.close()
        if bar is not None:
            bar.close()
    fmt.write_poses(tmp, poses)
    params = scene.metadata.params
    kept_counts = counts if filtered else dict.fromkeys(FILTER_RULES, 0)
    info = {"scene_id": scene_id, "seed": int(seed), "split": key, "num_frames": len(poses),
            "source": split.source,
            "filter": {**kept_counts, "kept": len(poses), "recorded": recorded},
            "coverage": round(float(coverage), 6),
            "licenses": [dataclasses.asdict(r) for r in scene.metadata.licenses],
            "area_m2": float(params["area_m2"]), "num_rooms": int(params["num_rooms"])}
    if not filtered:  # what the thesis' filters would have dropped, and the walk's collisions
        info["unfiltered"] = {**counts, "collisions": int(collisions)}
    fmt.write_house_json(tmp, info)
    if final.exists():
        shutil.rmtree(final)
    os.replace(tmp, final)
    return HouseResult(name, len(poses), recorded, time.perf_counter() - t0)


def _build_house_task(args: tuple) -> HouseResult:  # top level: picklable for "spawn"
    return build_house(*args)


# --- manifests ----------------------------------------------------------------------------
def _prepare_split(folder: Path, key: str, cfg: dict[str, Any]) -> None:
    path = folder / fmt.MANIFEST_JSON
    if path.exists():
        old = fmt.read_json(path)
        keys = _diff(old.get("config", {}), cfg)
        if keys:
            raise ConfigMismatchError(
                f"{folder} holds split {key!r} generated with a different config; differing "
                f"keys: {', '.join(keys)}. Pass --out elsewhere, or delete {folder} to "
                "regenerate it")
        return
    write_json(path, _manifest(key, cfg, {}))


def _manifest(key: str, cfg: dict[str, Any], houses: dict[str, dict]) -> dict[str, Any]:
    filt = dict.fromkeys((*FILTER_RULES, "kept", "recorded"), 0)
    entries, frames = {}, 0
    for name in sorted(houses, key=lambda n: int(n.split("_")[1])):
        info, sha = houses[name]
        entries[name] = {"num_frames": info["num_frames"], "sha256_house_json": sha}
        frames += info["num_frames"]
        for k in filt:
            filt[k] += int(info["filter"].get(k, 0))
    return {"format": fmt.FORMAT, "split": key, "config": cfg, "provenance": provenance(cfg),
            "houses": entries, "totals": {"houses": len(entries), "frames": frames,
                                          "filter": filt}}


def rebuild_manifest(folder: str | Path, key: str, cfg: dict[str, Any]) -> dict[str, Any]:
    """The split's manifest from every finished house.json under ``folder``; written."""
    folder = Path(folder)
    houses = {}
    for p in sorted(folder.glob("house_*")):
        if p.is_dir() and not p.name.endswith(".tmp"):
            info = fmt.read_house_json(p)
            if info is not None:
                houses[p.name] = (info, fmt.sha256_file(p / fmt.HOUSE_JSON))
    man = _manifest(key, cfg, houses)
    write_json(folder / fmt.MANIFEST_JSON, man)
    return man


# --- the whole dataset --------------------------------------------------------------------
def generate_dataset(config: DatasetConfig, out: str | Path, splits: Sequence[str] | None = None,
                     *, workers: int = 1, shard: tuple[int, int] = (0, 1),
                     on_frame: Callable[[str, int], None] | None = None,
                     progress: bool = True,
                     runner: Callable[[list[tuple]], Iterable[HouseResult]] | None = None
                     ) -> dict[str, dict[str, Any]]:
    """Generate (or resume) ``splits`` (default: every split of the config) under ``out``.

    ``workers``: houses in parallel (processes started with "spawn", each its own env);
    ``shard=(i, n)``: only houses with index % n == i; ``on_frame(house, k)``: called after
    each written frame (in-process runs only; raising from it interrupts the run);
    ``runner(tasks)``: runs the house tasks elsewhere (``build_house`` arguments; it yields
    each finished house's result once its folder is in place), e.g. on a Ray cluster
    (``experiments.ray_dataset``), instead of this process or its pool.
    Returns the manifests by split key. Raises :class:`ConfigMismatchError` when a split's
    folder holds a different config, ``ValueError`` when a split ends with zero samples."""
    keys = list(splits) if splits is not None else list(config.houses_per_split)
    for k in keys:
        get_split(k)
        config.num_houses(k)
    i, n = shard
    if not (n >= 1 and 0 <= i < n):
        raise ValueError(f"shard must be i/N with 0 <= i < N, got {i}/{n}")
    if workers < 1:
        raise ValueError(f"workers must be >= 1, got {workers}")
    if on_frame is not None and workers > 1:
        raise ValueError("on_frame callbacks need workers=1 (they do not cross processes)")
    catalog_resolved = resolve_catalog(config.catalog)
    cfgs, tasks = {}, []
    for key in keys:
        split = get_split(key)
        folder = split_dir(out, key)
        folder.mkdir(parents=True, exist_ok=True)
        cfgs[key] = split_config(config, split, catalog_resolved)
        _prepare_split(folder, key, cfgs[key])
        for idx, seed in enumerate(split.house_seeds(config.num_houses(key))):
            if idx % n != i:
                continue
            name = fmt.house_dirname(seed)
            tmp = folder / f"{name}.tmp"
            if tmp.exists():  # left by an interrupted run of this shard
                shutil.rmtree(tmp)
            if fmt.read_house_json(folder / name) is None:
                tasks.append((key, seed, config, str(folder), catalog_resolved))
    from tqdm import tqdm

    bar = tqdm(total=len(tasks), desc="houses", unit="house", disable=not progress)
    if runner is not None:
        for _ in runner(tasks):
            bar.update(1)
    elif workers == 1 or len(tasks) <= 1:
        for t in tasks:
            bar.set_postfix_str(f"{t[0]} house_{t[1]}")
            build_house(*t, on_frame=on_frame, progress=progress)
            bar.update(1)
    else:
        ctx = multiprocessing.get_context("spawn")  # OpenGL cannot start in forked children
        pool = ProcessPoolExecutor(max_workers=workers, mp_context=ctx)
        try:
            futures = [pool.submit(_build_house_task, t) for t in tasks]
            for f in as_completed(futures):
                f.result()
                bar.update(1)
        except BaseException:
            pool.shutdown(wait=True, cancel_futures=True)  # houses in progress stay .tmp
            raise
        pool.shutdown(wait=True)
    bar.close()
    manifests = {}
    for key in keys:
        man = rebuild_manifest(split_dir(out, key), key, cfgs[key])
        if man["totals"]["houses"] and man["totals"]["frames"] == 0:
            raise ValueError(f"split {key!r} has zero samples after filtering "
                             f"({man['totals']['houses']} houses; filter counts "
                             f"{man['totals']['filter']}); relax the FilterConfig thresholds "
                             "or raise the exploration budget")
        manifests[key] = man
    return manifests
