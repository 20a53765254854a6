"""Fig. 6.1: where the layout models look. GradCAM on the occupied and free outputs of
IndoLayout, ANS RGB and OccAnt RGB, IndoLayout's self-attention, over the same dataset frames,
and the numbers that test "the models attend to the surfaces that carry the labels".

    python -m experiments.saliency [--models indolayout,ans,occant] [--split main/val]
        [--checkpoint NAME=PATH ...] [--max-samples 200] [--level 1] [--out results/saliency]

Per model and output (occupied, free): the focus ratio of its GradCAM on the surface that
carries that output's labels (occupied: pixels on obstacles 0.2-1.5 m high over occupied
cells; free: floor pixels over free cells; :mod:`indolayout.saliency`), its mean over frames
with a bootstrap 95 % interval, and the share of frames above 1. For IndoLayout's attention:
the attention of tokens whose patch is at least half occupied surface on such tokens, over
their share (1: no preference). Frames: ``--max-samples`` spread evenly over the split.
Writes ``saliency.json`` (per-frame values, config, code version, machine),
``saliency.md`` and ``saliency.png`` under ``--out``.
"""

from __future__ import annotations

import argparse
import os
from dataclasses import asdict, dataclass, field
from pathlib import Path
from typing import Any

import numpy as np
import torch
from tqdm import tqdm

from experiments.cli import add_model_args, models_from_args
from experiments.pointnav_stats import bootstrap_ci
from pointnav_env.provenance import provenance, write_atomic, write_json

TOKEN_SURFACE_SHARE = 0.5  # a token is "on the surface" when this much of its patch is


@dataclass
class SaliencyConfig:
    models: tuple[str, ...] = ("indolayout", "ans", "occant")
    checkpoints: dict[str, str] = field(default_factory=dict)  # name -> path; else shipped
    data: str = "data/indoscene"
    split: str = "main/val"
    max_samples: int = 200
    level: int = 1
    batch_size: int = 16
    figure_frames: int = 3
    out: str = "results/saliency"


def load_models(cfg: SaliencyConfig) -> dict[str, torch.nn.Module]:
    from indolayout.weights import resolve_checkpoint

    models = {}
    for name in cfg.models:
        model, blob = resolve_checkpoint(cfg.checkpoints.get(name, name), expect=name)
        models[name] = model.eval()
    return models


def batches(cfg: SaliencyConfig, input_size: int) -> tuple[Any, list[np.ndarray]]:
    from indolayout.data.dataset import IndoSceneDataset
    from indolayout.evaluate import spread_subset

    ds = IndoSceneDataset(cfg.data, cfg.split, image_size=input_size, with_depth=True,
                          with_visible=False)
    idx = np.asarray(spread_subset(len(ds), cfg.max_samples), np.int64)
    return ds, [idx[i:i + cfg.batch_size] for i in range(0, len(idx), cfg.batch_size)]


def measure_batch(models: dict[str, torch.nn.Module], items: list[dict[str, Any]],
                  level: int) -> tuple[dict[str, dict[str, np.ndarray]], dict[str, Any]]:
    """Per-frame values of one batch, and the arrays the figure draws."""
    from indolayout import saliency as sal

    rgb = torch.stack([it["rgb"] for it in items])
    depth = np.stack([it["depth"][0].numpy() for it in items])
    layout = np.stack([it["layout"].numpy() for it in items])
    surf = sal.surfaces(depth, layout)
    values: dict[str, dict[str, np.ndarray]] = {}
    drawn: dict[str, Any] = {"rgb": rgb.permute(0, 2, 3, 1).numpy(), "layout": layout,
                             "surfaces": surf}
    for name, model in models.items():
        cams = sal.gradcam(name, model, rgb, tuple(sal.TARGETS.values()), level)
        values[name] = {t: sal.focus_ratio(cams[c], surf.of(c)) for t, c in sal.TARGETS.items()}
        drawn[name] = cams
        if name == "indolayout" and getattr(model, "transformer", None) is not None:
            attn = sal.attention_maps(model, rgb).numpy()
            shares = sal.token_shares(surf.occupied, model.config.grid)
            values[name]["attention"] = sal.attention_focus(attn, shares >= TOKEN_SURFACE_SHARE)
            drawn["attention"], drawn["token_shares"] = attn, shares
    return values, drawn


