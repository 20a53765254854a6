"""Frames and frame pairs for the depth network, read from an IndoScene dataset.

A *frame* is one recorded view: RGB (H, W, 3) uint8 and its rendered z-depth (H, W) m.
A *pair* is a target frame and a source frame recorded next to it on the same trajectory
(consecutive frames of a house's ``poses.json``), with the target's pose in the source's
agent frame. Only pairs with a real baseline are kept: a pure rotation warps the same way
at every depth, so it teaches the network nothing about depth.
"""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path

import numpy as np
import torch
from torch.utils.data import Dataset

from indolayout.data.format import frame_name, read_depth, read_rgb
from indolayout.data.houses import find_split_folders, load_houses
from indolayout.depth.losses import keypoint_patch_mask, planar_superpixels
from pointnav_env import se2


@dataclass(frozen=True)
class PairRules:
    """Which consecutive frames make a training pair."""

    min_baseline: float = 0.1       # m between the two camera centres
    max_baseline: float = 1.0       # m
    max_turn_deg: float = 40.0      # yaw difference
    max_step_gap: int = 4           # env steps between the two recordings


def _split_houses(root: str | Path, split: str) -> list:
    houses = []
    for part in split.split("+"):
        for folder in find_split_folders(root, part):
            houses.extend(load_houses(folder)[0])
    return houses


class DepthFrames(Dataset):
    """Every frame of the split(s) (``"main/val"``, ``"main/val+nav/val"``): items
    ``{"rgb": (3, H, W) float [0, 1], "depth": (1, H, W) float32 m (0 = no reading)}``."""

    def __init__(self, root: str | Path, split: str, max_frames: int | None = None) -> None:
        self.items: list[tuple[Path, int]] = []
        for h in _split_houses(root, split):
            self.items.extend((h.folder, int(k)) for k in h.frames)
        if not self.items:
            raise ValueError(f"split {split!r} under {root} has no frames; generate it with "
                             "`python -m experiments.make_dataset`")
        if max_frames is not None and max_frames < len(self.items):
            keep = np.linspace(0, len(self.items) - 1, max_frames).round().astype(int)
            self.items = [self.items[i] for i in keep]

    def __len__(self) -> int:
        return len(self.items)

    def __getitem__(self, i: int) -> dict[str, torch.Tensor]:
        folder, k = self.items[i]
        rgb = read_rgb(folder / "rgb" / frame_name(k))
        depth = read_depth(folder / "depth" / frame_name(k))
        return {"rgb": torch.from_numpy(rgb).permute(2, 0, 1).float() / 255.0,
                "depth": torch.from_numpy(np.asarray(depth, np.float32).reshape(1, *rgb.shape[:2]))}


class FramePairs(Dataset):
    """Training pairs of the split(s): both directions of every consecutive pair that meets
    ``rules``. Items: ``target`` and ``source`` (3, H, W) float [0, 1]; ``depth`` (1, H, W)
    the target's z-depth (m; for the supervised loss and for checks, never for the
    self-supervised one); ``relative`` (3,) float32 the target's agent pose in the source's
    frame (forward m, left m, yaw rad); ``keypoints`` (1, H, W) bool patch mask and
    ``planes`` (H, W) int64 low-texture superpixel ids (-1 elsewhere), both of the target."""

    def __init__(self, root: str | Path, split: str, rules: PairRules | None = None) -> None:
        self.rules = r = rules or PairRules()
        self.pairs: list[tuple[Path, int, int, np.ndarray]] = []
        for h in _split_houses(root, split):
            steps = h.steps
            for a in range(len(h.frames) - 1):
                b = a + 1
                rel = se2.relative(h.poses[b], h.poses[a])          # a in b's frame
                base = float(np.hypot(rel[0], rel[1]))
                if not (r.min_baseline <= base <= r.max_baseline
                        and abs(np.degrees(rel[2])) <= r.max_turn_deg
                        and 0 < steps[b] - steps[a] <= r.max_step_gap):
                    continue
                fa, fb = int(h.frames[a]), int(h.frames[b])
                self.pairs.append((h.folder, fa, fb, rel.astype(np.float32)))
                self.pairs.append((h.folder, fb, fa, se2.relative(h.poses[a], h.poses[b])
                                   .astype(np.float32)))
        if not self.pairs:
            raise ValueError(f"split {split!r} under {root} has no frame pairs with a baseline "
                             f"of {r.min_baseline}-{r.max_baseline} m; generate it with "
                             "`python -m experiments.make_dataset`")

    def __len__(self) -> int:
        return len(self.pairs)

    def __getitem__(self, i: int) -> dict[str, torch.Tensor]:
        folder, target, source, rel = self.pairs[i]
        t_rgb = read_rgb(folder / "rgb" / frame_name(target))
        s_rgb = read_rgb(folder / "rgb" / frame_name(source))
        depth = np.asarray(read_depth(folder / "depth" / frame_name(target)), np.float32)

        def tensor(im: np.ndarray) -> torch.Tensor:
            return torch.from_numpy(im).permute(2, 0, 1).float() / 255.0

        return {"target": tensor(t_rgb), "source": tensor(s_rgb),
                "depth": torch.from_numpy(depth.reshape(1, *t_rgb.shape[:2])),
                "relative": torch.from_numpy(rel),
                "keypoints": torch.from_numpy(keypoint_patch_mask(t_rgb))[None],
                "planes": torch.from_numpy(planar_superpixels(t_rgb))}
