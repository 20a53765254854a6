"""The IndoScene-style layout dataset on disk as a ``torch.utils.data.Dataset``.

On-disk format (``indoscene-v1``, written by ``python -m experiments.make_dataset``)::

    <root>/<name>/<subset>/                 a "split folder", e.g. data/indoscene/main/train/
        manifest.json                      format, split, config, provenance, houses, totals
        house_<seed>/
            rgb/<frame:06d>.png            (H, W, 3) 8-bit (cv2 writes BGR; read back as RGB)
            depth/<frame:06d>.png          16-bit millimetres, 0 = no hit
            layout/<frame:06d>.png         8-bit amodal label, value = class * 127, 128 x 128
            visible/<frame:06d>.png        8-bit visible-only label, same encoding
            poses.json                     {"frames": [{"frame", "x", "y", "yaw", "step"}, ...]}
            house.json                     written last: a house folder without it is unfinished

Folders ending in ``.tmp`` are unfinished and ignored silently (the generator's work in
progress); a ``house_*`` folder without ``house.json`` is ignored with a warning.

Item of :class:`IndoSceneDataset` (a dict)::

    rgb      (3, H, W) float32 in [0, 1]
    layout   (128, 128) int64 in {UNKNOWN=0, OCCUPIED=1, FREE=2}   amodal label
    visible  (128, 128) int64 in {0, 1, 2}                         visible-only label (optional)
    depth    (1, H, W) float32 metres, 0 = no hit                  (optional)
    pose     (3,) float32 (x, y, yaw) in the house's world frame (not changed by a flip)
    flipped  () bool, whether the sample was mirrored left-right by augmentation
    house    str, e.g. "house_10000003";  split  str, e.g. "main/train";  frame  int

PyTorch's default collate handles this dict: ``house`` and ``split`` become lists of str,
``frame`` an int64 tensor, everything else stacked tensors.

Randomness: augmentation of sample ``i`` in epoch ``e`` draws from
``numpy.random.default_rng([seed, e, i])`` only, so it does not depend on the worker that
loads it, on the number of workers or on the order of loading. ``set_epoch`` writes the epoch
into shared memory, so persistent DataLoader workers see it too.
"""

from __future__ import annotations

import hashlib
import json
import warnings
from collections.abc import Iterator
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import cv2
import numpy as np
import torch
from torch.utils.data import DataLoader, Dataset, Sampler

from indolayout.data.format import (FORMAT, LABEL_SCALE, CorruptSampleError,
                                    DatasetIntegrityError, read_depth, read_label, read_rgb,
                                    sha256_file)
from indolayout.data.houses import (MAKE_HINT, HouseRecord, find_split_folders, load_houses,
                                    verify_houses)

__all__ = ["AUGMENTS", "FORMAT", "LABEL_SCALE", "MAKE_HINT", "AugmentParams",
           "CorruptSampleError", "DatasetIntegrityError", "EpochShuffleSampler", "HouseRecord",
           "IndoSceneDataset", "color_jitter", "find_split_folders", "load_houses",
           "make_loader", "read_depth", "read_label", "read_rgb", "sha256_file", "verify_houses"]

# --- augmentation -------------------------------------------------------------------------

@dataclass(frozen=True)
class AugmentParams:
    """Train-time augmentation. Jitter factors are drawn uniformly in ``[1 - a, 1 + a]``;
    the hue shift in ``[-hue, hue]`` turns (fractions of the colour circle); ``cast`` scales
    each colour channel by its own factor in ``[1 - cast, 1 + cast]`` (a tinted light);
    ``gamma`` raises the image to a power drawn log-uniformly in ``[1/gamma, gamma]`` (a dim
    or washed-out room). ``cast`` and ``gamma`` at 0 and 1 draw nothing, so the default
    draws stay what they were before they existed."""

    flip_prob: float = 0.5
    brightness: float = 0.2
    contrast: float = 0.2
    saturation: float = 0.2
    hue: float = 0.02
    cast: float = 0.0
    gamma: float = 1.0


