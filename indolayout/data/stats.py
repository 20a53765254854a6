"""Statistics and pictures of the IndoScene-style dataset, per split folder.

Cell fractions are pooled over all cells of all samples (not averaged per frame):

- ``layout_fraction`` / ``visible_fraction``: share of cells per class (unknown, occupied,
  free) in the amodal and the visible-only label.
- ``amodal_share``: of the cells labelled (not unknown) in ``layout``, the share that is
  UNKNOWN in ``visible`` -- what the amodal label adds beyond what depth sees.
- ``visible_share``: of the cells labelled in ``layout``, the share also labelled in
  ``visible`` (``amodal_share + visible_share = 1``).
- ``visible_outside_layout``: of the cells labelled in ``visible``, the share that is UNKNOWN
  in ``layout`` (should be small: the amodal mask covers what the camera sees).
"""

from __future__ import annotations

import hashlib
import io
from pathlib import Path
from typing import Any

import numpy as np

from pointnav_env.conventions import FREE, MAP_CLASS_NAMES, OCCUPIED, UNKNOWN
from pointnav_env.hashing import file_sha256
from pointnav_env.provenance import write_atomic

from .dataset import IndoSceneDataset, find_split_folders
from pointnav_env.png import write_figure

LABEL_COLOURS: dict[int, tuple[int, int, int]] = {
    UNKNOWN: (64, 64, 64),      # dark grey
    OCCUPIED: (214, 72, 62),    # red-ish
    FREE: (238, 236, 226),      # light
}
"""RGB colours of the map classes, for pictures only (metrics use class indices)."""


def colourize(labels: np.ndarray) -> np.ndarray:
    """(H, W) class indices -> (H, W, 3) uint8 RGB with :data:`LABEL_COLOURS`."""
    lut = np.zeros((256, 3), dtype=np.uint8)
    for cls, colour in LABEL_COLOURS.items():
        lut[cls] = colour
    return lut[np.asarray(labels, dtype=np.uint8)]


def split_stats(dataset: IndoSceneDataset, progress: bool = False) -> dict[str, Any]:
    """Counts and label statistics of ``dataset`` (read from the label PNGs only)."""
    lay = np.zeros(3, dtype=np.int64)
    vis = np.zeros(3, dtype=np.int64)
    both = amodal = vis_only = 0
    indices = range(len(dataset))
    if progress:
        from tqdm import tqdm

        indices = tqdm(indices, desc=f"stats {dataset.root}", unit="sample")
    for i in indices:
        layout, visible = dataset.labels(i)
        lay += np.bincount(layout.ravel(), minlength=3)[:3]
        vis += np.bincount(visible.ravel(), minlength=3)[:3]
        lab, vlab = layout != UNKNOWN, visible != UNKNOWN
        both += int(np.count_nonzero(lab & vlab))
        amodal += int(np.count_nonzero(lab & ~vlab))
        vis_only += int(np.count_nonzero(vlab & ~lab))
    labelled, vis_labelled = both + amodal, both + vis_only
    splits = sorted({h.split for h in dataset.houses})
    return {
        "split": splits[0] if len(splits) == 1 else splits,
        "folders": [str(f) for f in dataset.split_folders],
        "samples": len(dataset),
        "houses": len(dataset.houses),
        "layout_fraction": dict(zip(MAP_CLASS_NAMES, (lay / max(lay.sum(), 1)).tolist())),
        "visible_fraction": dict(zip(MAP_CLASS_NAMES, (vis / max(vis.sum(), 1)).tolist())),
        "amodal_share": amodal / labelled if labelled else 0.0,
        "visible_share": both / labelled if labelled else 0.0,
        "visible_outside_layout": vis_only / vis_labelled if vis_labelled else 0.0,
        "manifest_sha256": {str(f): _sha(f / "manifest.json") for f in dataset.split_folders},
    }


def _sha(path: Path) -> str | None:
    return file_sha256(path) if path.is_file() else None


def dataset_stats(root: str | Path, split: str | None = None, progress: bool = False
                  ) -> list[dict[str, Any]]:
    """:func:`split_stats` of every split folder under ``root`` (see ``find_split_folders``)."""
    return [split_stats(IndoSceneDataset(f), progress=progress)
            for f in find_split_folders(root, split)]


def stats_markdown(stats: list[dict[str, Any]], prov: dict[str, Any]) -> str:
    """A markdown table of :func:`dataset_stats` with a provenance footer."""
    head = ("| split | houses | samples | unknown | occupied | free | amodal share | "
            "visible share | visible outside layout |")
    lines = ["# IndoScene dataset statistics", "",
             "Fractions of all label cells (pooled); amodal share = labelled in `layout` but "
             "unknown in `visible`, over labelled `layout` cells.", "",
             head, "| --- |" + " ---: |" * 8]
    for s in stats:
        f = s["layout_fraction"]
        lines.append(f"| {s['split']} | {s['houses']} | {s['samples']} | {f['unknown']:.3f} | "
                     f"{f['occupied']:.3f} | {f['free']:.3f} | {s['amodal_share']:.3f} | "
                     f"{s['visible_share']:.3f} | {s['visible_outside_layout']:.3f} |")
    lines += ["", "## Provenance", "", f"- command: `{prov.get('command')}`",
              f"- code version: `{prov.get('code_version')}`",
              f"- config: `{prov.get('config')}`"]
    for s in stats:
        for folder, sha in s["manifest_sha256"].items():
            lines.append(f"- manifest {folder}: `{sha or 'none'}`")
    return "\n".join(lines) + "\n"


def sample_grid(dataset: IndoSceneDataset, path: str | Path, num: int = 6,
                title: str | None = None) -> Path:
    """A PNG of ``num`` samples spread over ``dataset``: rows RGB | amodal | visible."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    num = max(1, min(num, len(dataset)))
    picks = np.linspace(0, len(dataset) - 1, num).round().astype(int).tolist()
    fig, axes = plt.subplots(3, num, figsize=(2.0 * num, 6.4), squeeze=False)
    for col, i in enumerate(picks):
        item = dataset[i]
        layout, visible = dataset.labels(i) if "visible" not in item else (
            item["layout"].numpy(), item["visible"].numpy())
        panels = (item["rgb"].permute(1, 2, 0).numpy(), colourize(layout), colourize(visible))
        for row, (img, name) in enumerate(zip(panels, ("RGB", "amodal", "visible"))):
            ax = axes[row][col]
            ax.imshow(img, interpolation="nearest")
            ax.set_xticks([])
            ax.set_yticks([])
            if col == 0:
                ax.set_ylabel(name)
        axes[0][col].set_title(f"{item['house']}\nframe {item['frame']}", fontsize=7)
    if title:
        fig.suptitle(title)
    fig.tight_layout()
    out = write_figure(fig, path, dpi=100)
    plt.close(fig)
    return out
