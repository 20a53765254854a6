"""The thesis' Table 4.1: monocular depth from one RGB frame, on our val splits.

    python -m experiments.depth_table
    python -m experiments.depth_table --model self=runs/depth_self/last.pt --max-frames 300

Rows: the thesis' P^2 Net numbers (its simulator data, and NYUv2 as published), then each of
our depth networks on each split, raw and median-scaled (the custom for self-supervised
models). Metrics (``indolayout.depth.metrics``): a1 / a2 / a3, abs_rel, rmse (m) over pixels
with a reading in [0.1, 10] m. Writes ``results/depth/table41.{md,csv,json}`` and
``results/depth/examples.png`` (RGB, ground truth, each model's prediction).
"""

from __future__ import annotations

import argparse
import sys
from pathlib import Path
from typing import Any

import numpy as np
import torch

from experiments.report import write_table
from indolayout.depth.metrics import METRICS
from indolayout.depth.pairs import DepthFrames
from indolayout.depth.train import evaluate_depth
from pointnav_env.png import write_figure

THESIS_ROWS = [
    {"model": "P^2 Net, thesis (its simulator data)", "split": "thesis", "scaling": "-",
     "a1": 0.356, "a2": 0.624, "a3": 0.808, "abs_rel": 0.369, "rmse": 7.202},
    {"model": "P^2 Net, published (NYUv2)", "split": "NYUv2", "scaling": "median",
     "a1": 0.758, "a2": 0.945, "a3": 0.985, "abs_rel": 0.166, "rmse": 0.612},
]
DEFAULT_MODELS = ("self-supervised=depth_rgb", "supervised=depth_rgb_supervised")


def shipped_defaults() -> list[str]:
    """The entries of ``DEFAULT_MODELS`` whose weights are shipped (a note names the rest)."""
    from indolayout.weights import read_manifest

    shipped = read_manifest()
    have = [m for m in DEFAULT_MODELS if m.split("=", 1)[1] in shipped]
    for m in DEFAULT_MODELS:
        if m not in have:
            print(f"note: {m.split('=', 1)[1]} is not shipped; left out (train it with "
                  "`python -m experiments.train_depth --ship NAME`)", file=sys.stderr)
    return have


def _load(source: str) -> torch.nn.Module:
    from indolayout.weights import resolve_checkpoint

    model, _ = resolve_checkpoint(source, expect="depth_rgb")
    return model.eval()


def examples_png(models: dict[str, torch.nn.Module], frames: DepthFrames, path: Path,
                 count: int = 6, max_depth: float = 6.0) -> Path:
    """A grid, one column per frame: RGB, ground truth, then each model's depth (same colour
    scale, 0-``max_depth`` m; black: no reading)."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    picks = np.linspace(0, len(frames) - 1, count).round().astype(int)
    rows = ["RGB", "ground truth", *models]
    fig, axes = plt.subplots(len(rows), count, figsize=(2.0 * count, 2.0 * len(rows)))
    for j, i in enumerate(picks):
        item = frames[int(i)]
        rgb = item["rgb"][None]
        images = [item["rgb"].permute(1, 2, 0).numpy(), item["depth"][0].numpy()]
        with torch.no_grad():
            images += [m.predict_depth(rgb)[0, 0].numpy() for m in models.values()]
        for r, (name, im) in enumerate(zip(rows, images, strict=False)):
            ax = axes[r, j]
            if r == 0:
                ax.imshow(im)
            else:
                ax.imshow(np.ma.masked_where(im <= 0, im), cmap="magma_r", vmin=0,
                          vmax=max_depth)
            ax.set_xticks([])
            ax.set_yticks([])
            if j == 0:
                ax.set_ylabel(name, fontsize=8)
    fig.suptitle(f"depth from one RGB frame (colour: 0-{max_depth:g} m)", fontsize=9)
    fig.tight_layout()
    path.parent.mkdir(parents=True, exist_ok=True)
    write_figure(fig, path, dpi=90)
    plt.close(fig)
    return path


def main(argv: list[str] | None = None) -> int:
    p = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    p.add_argument("--model", action="append", default=None, metavar="LABEL=SOURCE",
                   help="a depth network: a shipped name or a checkpoint path (repeatable; "
                        f"default: {', '.join(DEFAULT_MODELS)})")
    p.add_argument("--data", default="data/indoscene")
    p.add_argument("--splits", default="main/val,nav/val")
    p.add_argument("--max-frames", type=int, default=500, help="per split, spread over houses")
    p.add_argument("--threads", type=int, default=2)
    p.add_argument("--out", default="results/depth")
    a = p.parse_args(argv)
    torch.set_num_threads(a.threads)
    try:
        specs = [m.split("=", 1) for m in (a.model or shipped_defaults())]
        if not specs:
            raise ValueError("no depth network is shipped; train one with `python -m "
                             "experiments.train_depth --ship depth_rgb` or pass --model")
        if any(len(s) != 2 for s in specs):
            raise ValueError("--model takes LABEL=SOURCE, e.g. self=runs/depth_self/last.pt")
        models = {label: _load(src) for label, src in specs}
        splits = {s: DepthFrames(a.data, s, max_frames=a.max_frames) for s in a.splits.split(",")}
    except (ValueError, KeyError, FileNotFoundError) as e:
        print(f"error: {e}", file=sys.stderr)
        return 2
    rows: list[dict[str, Any]] = list(THESIS_ROWS)
    for split, frames in splits.items():
        for label, model in models.items():
            res = evaluate_depth(model, frames)
            for scaling, key in (("none", "raw"), ("median", "median_scaled")):
                m = res[key]
                rows.append({"model": label, "split": split, "scaling": scaling,
                             **{k: m[k] for k in METRICS}, "frames": len(frames),
                             "median_scale": m.get("median_scale", float("nan"))})
    out = Path(a.out)
    png = examples_png(models, next(iter(splits.values())), out / "examples.png")
    config = {"models": dict(specs), "splits": list(splits), "max_frames": a.max_frames,
              "data": a.data, "depth_range_m": [0.1, 10.0]}
    write_table(out, "table41", rows, ["model", "split", "scaling", *METRICS],
                config, "Monocular depth from RGB (Table 4.1)",
                ["model", "split", "scaling", "a1", "a2", "a3", "abs_rel", "rmse (m)"],
                notes=(f"Ours: up to {a.max_frames} frames per split, spread over its houses; "
                       "pixels with a reading in 0.1-10 m; predictions clamped to that range. "
                       "Median scaling multiplies each prediction by median(gt) / "
                       "median(pred). The thesis' first row is on its own simulator data, not "
                       f"ours. Examples: {png.name}."),
                extra={"rows_full": rows})
    print((out / "table41.md").read_text())
    return 0


if __name__ == "__main__":
    sys.exit(main())