AUGMENTS: dict[str, AugmentParams] = {
    "standard": AugmentParams(),
    # the lights and surfaces of world v2 vary far more than v1's: tinted moods (warm, cold,
    # sodium-like), dim rooms, bright windows
    "look": AugmentParams(brightness=0.4, contrast=0.3, saturation=0.4, hue=0.05, cast=0.15,
                          gamma=1.5),
}
"""Named augmentation settings (:attr:`indolayout.train_config.TrainConfig.augment_look`)."""


def color_jitter(rgb: np.ndarray, rng: np.random.Generator, p: AugmentParams) -> np.ndarray:
    """Brightness, contrast, saturation, hue, colour cast, gamma (in this order) of (H, W, 3)
    float32 in [0, 1].

    The four factors are drawn from ``rng`` whatever their use, so the draw count is fixed;
    a step whose factor is exactly neutral is skipped (the image comes back bit-identical)."""
    b, c, s = rng.uniform(1 - np.array([p.brightness, p.contrast, p.saturation]),
                          1 + np.array([p.brightness, p.contrast, p.saturation]))
    h = rng.uniform(-p.hue, p.hue)
    gains = rng.uniform(1 - p.cast, 1 + p.cast, 3).astype(np.float32) if p.cast else None
    power = float(np.exp(rng.uniform(-1, 1) * np.log(p.gamma))) if p.gamma != 1.0 else 1.0
    luma = np.array([0.299, 0.587, 0.114], dtype=np.float32)
    out = rgb
    if b != 1.0:
        out = np.clip(out * np.float32(b), 0.0, 1.0)
    if c != 1.0:
        mean = np.float32((out @ luma).mean())
        out = np.clip((out - mean) * np.float32(c) + mean, 0.0, 1.0)
    if s != 1.0:
        gray = (out @ luma)[..., None]
        out = np.clip((out - gray) * np.float32(s) + gray, 0.0, 1.0)
    if h != 0.0:
        hsv = cv2.cvtColor(out, cv2.COLOR_RGB2HSV)  # float32: H in [0, 360)
        hsv[..., 0] = np.mod(hsv[..., 0] + np.float32(h * 360.0), 360.0)
        out = np.clip(cv2.cvtColor(hsv, cv2.COLOR_HSV2RGB), 0.0, 1.0)
    if gains is not None:
        out = np.clip(out * gains, 0.0, 1.0)
    if power != 1.0:
        out = np.power(out, np.float32(power))
    return out.astype(np.float32, copy=False)


# --- the dataset --------------------------------------------------------------------------

