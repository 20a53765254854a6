"""Fit each mapper's error model (:mod:`agents.map_errors`) on train houses, and check it on
train houses it was not fitted on.

    python -m experiments.fit_map_errors [--mapper indolayout --mapper occant --mapper ans]
        [--num-scenes 16] [--holdout 4] [--frames 1600] [--backend onnxruntime]
        [--out results/map_errors] [--ship]

Frames are those of a navigating agent: the shortest-path follower walks train episodes,
taking a random action in ``--random-prob`` of its steps (as a learned-mapper agent strays),
and every ``--every``-th step's RGB and amodal ground-truth local map are kept. The first
``num_scenes - holdout`` houses fit the models, the last ``holdout`` check them: per mapper
the held-out IoU of its own maps against that of ground truth corrupted by its model
(both against the truth), missed (true occupied called free or unknown) and hallucinated
(true free called occupied) rates by range, and the mean error-blob size that picks
``sigma``. Writes ``fit.json`` (rows, config, code version), ``fit.md`` and ``fit.png``
(truth | mapper | model draw on held-out frames) under ``--out``; ``--ship`` writes the
models to ``agents/weights/map_errors_<mapper>.json``.
"""

from __future__ import annotations

import argparse
import os
from dataclasses import asdict, dataclass, field
from pathlib import Path
from typing import Any

import numpy as np
from tqdm import tqdm

from agents.map_errors import (
    RANGE_EDGES,
    ErrorModel,
    confusion_counts,
    error_blob_size,
    error_model_path,
    range_bins,
)
from pointnav_env.png import write_figure
from pointnav_env.provenance import provenance, write_atomic, write_json

SIGMAS = (0.0, 1.0, 2.0, 4.0, 8.0, 16.0)


@dataclass
class FitConfig:
    mappers: list[str] = field(default_factory=lambda: ["indolayout", "occant", "ans"])
    split: str = "train"
    num_scenes: int = 16
    holdout: int = 4
    frames: int = 1600
    every: int = 2
    random_prob: float = 0.15
    max_steps: int = 200
    backend: str = "onnxruntime"
    seed: int = 0
    out: str = "results/map_errors"
    ship: bool = False