def summarise(per_frame: list[float]) -> dict[str, float]:
    v = np.asarray(per_frame, float)
    v = v[np.isfinite(v)]
    lo, hi = bootstrap_ci(v)
    return {"mean": float(v.mean()) if len(v) else float("nan"), "lo": lo, "hi": hi,
            "above_1": float((v > 1).mean()) if len(v) else float("nan"), "frames": int(len(v))}


def run(cfg: SaliencyConfig) -> dict[str, Any]:
    torch.set_num_threads(max(1, min(2, os.cpu_count() or 1)))
    models = load_models(cfg)
    size = next(iter(models.values())).config.input_size
    ds, groups = batches(cfg, size)
    per_frame: dict[str, dict[str, list[float]]] = {}
    frames, first_drawn = [], None
    for group in tqdm(groups, desc="saliency", dynamic_ncols=True):
        items = [ds[int(i)] for i in group]
        values, drawn = measure_batch(models, items, cfg.level)
        first_drawn = first_drawn or drawn
        frames += [{"house": it["house"], "frame": it["frame"]} for it in items]
        for name, by_key in values.items():
            for key, v in by_key.items():
                per_frame.setdefault(name, {}).setdefault(key, []).extend(v.tolist())
    rows = {name: {key: summarise(v) for key, v in by_key.items()}
            for name, by_key in per_frame.items()}
    out = Path(cfg.out)
    out.mkdir(parents=True, exist_ok=True)
    md = markdown(rows, cfg, len(frames))
    write_atomic(out / "saliency.md", md)
    from experiments.saliency_figure import draw

    draw(first_drawn, tuple(models), cfg.figure_frames, out / "saliency.png")
    result = {"rows": rows, "per_frame": per_frame, "frames": frames,
              "provenance": provenance(asdict(cfg))}
    write_json(out / "saliency.json", result)
    print(md)
    return result


def markdown(rows: dict[str, dict[str, dict[str, float]]], cfg: SaliencyConfig,
             n_frames: int) -> str:
    lines = [f"# Where the models look ({cfg.split}, {n_frames} frames, GradCAM at encoder "
             f"level {cfg.level})", "",
             "Focus ratio: share of the map on the surface that carries the output's labels, "
             "over that surface's share of the image (1 = no preference); mean over frames "
             "[bootstrap 95 %], share of frames above 1, frames with that surface.", "",
             "| model | map | surface | focus ratio | frames > 1 | frames |",
             "|---|---|---|---|---|---|"]
    surface = {"occupied": "obstacles over occupied cells", "free": "floor over free cells",
               "attention": "occupied-surface tokens (query and key)"}
    for name, by_key in rows.items():
        for key, r in by_key.items():
            what = "self-attention" if key == "attention" else f"GradCAM {key}"
            lines.append(f"| {name} | {what} | {surface[key]} | {r['mean']:.2f} "
                         f"[{r['lo']:.2f}, {r['hi']:.2f}] | {r['above_1']:.2f} | "
                         f"{r['frames']} |")
    return "\n".join(lines) + "\n"


def parse(argv: list[str] | None) -> SaliencyConfig:
    d = SaliencyConfig()
    p = argparse.ArgumentParser(prog="python -m experiments.saliency",
                                description=__doc__.split("\n")[0])
    add_model_args(p, d.models)
    p.add_argument("--data", default=d.data)
    p.add_argument("--split", default=d.split)
    p.add_argument("--max-samples", type=int, default=d.max_samples)
    p.add_argument("--level", type=int, default=d.level, choices=range(4))
    p.add_argument("--batch-size", type=int, default=d.batch_size)
    p.add_argument("--figure-frames", type=int, default=d.figure_frames)
    p.add_argument("--out", default=d.out)
    a = p.parse_args(argv)
    models, checkpoints = models_from_args(p, a)
    return SaliencyConfig(models=models, checkpoints=checkpoints,
                          data=a.data, split=a.split, max_samples=a.max_samples, level=a.level,
                          batch_size=a.batch_size, figure_frames=a.figure_frames, out=a.out)


def main(argv: list[str] | None = None) -> int:
    run(parse(argv))
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