class IndoSceneDataset(Dataset):
    """RGB, amodal and visible layouts (and optionally depth) of one or more split folders.

    Arguments:
        root_or_split_folder: a split folder, or a folder above split folders.
        split: ``"name/subset"`` or ``"name"`` below ``root`` (None: every split folder);
            several joined with ``+`` (``"main/train+nav/train"``) are concatenated.
        image_size: resize RGB (and depth) to ``image_size x image_size`` (area interpolation
            for RGB, nearest for depth, so 0 = no hit stays meaningful); labels stay 128 x 128.
        augment: horizontal flip (image, depth and labels together; columns of the egocentric
            map mirror about the agent at the bottom-centre) and colour jitter (RGB only).
            Meant for training subsets; a warning says so otherwise.
        seed: seed of the augmentation (see the module docstring).
        with_depth, with_visible: add ``depth`` / ``visible`` to each item.
        verify: check the sha256 of every file against house.json now; raise
            :class:`DatasetIntegrityError` listing all mismatches.
        augment_params: the jitter and flip settings.

    Raises ValueError for a root without a split folder or without a finished house;
    items raise :class:`CorruptSampleError` naming a file that cannot be read.
    """

    def __init__(self, root_or_split_folder: str | Path, split: str | None = None, *,
                 image_size: int | None = None, augment: bool = False, seed: int = 0,
                 with_depth: bool = False, with_visible: bool = True, verify: bool = False,
                 augment_params: AugmentParams | None = None) -> None:
        if image_size is not None and image_size <= 0:
            raise ValueError(f"image_size must be positive or None, got {image_size}")
        self.root = Path(root_or_split_folder)
        self.image_size = image_size
        self.augment = augment
        self.seed = int(seed)
        self.with_depth = with_depth
        self.with_visible = with_visible
        self.augment_params = augment_params or AugmentParams()
        self._epoch = torch.zeros(1, dtype=torch.int64).share_memory_()

        parts = [None] if split is None else [s.strip() for s in split.split("+")]
        if any(not s for s in parts if s is not None):
            raise ValueError(f"bad split {split!r}: join split names with '+', e.g. "
                             "'main/train+nav/train'")
        self.split_folders = [f for s in parts for f in find_split_folders(self.root, s)]
        self.houses: list[HouseRecord] = []
        self.manifests: dict[str, dict[str, Any] | None] = {}
        problems: list[str] = []
        for folder in self.split_folders:
            houses, manifest = load_houses(folder)
            self.manifests[str(folder)] = manifest
            if verify:
                problems += verify_houses(houses, manifest, folder)
            self.houses += houses
        if problems:
            raise DatasetIntegrityError(f"{len(problems)} file(s) fail verification under "
                                        f"{self.root}:\n  " + "\n  ".join(problems))
        if not self.houses or sum(len(h.frames) for h in self.houses) == 0:
            where = ", ".join(map(str, self.split_folders))
            raise ValueError(f"no finished house with frames in {where} (a finished house "
                             f"has house.json); {MAKE_HINT}")
        counts = np.array([len(h.frames) for h in self.houses], dtype=np.int64)
        self._house_of = np.repeat(np.arange(len(self.houses)), counts)
        self._row_of = np.concatenate([np.arange(n) for n in counts])
        if augment:
            subsets = {h.split.rsplit("/", 1)[-1] for h in self.houses}
            if subsets - {"train"}:
                warnings.warn(f"augment=True on non-training subsets {sorted(subsets)}",
                              stacklevel=2)

    # epoch -----------------------------------------------------------------------------
    @property
    def epoch(self) -> int:
        return int(self._epoch.item())

    def set_epoch(self, epoch: int) -> None:
        """Change the augmentation draw (visible to persistent DataLoader workers)."""
        self._epoch.fill_(int(epoch))

    # indexing --------------------------------------------------------------------------
    def __len__(self) -> int:
        return len(self._house_of)

    def locate(self, index: int) -> tuple[HouseRecord, int]:
        """(house, row in its poses) of sample ``index``."""
        if not -len(self) <= index < len(self):
            raise IndexError(f"sample {index} out of range for {len(self)} samples")
        index %= len(self)
        return self.houses[int(self._house_of[index])], int(self._row_of[index])

    def paths(self, index: int) -> dict[str, Path]:
        """Files of sample ``index``: keys rgb, depth, layout, visible."""
        house, row = self.locate(index)
        name = f"{int(house.frames[row]):06d}.png"
        return {k: house.folder / k / name for k in ("rgb", "depth", "layout", "visible")}

    def labels(self, index: int) -> tuple[np.ndarray, np.ndarray]:
        """(layout, visible) int8 class maps of sample ``index``, without reading the image."""
        p = self.paths(index)
        return read_label(p["layout"]), read_label(p["visible"])

    def __getitem__(self, index: int) -> dict[str, Any]:
        house, row = self.locate(index)
        p = self.paths(index)
        rgb = read_rgb(p["rgb"])
        layout = read_label(p["layout"])
        visible = read_label(p["visible"]) if self.with_visible else None
        depth = read_depth(p["depth"]) if self.with_depth else None
        if depth is not None and depth.shape != rgb.shape[:2]:
            raise CorruptSampleError(f"{p['depth']}: shape {depth.shape} differs from the RGB "
                                     f"image's {rgb.shape[:2]}; regenerate this house")
        if self.image_size is not None and rgb.shape[:2] != (self.image_size,) * 2:
            size = (self.image_size, self.image_size)
            rgb = cv2.resize(rgb, size, interpolation=cv2.INTER_AREA)
            if depth is not None:
                depth = cv2.resize(depth, size, interpolation=cv2.INTER_NEAREST)
        img = rgb.astype(np.float32) * np.float32(1.0 / 255.0)
        flipped = False
        if self.augment:
            rng = np.random.default_rng([self.seed, self.epoch, index % len(self)])
            flipped = bool(rng.random() < self.augment_params.flip_prob)
            if flipped:
                img, layout = img[:, ::-1], layout[:, ::-1]
                visible = visible[:, ::-1] if visible is not None else None
                depth = depth[:, ::-1] if depth is not None else None
            img = color_jitter(np.ascontiguousarray(img), rng, self.augment_params)
        item: dict[str, Any] = {
            "rgb": torch.from_numpy(np.ascontiguousarray(img.transpose(2, 0, 1))),
            "layout": torch.from_numpy(layout.astype(np.int64)),
            "pose": torch.from_numpy(house.poses[row].copy()),
            "flipped": torch.tensor(flipped),
            "house": house.name, "split": house.split, "frame": int(house.frames[row]),
        }
        if visible is not None:
            item["visible"] = torch.from_numpy(visible.astype(np.int64))
        if depth is not None:
            item["depth"] = torch.from_numpy(np.ascontiguousarray(depth)[None])
        return item


