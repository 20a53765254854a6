"""Mapping along dataset trajectories (the thesis' Fig. 6.3).

    python -m experiments.mapping --mapper indolayout [--mapper occant ...] --houses 3

For each of ``--houses`` houses of ``--split`` (main/val by default), every recorded frame's
local map is predicted by the mapper and registered with the ground-truth pose into a global
map (moving average above a confidence threshold, :mod:`agents.global_map`). The reference is
the same registration of the ground-truth amodal labels along the same trajectory. Scores:
IoU of occupied and free (and their mean) over the cells either map explored, and the
explored-area IoU. Writes ``mapping.md/.csv/.json`` and one PNG per house and mapper:
prediction | ground truth | agreement (green: agree, red: wrong class, grey: explored by one).
"""

from __future__ import annotations

import argparse
import os
import sys
from pathlib import Path
from typing import Any

import cv2
import numpy as np
from tqdm import tqdm

from agents.global_map import (
    GlobalMapConfig,
    explored_cells,
    global_grid,
    obstacle_mask,
    probs_to_channels,
    register,
)
from agents.mappers import make_mapper, one_hot
from experiments.report import write_table
from indolayout.data.dataset import IndoSceneDataset
from indolayout.metrics import LayoutMetrics
from pointnav_env.conventions import FREE, OCCUPIED, UNKNOWN
from pointnav_env.png import write_image
from pointnav_env.sensors import pose_in_start_frame

COLOURS = {"unknown": (200, 200, 200), "occupied": (50, 50, 50), "free": (245, 245, 240)}


def map_classes(global_map: np.ndarray, threshold: float = GlobalMapConfig.threshold
                ) -> np.ndarray:
    """(2, H, W) channels -> (H, W) classes by the agent's own rule (:mod:`agents.global_map`):
    free where :func:`explored_cells`, occupied where :func:`obstacle_mask`, unknown elsewhere."""
    out = np.full(global_map.shape[1:], UNKNOWN, np.uint8)
    out[explored_cells(global_map, threshold)] = FREE
    out[obstacle_mask(global_map, threshold)] = OCCUPIED
    return out


def map_scores(pred: np.ndarray, truth: np.ndarray) -> dict[str, float]:
    """(H, W) class maps -> the layout metrics (:class:`indolayout.metrics.LayoutMetrics`:
    IoU, F1, boundary IoU per class; unknown cells belong to neither class) and the
    explored-area IoU."""
    metrics = LayoutMetrics()
    metrics.update(pred, truth)
    out = {k: v for k, v in metrics.compute().items() if k != "samples"}
    known = (pred > 0) | (truth > 0)
    out["iou_explored"] = float(((pred > 0) & (truth > 0)).sum() / max(known.sum(), 1))
    return out


def picture(pred: np.ndarray, truth: np.ndarray, trajectory: np.ndarray, grid) -> np.ndarray:
    """(H, 3W, 3) uint8 RGB: prediction | ground truth | agreement, cropped to the
    explored area, with the trajectory in blue."""
    known = (pred > 0) | (truth > 0)
    rows, cols = np.nonzero(known)
    r0, r1 = max(rows.min() - 5, 0), rows.max() + 6
    c0, c1 = max(cols.min() - 5, 0), cols.max() + 6

    def paint(classes: np.ndarray) -> np.ndarray:
        img = np.full(classes.shape + (3,), COLOURS["unknown"], np.uint8)
        img[classes == 1], img[classes == 2] = COLOURS["occupied"], COLOURS["free"]
        return img

    agree = np.full(pred.shape + (3,), 255, np.uint8)
    agree[known] = (170, 170, 170)
    both = (pred > 0) & (truth > 0)
    agree[both & (pred == truth)] = (60, 170, 60)
    agree[both & (pred != truth)] = (210, 50, 50)
    panels = [paint(pred), paint(truth), agree]
    cells = grid.world_to_cell(trajectory)
    out = []
    for img in panels:
        img = np.ascontiguousarray(img[r0:r1, c0:c1])
        pts = (cells[:, ::-1] - [c0, r0]).astype(np.int32)
        cv2.polylines(img, [pts], False, (40, 90, 230), 1)
        out.append(cv2.resize(img, None, fx=3, fy=3, interpolation=cv2.INTER_NEAREST))
    return np.concatenate(out, 1)


