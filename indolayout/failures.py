"""Kinds of layout error (thesis section 6.7, Fig. 6.4), found in one predicted map against
its amodal truth. All maps are (128, 128) classes {unknown, occupied, free} at 0.025 m, agent
at the bottom-centre; objects are 8-connected components of occupied cells.

* ``merged``: one predicted object covers two truth objects whose gap is at least the agent's
  width (2 x 0.1 m): a passage the map closes. (Gaps narrower than the agent are closed by the
  navigator's inflation anyway and are not counted.)
* ``hallucinated``: a predicted object of at least ``MIN_OBJECT_CELLS`` with no truth occupied
  cell within ``TOLERANCE_CELLS``.
* ``missed_thin``: a truth object thinner than ``THIN_CELLS`` (door leaves, legs, poles) of which
  fewer than half the cells are predicted occupied within ``TOLERANCE_CELLS``.
* ``missed_wall``: the same for a thicker truth object (walls, furniture bodies).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from scipy import ndimage

from pointnav_env.conventions import AGENT_RADIUS, LOCAL_MAP_RESOLUTION, OCCUPIED

KINDS = ("merged", "hallucinated", "missed_thin", "missed_wall")
MIN_OBJECT_CELLS = 16      # 0.01 m^2: smaller specks are noise, not objects
TOLERANCE_CELLS = 2        # 0.05 m: a boundary this close counts as found
THIN_CELLS = 5             # 0.125 m: thickness (twice the largest inscribed radius)
MIN_PASSAGE_M = 2 * AGENT_RADIUS
_EIGHT = np.ones((3, 3), bool)


@dataclass(frozen=True)
class FrameErrors:
    """Counts of each kind of error in one frame, and the occupied IoU."""

    merged: int
    hallucinated: int
    missed_thin: int
    missed_wall: int
    iou_occupied: float

    def kinds(self) -> list[str]:
        return [k for k in KINDS if getattr(self, k) > 0]


def objects(occupied: np.ndarray) -> tuple[np.ndarray, int]:
    """(labels (128, 128) int32 with 0 = none, count) of the 8-connected objects with at
    least ``MIN_OBJECT_CELLS`` cells."""
    labels, n = ndimage.label(occupied, structure=_EIGHT)
    sizes = np.bincount(labels.ravel(), minlength=n + 1)
    keep = sizes >= MIN_OBJECT_CELLS
    keep[0] = False
    relabel = np.zeros(n + 1, np.int32)
    relabel[keep] = np.arange(1, int(keep.sum()) + 1)
    return relabel[labels], int(keep.sum())


def thickness_cells(mask: np.ndarray) -> float:
    """Twice the largest distance (cells) from inside ``mask`` to its outside."""
    return 2.0 * float(ndimage.distance_transform_edt(np.pad(mask, 1)).max())


def _near(mask: np.ndarray) -> np.ndarray:
    return ndimage.binary_dilation(mask, structure=_EIGHT, iterations=TOLERANCE_CELLS)


def count_merged(pred_labels: np.ndarray, n_pred: int, truth_labels: np.ndarray) -> int:
    """Predicted objects that join two truth objects at least ``MIN_PASSAGE_M`` apart."""
    merged = 0
    min_gap = MIN_PASSAGE_M / LOCAL_MAP_RESOLUTION
    for k in range(1, n_pred + 1):
        covered = np.unique(truth_labels[pred_labels == k])
        covered = covered[covered > 0]
        if len(covered) < 2:
            continue
        dist = {t: ndimage.distance_transform_edt(truth_labels != t) for t in covered}
        gaps = [dist[a][truth_labels == b].min() for i, a in enumerate(covered)
                for b in covered[i + 1:]]
        merged += int(any(g >= min_gap for g in gaps))
    return merged


def frame_errors(pred: np.ndarray, truth: np.ndarray) -> FrameErrors:
    """The errors of one predicted map (128, 128) against its truth (128, 128)."""
    p, t = pred == OCCUPIED, truth == OCCUPIED
    p_lab, n_p = objects(p)
    t_lab, n_t = objects(t)
    near_t, near_p = _near(t), _near(p)
    halluc = sum(not near_t[p_lab == k].any() for k in range(1, n_p + 1))
    thin = wall = 0
    for k in range(1, n_t + 1):
        obj = t_lab == k
        if near_p[obj].mean() >= 0.5:
            continue
        if thickness_cells(obj) < THIN_CELLS:
            thin += 1
        else:
            wall += 1
    union = (p | t).sum()
    iou = float((p & t).sum() / union) if union else 1.0
    return FrameErrors(count_merged(p_lab, n_p, t_lab), int(halluc), thin, wall, iou)