# --- loader -------------------------------------------------------------------------------

class EpochShuffleSampler(Sampler[int]):
    """A permutation that is a function of (seed, the dataset's epoch) only, so the order
    does not depend on how many workers load or how many epochs a generator has served."""

    def __init__(self, dataset: IndoSceneDataset, seed: int) -> None:
        self.dataset, self.seed = dataset, int(seed)

    def __len__(self) -> int:
        return len(self.dataset)

    def __iter__(self) -> Iterator[int]:
        rng = np.random.default_rng([self.seed, self.dataset.epoch])
        return iter(rng.permutation(len(self.dataset)).tolist())


def _worker_init(worker_id: int) -> None:  # noqa: ARG001 - DataLoader's signature
    """One torch thread per worker: the workers are the parallelism. (Not
    ``cv2.setNumThreads``: in a forked child whose parent already ran OpenCV's thread pool it
    deadlocks; OpenCV itself works after the fork.) Augmentation needs no seeding here: it
    draws from ``default_rng([seed, epoch, index])``, not from per-worker state."""
    torch.set_num_threads(1)


def make_loader(dataset: Dataset, batch_size: int, shuffle: bool, workers: int, seed: int,
                drop_last: bool = False) -> DataLoader:
    """A DataLoader that yields the same batches for any number of ``workers``.

    With ``shuffle`` on an :class:`IndoSceneDataset` the order is
    :class:`EpochShuffleSampler`'s (call ``dataset.set_epoch(e)`` before each epoch); other
    datasets use a RandomSampler on a generator seeded with ``seed``. ``persistent_workers``
    when ``workers > 0``; no pinned memory (CPU machine).
    """
    if batch_size <= 0 or workers < 0:
        raise ValueError(f"batch_size must be > 0 and workers >= 0, got {batch_size}, {workers}")
    generator = torch.Generator().manual_seed(int(seed))
    sampler = EpochShuffleSampler(dataset, seed) if (
        shuffle and isinstance(dataset, IndoSceneDataset)) else None
    return DataLoader(dataset, batch_size=batch_size, shuffle=shuffle and sampler is None,
                      sampler=sampler, num_workers=workers, generator=generator,
                      worker_init_fn=_worker_init if workers > 0 else None,
                      persistent_workers=workers > 0, pin_memory=False, drop_last=drop_last,
                      prefetch_factor=4 if workers > 0 else None)


def dataset_hash(ds: IndoSceneDataset) -> str:
    """sha256 (16 hex) of the content of the dataset's split manifests: split, generator
    config, houses with their frame counts and checksums, totals; not the provenance of the
    run that wrote them, so a split regenerated identically on another machine hashes the
    same (the layout dataset is deterministic)."""
    h = hashlib.sha256()
    for folder in ds.split_folders:
        m = folder / "manifest.json"
        if not m.exists():
            h.update(str(folder).encode())
            continue
        content = {k: v for k, v in json.loads(m.read_text()).items() if k != "provenance"}
        h.update(json.dumps(content, sort_keys=True).encode())
    return h.hexdigest()[:16]