def walk_frames(cfg: FitConfig) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """(N, H, W, 3) uint8 RGB, (N, 128, 128) uint8 true local maps and (N,) int house index
    of frames along perturbed follower walks of the split's first ``num_scenes`` houses,
    ``frames`` in all, spread evenly over the houses."""
    import gymnasium as gym

    import pointnav_env  # noqa: F401
    from pointnav_env.follower import ShortestPathFollower
    from pointnav_env.measures import STOP
    from pointnav_env.scene_sets import split_scene_ids

    env = gym.make("IndoPointNav-v0", split=cfg.split, num_scenes=cfg.num_scenes,
                   sensors=("rgb", "local_map"), disable_env_checker=True)
    scenes = split_scene_ids(cfg.split, cfg.num_scenes, "v1")
    rng = np.random.default_rng(cfg.seed)
    per_house = -(-cfg.frames // cfg.num_scenes)
    rgb, truth, house = [], [], []
    counts: dict[str, int] = {}
    with tqdm(total=cfg.frames, desc="frames", dynamic_ncols=True) as bar:
        for _ in range(cfg.frames * 4):  # episodes; a house stops taking frames when full
            if len(rgb) >= cfg.frames:
                break
            obs, _ = env.reset(seed=cfg.seed if not rgb else None)
            scene = env.unwrapped.episode.scene_id
            if counts.get(scene, 0) >= per_house:
                continue
            follower = ShortestPathFollower(env)
            for t in range(cfg.max_steps):
                if t % cfg.every == 0 and counts.get(scene, 0) < per_house:
                    rgb.append(np.array(obs["rgb"]))
                    truth.append(np.array(obs["local_map"]))
                    house.append(scenes.index(scene))
                    counts[scene] = counts.get(scene, 0) + 1
                    bar.update(1)
                action = follower.act()
                if rng.random() < cfg.random_prob:
                    action = int(rng.choice([1, 2, 3]))
                if action == STOP:
                    break
                obs, _, term, trunc, _ = env.step(action)
                if term or trunc:
                    break
    env.close()
    return np.stack(rgb), np.stack(truth), np.array(house)


def predictions(name: str, rgb: np.ndarray, backend: str) -> np.ndarray:
    """(N, 128, 128) uint8 argmax classes of a mapper on the frames."""
    from agents.mappers import make_mapper

    mapper = make_mapper(name, backend=backend)
    return np.stack([np.asarray(mapper.predict({"rgb": f})).argmax(0).astype(np.uint8)
                     for f in tqdm(rgb, desc=f"{name} maps", dynamic_ncols=True)])


def iou(truth: np.ndarray, pred: np.ndarray) -> dict[str, float]:
    """Occupied, free and mean IoU (pooled over the frames)."""
    out = {}
    for k, cls in (("occupied", 1), ("free", 2)):
        t, p = truth == cls, pred == cls
        out[f"iou_{k}"] = float((t & p).sum() / max((t | p).sum(), 1))
    out["iou_mean"] = (out["iou_occupied"] + out["iou_free"]) / 2
    return out


def error_rates(truth: np.ndarray, pred: np.ndarray) -> dict[str, list[float]]:
    """Per range bin: missed (true occupied not called occupied) and hallucinated (true
    free called occupied) shares."""
    rng_bin = range_bins(truth.shape[-1])
    missed, halluc = [], []
    for b in range(len(RANGE_EDGES) - 1):
        sel = np.broadcast_to(rng_bin == b, truth.shape)
        occ, free = sel & (truth == 1), sel & (truth == 2)
        missed.append(round(float((pred[occ] != 1).mean()) if occ.any() else float("nan"), 4))
        halluc.append(round(float((pred[free] == 1).mean()) if free.any() else float("nan"),
                            4))
    return {"missed_by_range": missed, "hallucinated_by_range": halluc}


def blob_size(truth: np.ndarray, pred: np.ndarray) -> float:
    cells, blobs = error_blob_size(truth, pred)
    return cells / max(blobs, 1)


def fit_one(name: str, truth: np.ndarray, pred: np.ndarray, fit: np.ndarray,
            cfg: FitConfig) -> tuple[ErrorModel, dict[str, Any]]:
    """The mapper's model (sigma chosen on the fitting houses) and its held-out check."""
    counts = confusion_counts(truth[fit], pred[fit])
    target = blob_size(truth[fit], pred[fit])
    rng = np.random.default_rng(cfg.seed)
    sizes = {}
    for sigma in SIGMAS:
        model = ErrorModel.from_counts(counts, sigma=sigma)
        sizes[sigma] = blob_size(truth[fit], np.stack([model.corrupt(t, rng)
                                                        for t in truth[fit]]))
    sigma = min(SIGMAS, key=lambda b: abs(sizes[b] - target))
    model = ErrorModel.from_counts(counts, sigma=sigma, meta={
        "mapper": name, "fit_frames": int(fit.sum()), "split": cfg.split,
        "num_scenes": cfg.num_scenes - cfg.holdout, "backend": cfg.backend,
        "blob_size_mapper": round(target, 2),
        "blob_size_by_sigma": {str(k): round(v, 2) for k, v in sizes.items()}})
    held = ~fit
    drawn = np.stack([model.corrupt(t, rng) for t in truth[held]])
    row = {"mapper": name, "sigma": sigma, "fit_frames": int(fit.sum()),
           "heldout_frames": int(held.sum()),
           "mapper_heldout": {**iou(truth[held], pred[held]),
                              **error_rates(truth[held], pred[held]),
                              "blob_size": round(blob_size(truth[held], pred[held]), 2)},
           "model_heldout": {**iou(truth[held], drawn), **error_rates(truth[held], drawn),
                             "blob_size": round(blob_size(truth[held], drawn), 2)},
           "blob_size_fit": round(target, 2),
           "blob_size_by_sigma": {str(k): round(v, 2) for k, v in sizes.items()}}
    model.meta["heldout"] = {k: row[k] for k in ("mapper_heldout", "model_heldout")}
    return model, row


def run(cfg: FitConfig) -> list[dict[str, Any]]:
    import torch

    torch.set_num_threads(1)
    if not 0 < cfg.holdout < cfg.num_scenes:
        raise ValueError(f"--holdout must be in [1, num_scenes - 1], got {cfg.holdout}")
    rgb, truth, house = walk_frames(cfg)
    fit = house < cfg.num_scenes - cfg.holdout
    if fit.all() or not fit.any():
        raise RuntimeError("the walk did not reach both fitting and held-out houses; raise "
                           "--frames or --num-scenes")
    out = Path(cfg.out)
    out.mkdir(parents=True, exist_ok=True)
    prov = provenance(asdict(cfg))  # before anything is shipped into the tree
    rows, examples, models = [], {}, {}
    for name in cfg.mappers:
        pred = predictions(name, rgb, cfg.backend)
        model, row = fit_one(name, truth, pred, fit, cfg)
        model.meta["provenance"] = prov
        model.save(out / f"map_errors_{name}.json")
        rows.append(row)
        models[name] = model
        held = np.flatnonzero(~fit)[:: max(1, (~fit).sum() // 4)][:4]
        examples[name] = (truth[held], pred[held],
                          np.stack([model.corrupt(t, np.random.default_rng(1))
                                    for t in truth[held]]))
    md = markdown(rows, cfg)
    write_atomic(out / "fit.md", md)
    figure(examples, out / "fit.png")
    write_json(out / "fit.json", {"rows": rows, "provenance": prov})
    if cfg.ship:  # last: the tree is clean while everything above records its provenance
        for name, model in models.items():
            model.save(error_model_path(name))
    print(md)
    return rows


def markdown(rows: list[dict[str, Any]], cfg: FitConfig) -> str:
    lines = [f"# Mapper error models ({cfg.split} houses: {cfg.num_scenes - cfg.holdout} "
             f"fit, {cfg.holdout} held out)", "",
             "| mapper | sigma | maps | IoU occ | IoU free | mIoU | missed occ (0-1 m) | "
             "hallucinated occ (0-1 m) | error blob (cells) |", "|---|---|---|---|---|---|---|"
             "---|---|"]
    for r in rows:
        for kind in ("mapper", "model"):
            h = r[f"{kind}_heldout"]
            near_m = np.nanmean(h["missed_by_range"][:2])
            near_h = np.nanmean(h["hallucinated_by_range"][:2])
            lines.append(f"| {r['mapper']} | {r['sigma']:g} | {kind} | {h['iou_occupied']:.3f} | "
                         f"{h['iou_free']:.3f} | {h['iou_mean']:.3f} | {near_m:.3f} | "
                         f"{near_h:.3f} | {h['blob_size']:.1f} |")
    lines += ["", "'mapper': the mapper's own maps on the held-out houses' frames; 'model': "
              "the ground truth of the same frames corrupted by the model fitted on the "
              "other houses. Both scored against the truth."]
    return "\n".join(lines) + "\n"


def figure(examples: dict[str, tuple[np.ndarray, np.ndarray, np.ndarray]], path: Path) -> None:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    n = len(next(iter(examples.values()))[0])
    fig, axes = plt.subplots(len(examples) * 3, n, figsize=(1.8 * n, 1.9 * 3 * len(examples)),
                             squeeze=False)
    for i, (name, (truth, pred, drawn)) in enumerate(examples.items()):
        for j, (maps, label) in enumerate([(truth, "truth"), (pred, name),
                                           (drawn, f"{name} model")]):
            for k in range(n):
                ax = axes[3 * i + j, k]
                ax.imshow(maps[k], cmap="gray", vmin=0, vmax=2, interpolation="nearest")
                ax.set_axis_off()
                if k == 0:
                    ax.set_title(label, fontsize=7, loc="left")
    fig.tight_layout()
    write_figure(fig, path, dpi=80)
    plt.close(fig)


def main(argv: list[str] | None = None) -> int:
    os.environ.setdefault("PYOPENGL_PLATFORM", "egl")
    d = FitConfig()
    p = argparse.ArgumentParser(prog="python -m experiments.fit_map_errors",
                                description=__doc__.split("\n")[0])
    p.add_argument("--mapper", action="append", default=None)
    for name in ("split", "backend", "out"):
        p.add_argument(f"--{name}", default=getattr(d, name))
    for name in ("num_scenes", "holdout", "frames", "every", "max_steps", "seed"):
        p.add_argument("--" + name.replace("_", "-"), type=int, default=getattr(d, name))
    p.add_argument("--random-prob", type=float, default=d.random_prob)
    p.add_argument("--ship", action="store_true", help="write agents/weights/map_errors_*.json")
    a = vars(p.parse_args(argv))
    a["mappers"] = a.pop("mapper") or d.mappers
    run(FitConfig(**a))
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
