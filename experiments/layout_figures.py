"""The measurements behind the timing table and the qualitative figure of
:mod:`experiments.layout_tables`."""

from __future__ import annotations

import time
from collections.abc import Sequence
from pathlib import Path
from typing import Any

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt
import numpy as np
import torch

from indolayout.checkpoints import load_checkpoint
from indolayout.data.dataset import IndoSceneDataset
from indolayout.data.stats import colourize
from indolayout.evaluate import spread_subset
from indolayout.inference import autocast, forward_logits, predict, projection_from_classes
from indolayout.models import build_model, get_spec
from pointnav_env.png import write_figure


def _params(model: torch.nn.Module) -> int:
    return sum(p.numel() for p in model.parameters())


def timing_rows(models: Sequence[str], sizes: Sequence[int], repeats: int = 30,
                warmup: int = 3) -> list[dict[str, Any]]:
    """Median batch-1 forward time of each model at each input size, in fp32 and in bf16
    autocast with channels_last (CPU) / fp16 (CUDA). The models take turns within every
    round, so slow phases of a noisy machine hit them alike. Weights are random: speed does
    not depend on them."""
    device = torch.device("cuda" if torch.cuda.is_available() else "cpu")
    rows = []
    for size in sizes:
        nets = {m: build_model(m, input_size=size).eval().to(device) for m in models}
        rgb = torch.rand(1, 3, size, size, device=device)
        proj = torch.rand(1, 2, 128, 128, device=device).round()
        for mode in ("fp32", "bf16"):
            x = rgb.contiguous(memory_format=torch.channels_last) if mode == "bf16" else rgb
            if mode == "bf16":
                nets = {m: n.to(memory_format=torch.channels_last) for m, n in nets.items()}
            times = {m: [] for m in models}
            for r in range(warmup + repeats):
                for m, net in nets.items():
                    t0 = time.perf_counter()
                    with torch.no_grad(), autocast(device, mode == "bf16"):
                        forward_logits(m, net, x, proj)
                    if device.type == "cuda":
                        torch.cuda.synchronize()
                    if r >= warmup:
                        times[m].append(time.perf_counter() - t0)
            for m in models:
                ms = 1000 * float(np.median(times[m]))
                rows.append({"model": m, "params_m": round(_params(nets[m]) / 1e6, 2),
                             "input": size, "mode": mode, "median_ms": round(ms, 2),
                             "fps": round(1000 / ms, 1), "device": str(device)})
    return rows


def qualitative_grid(checkpoints: dict[str, Path], data: str, split: str, path: Path,
                     num: int = 6, labels: dict[str, str] | None = None) -> Path:
    """A PNG with one row per sample (spread over ``split``): RGB | amodal ground truth |
    each model's predicted classes (grey unknown, dark occupied, light free)."""
    loaded = {name: load_checkpoint(p) for name, p in checkpoints.items()}
    size = next(iter(loaded.values()))[0].config.input_size
    ds = IndoSceneDataset(data, split, image_size=size)
    idx = spread_subset(len(ds), num)
    cols = 2 + len(loaded)
    fig, axes = plt.subplots(len(idx), cols, figsize=(2.0 * cols, 2.0 * len(idx)), squeeze=False)
    for row, i in enumerate(idx):
        item = ds[i]
        panels = [item["rgb"].permute(1, 2, 0).numpy(), colourize(item["layout"].numpy())]
        for name, (model, _) in loaded.items():
            proj = (projection_from_classes(item["visible"][None])
                    if get_spec(name).needs_depth else None)
            _, classes = predict(name, model, item["rgb"][None], proj)
            panels.append(colourize(classes[0].numpy()))
        titles = ["RGB", "ground truth", *[(labels or {}).get(n, n) for n in loaded]]
        for col, (img, title) in enumerate(zip(panels, titles, strict=False)):
            ax = axes[row, col]
            ax.imshow(img, interpolation="nearest")
            ax.set_xticks([])
            ax.set_yticks([])
            if row == 0:
                ax.set_title(title, fontsize=8)
    fig.tight_layout()
    path.parent.mkdir(parents=True, exist_ok=True)
    write_figure(fig, path, dpi=110)
    plt.close(fig)
    return path
