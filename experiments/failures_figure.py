"""The picture of :mod:`experiments.failures` (like the thesis' Fig. 6.4): one row per frame
(a model's worst by occupied IoU): RGB, amodal truth, prediction, and the occupied errors
(red: truth occupied, predicted not; blue: predicted occupied, truth not), titled with the
kinds of error found."""

from __future__ import annotations

from pathlib import Path
from typing import Any

import numpy as np

from pointnav_env.conventions import OCCUPIED
from pointnav_env.png import write_figure


def error_image(pred: np.ndarray, truth: np.ndarray) -> np.ndarray:
    """(128, 128, 3) float RGB: grey where truth is occupied and found, red where missed,
    blue where hallucinated, white elsewhere."""
    p, t = pred == OCCUPIED, truth == OCCUPIED
    img = np.ones((*pred.shape, 3))
    img[p & t] = (0.4, 0.4, 0.4)
    img[t & ~p] = (0.85, 0.1, 0.1)
    img[p & ~t] = (0.1, 0.3, 0.9)
    return img


def draw(ds: Any, idx: list[int], truth: np.ndarray, pred: np.ndarray, errors: list[Any],
         rows: np.ndarray, name: str, path: Path) -> None:
    """Write the figure of frames ``rows`` (positions in ``idx``) to ``path`` (PNG)."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, axes = plt.subplots(len(rows), 4, figsize=(7.2, 1.9 * len(rows)), squeeze=False)
    for ax_row, r in zip(axes, rows, strict=True):
        ax_row[0].imshow(ds[idx[r]]["rgb"].permute(1, 2, 0).numpy())
        ax_row[0].set_title(f"{ds.locate(idx[r])[0].name}", fontsize=7)
        for ax, img, title in ((ax_row[1], truth[r], "amodal truth"),
                               (ax_row[2], pred[r], f"{name}")):
            ax.imshow(img, cmap="gray", vmin=0, vmax=2, interpolation="nearest")
            ax.set_title(title, fontsize=7)
        ax_row[3].imshow(error_image(pred[r], truth[r]), interpolation="nearest")
        e = errors[r]
        ax_row[3].set_title(f"IoU occ {e.iou_occupied:.2f}: {', '.join(e.kinds()) or '-'}",
                            fontsize=6)
        for ax in ax_row:
            ax.set_axis_off()
    fig.tight_layout()
    write_figure(fig, path, dpi=90)
    plt.close(fig)