def map_house(mapper, ds: IndoSceneDataset, indices: list[int], cfg: GlobalMapConfig
              ) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """(predicted classes, true classes, start-frame trajectory (T, 2)) of one house."""
    n = cfg.size
    pred_map, true_map = np.zeros((2, n, n), np.float32), np.zeros((2, n, n), np.float32)
    start = None
    traj = []
    for i in indices:
        item = ds[i]
        x, y, yaw = (float(v) for v in item["pose"])
        start = start or (x, y, yaw)
        pose = tuple(float(v) for v in pose_in_start_frame(x, y, yaw, start))
        traj.append(pose[:2])
        rgb = (item["rgb"].permute(1, 2, 0).numpy() * 255).round().astype(np.uint8)
        obs = {"rgb": rgb, "depth": item["depth"][0].numpy(),
               "local_map": item["layout"].numpy().astype(np.uint8)}
        pred_map = register(pred_map, probs_to_channels(mapper.predict(obs)), pose, cfg)
        true_map = register(true_map, probs_to_channels(one_hot(obs["local_map"])), pose, cfg)
    return (map_classes(pred_map, cfg.threshold), map_classes(true_map, cfg.threshold),
            np.array(traj))


def main(argv: list[str] | None = None) -> int:
    os.environ.setdefault("PYOPENGL_PLATFORM", "egl")
    p = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    p.add_argument("--mapper", action="append", default=None)
    p.add_argument("--data", default="data/indoscene")
    p.add_argument("--split", default="main/val")
    p.add_argument("--houses", type=int, default=3)
    p.add_argument("--frames", type=int, default=250, help="frames per house (in order)")
    p.add_argument("--threshold", type=float, default=GlobalMapConfig.threshold,
                   help="P(explored) to update a cell and to count it explored / occupied")
    p.add_argument("--out", default="results/mapping")
    a = p.parse_args(argv)
    mappers = a.mapper or ["indolayout"]
    cfg = GlobalMapConfig(threshold=a.threshold)
    grid = global_grid(cfg)
    try:
        ds = IndoSceneDataset(a.data, a.split, with_depth=True)
        built = {m: make_mapper(m) for m in mappers}
    except (ValueError, KeyError, FileNotFoundError) as e:
        print(f"error: {e}", file=sys.stderr)
        return 2
    starts = np.cumsum([0] + [len(h.frames) for h in ds.houses])
    rows: list[dict[str, Any]] = []
    for h, house in enumerate(tqdm(ds.houses[: a.houses], desc="houses")):
        idx = list(range(int(starts[h]), int(min(starts[h + 1], starts[h] + a.frames))))
        for name, mapper in built.items():
            pred, truth, traj = map_house(mapper, ds, idx, cfg)
            rows.append({"house": house.name, "mapper": name, "frames": len(idx),
                         **map_scores(pred, truth)})
            img = picture(pred, truth, traj, grid)
            Path(a.out).mkdir(parents=True, exist_ok=True)
            write_image(img, Path(a.out) / f"{house.name}_{name}.png")
    for name in mappers:
        mine = [r for r in rows if r["mapper"] == name]
        rows.append({"house": "mean", "mapper": name, "frames": sum(r["frames"] for r in mine),
                     **{k: float(np.mean([r[k] for r in mine])) for k in
                        ("iou_occupied", "iou_free", "iou_mean", "iou_explored")}})
    cols = ["house", "mapper", "frames", "iou_occupied", "iou_free", "iou_mean", "iou_explored"]
    write_table(a.out, "mapping", rows, cols, {**vars(a), "mappers": mappers},
                f"Global maps registered along {a.split} trajectories vs the ground truth, in %",
                percent=cols[3:], notes="Ground-truth poses; moving-average aggregation above "
                f"P(explored) > {a.threshold} (and P(occupied) > {a.threshold} for an obstacle, "
                "the agent's rule); the reference registers the true amodal labels "
                "along the same trajectory. PNGs: prediction | truth | agreement.")
    print((Path(a.out) / "mapping.md").read_text())
    return 0


if __name__ == "__main__":
    sys.exit(main())
