"""The picture of :mod:`experiments.saliency` (like the thesis' Fig. 6.1): one row per frame;
RGB with the occupied surface outlined, the amodal truth, each model's GradCAM on the
occupied and the free output over the image, and IndoLayout's attention for the query token
(white square) that lies most on the occupied surface."""

from __future__ import annotations

from pathlib import Path
from typing import Any

import numpy as np

from pointnav_env.conventions import FREE, OCCUPIED
from pointnav_env.png import write_figure


def pick_frames(drawn: dict[str, Any], count: int) -> list[int]:
    """The first ``count`` frames of the batch that show both surfaces."""
    s = drawn["surfaces"]
    both = [i for i in range(len(s.occupied)) if s.occupied[i].any() and s.floor[i].any()]
    return (both or list(range(len(s.occupied))))[:count]


def _overlay(ax, rgb: np.ndarray, heat: np.ndarray, title: str) -> None:
    ax.imshow(rgb)
    top = heat.max()
    ax.imshow(heat / top if top > 0 else heat, cmap="jet", alpha=0.5, vmin=0, vmax=1)
    ax.set_title(title, fontsize=7)


def _attention_panel(ax, drawn: dict[str, Any], i: int) -> None:
    attn, shares, rgb = drawn["attention"][i], drawn["token_shares"][i], drawn["rgb"][i]
    grid = int(round(len(shares) ** 0.5))
    query = int(np.argmax(shares))
    heat = np.kron(attn[query].reshape(grid, grid), np.ones((rgb.shape[0] // grid,) * 2))
    _overlay(ax, rgb, heat, "IndoLayout attention")
    patch = rgb.shape[0] // grid
    r, c = divmod(query, grid)
    ax.add_patch(_square(c * patch, r * patch, patch))


def _square(x: float, y: float, side: float):
    from matplotlib.patches import Rectangle

    return Rectangle((x - 0.5, y - 0.5), side, side, fill=False, edgecolor="white", lw=1.5)


def draw(drawn: dict[str, Any], models: tuple[str, ...], count: int, path: Path) -> None:
    """Write the figure to ``path`` (PNG)."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    rows = pick_frames(drawn, count)
    cols = 2 + 2 * len(models) + ("attention" in drawn)
    fig, axes = plt.subplots(len(rows), cols, figsize=(1.7 * cols, 1.8 * len(rows)),
                             squeeze=False)
    for ax_row, i in zip(axes, rows, strict=True):
        rgb = drawn["rgb"][i]
        ax_row[0].imshow(rgb)
        ax_row[0].contour(drawn["surfaces"].occupied[i], levels=[0.5], colors="red",
                          linewidths=0.6)
        ax_row[0].set_title("RGB, occupied surface", fontsize=7)
        ax_row[1].imshow(drawn["layout"][i], cmap="gray", vmin=0, vmax=2,
                         interpolation="nearest")
        ax_row[1].set_title("amodal truth", fontsize=7)
        for k, name in enumerate(models):
            for j, (target, label) in enumerate(((OCCUPIED, "occ"), (FREE, "free"))):
                _overlay(ax_row[2 + 2 * k + j], rgb, drawn[name][target][i], f"{name} {label}")
        if "attention" in drawn:
            _attention_panel(ax_row[-1], drawn, i)
        for ax in ax_row:
            ax.set_axis_off()
    fig.tight_layout()
    write_figure(fig, path, dpi=72)
    plt.close(fig)
