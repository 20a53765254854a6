"""Layout metrics (thesis section 5.4), accumulated over a split.

Per class (occupied, free) and their mean:
    IoU = TP / (TP + FP + FN) and F1 = 2 TP / (2 TP + FP + FN), counts summed over all
    cells of all samples; AP, the area under the precision-recall curve of the class
    probability over score thresholds (step-wise, as scikit-learn's average precision),
    from 1000-bin score histograms so that a split of any size fits in memory;
    Boundary IoU (Cheng et al., CVPR 2021): IoU restricted to the cells within ``d`` cells
    of each mask's contour (``d`` = 2 % of the map diagonal, 4 cells at 128 x 128).
SSIM (scikit-image) between the predicted and true class maps scaled to [0, 1], averaged
over samples.

Inputs are class indices {0 unknown, 1 occupied, 2 free} and, for AP, per-class
probabilities; colours never enter.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import cv2
import numpy as np
from skimage.metrics import structural_similarity

CLASSES = {"occupied": 1, "free": 2}
REGIONS = ("visible", "hidden")
BINS = 1000


def boundary_band(mask: np.ndarray, d: int) -> np.ndarray:
    """Cells of a boolean mask (H, W) within ``d`` cells of its contour (the mask minus its
    erosion by a 3 x 3 kernel applied ``d`` times; the image border counts as outside)."""
    m = np.pad(mask.astype(np.uint8), 1)
    eroded = cv2.erode(m, np.ones((3, 3), np.uint8), iterations=d)
    return (m.astype(bool) & ~eroded.astype(bool))[1:-1, 1:-1]


def average_precision(pos_hist: np.ndarray, neg_hist: np.ndarray) -> float:
    """AP from score histograms (bins ascending): thresholds from high to low, AP =
    sum (R_k - R_{k-1}) P_k."""
    tp = np.cumsum(pos_hist[::-1])
    fp = np.cumsum(neg_hist[::-1])
    total = tp[-1]
    if total == 0:
        return float("nan")
    precision = tp / np.maximum(tp + fp, 1)
    recall = tp / total
    dr = np.diff(np.concatenate([[0.0], recall]))
    return float((dr * precision).sum())


@dataclass
class LayoutMetrics:
    """Accumulate with :meth:`update`, read with :meth:`compute`."""

    boundary_d: int | None = None
    _counts: dict = field(default_factory=lambda: {c: np.zeros(3, np.int64) for c in CLASSES})
    _bnd: dict = field(default_factory=lambda: {c: np.zeros(2, np.int64) for c in CLASSES})
    _pos: dict = field(default_factory=lambda: {c: np.zeros(BINS, np.int64) for c in CLASSES})
    _neg: dict = field(default_factory=lambda: {c: np.zeros(BINS, np.int64) for c in CLASSES})
    _ssim: list = field(default_factory=list)
    _frames: list = field(default_factory=list)  # per sample: (classes, [tp, fp, fn])

    def update(self, pred: np.ndarray, target: np.ndarray, probs: np.ndarray | None = None
               ) -> None:
        """pred, target: (B, H, W) or (H, W) class indices; probs: (B, 3, H, W) class
        probabilities (needed for AP; omitted -> AP is not reported)."""
        pred, target = np.asarray(pred), np.asarray(target)
        if pred.shape != target.shape:
            raise ValueError(f"pred {pred.shape} and target {target.shape} differ in shape")
        if pred.ndim == 2:
            pred, target = pred[None], target[None]
            probs = None if probs is None else np.asarray(probs)[None]
        h, w = target.shape[-2:]
        d = self.boundary_d or max(1, int(round(0.02 * np.hypot(h, w))))
        per_frame = np.zeros((len(pred), len(CLASSES), 3), np.int64)
        for k, (name, c) in enumerate(CLASSES.items()):
            p, t = pred == c, target == c
            per_frame[:, k] = np.stack([(p & t).sum((1, 2)), (p & ~t).sum((1, 2)),
                                        (~p & t).sum((1, 2))], 1)
            self._counts[name] += per_frame[:, k].sum(0)
            for pi, ti in zip(p, t, strict=False):
                bp, bt = boundary_band(pi, d), boundary_band(ti, d)
                self._bnd[name] += [int((bp & bt).sum()), int((bp | bt).sum())]
            if probs is not None:
                s = np.clip((np.asarray(probs)[:, c] * BINS).astype(np.int64), 0, BINS - 1)
                self._pos[name] += np.bincount(s[t], minlength=BINS)
                self._neg[name] += np.bincount(s[~t], minlength=BINS)
        self._frames.extend(per_frame)
        for pi, ti in zip(pred, target, strict=False):
            self._ssim.append(structural_similarity(pi.astype(np.float64) / 2,
                                                    ti.astype(np.float64) / 2, data_range=1.0))

    def frame_counts(self) -> np.ndarray:
        """(samples, 2, 3) int64: per sample, per class (occupied, free), [TP, FP, FN] cells;
        summed over samples they give :meth:`compute`'s IoU (see :func:`pooled_miou`)."""
        return np.array(self._frames, np.int64).reshape(-1, len(CLASSES), 3)

    def compute(self) -> dict[str, float]:
        """Metrics in [0, 1]: ``iou_occupied``, ``iou_free``, ``iou_mean``, ``f1_*``,
        ``ap_*`` (when probabilities were given), ``boundary_iou_*``, ``ssim``."""
        if not self._ssim:
            raise ValueError("no samples were accumulated; the split is empty")
        out: dict[str, float] = {}
        for name in CLASSES:
            tp, fp, fn = self._counts[name]
            out[f"iou_{name}"] = tp / max(tp + fp + fn, 1)
            out[f"f1_{name}"] = 2 * tp / max(2 * tp + fp + fn, 1)
            inter, union = self._bnd[name]
            out[f"boundary_iou_{name}"] = inter / max(union, 1)
            if self._pos[name].sum() + self._neg[name].sum():
                out[f"ap_{name}"] = average_precision(self._pos[name], self._neg[name])
        for k in ("iou", "f1", "boundary_iou", "ap"):
            vals = [out[f"{k}_{n}"] for n in CLASSES if f"{k}_{n}" in out]
            if vals:
                out[f"{k}_mean"] = float(np.mean(vals))
        out["ssim"] = float(np.mean(self._ssim))
        out["samples"] = len(self._ssim)
        return out


@dataclass
class AmodalAccuracy:
    """The thesis' amodal analysis (section 6.2): how well the cells that are labelled but
    *not visible* (amodal ground truth known, visible-only label unknown: behind furniture,
    beyond the depth's reach) are predicted, against the cells that are visible.

    Per region (``visible``, ``hidden``): accuracy (pred == target over its cells), IoU of
    occupied and free restricted to its cells, and its share of the labelled cells."""

    _n: dict = field(default_factory=lambda: {r: np.zeros(6, np.int64) for r in REGIONS})

    def update(self, pred: np.ndarray, target: np.ndarray, visible: np.ndarray) -> None:
        """pred, target (amodal), visible (visible-only label): (B, H, W) class indices."""
        pred, target, visible = (np.asarray(a) for a in (pred, target, visible))
        labelled = target > 0
        for region, mask in (("visible", labelled & (visible > 0)),
                             ("hidden", labelled & (visible == 0))):
            p, t = pred[mask], target[mask]
            row = [mask.sum(), (p == t).sum()]
            for c in (1, 2):
                row += [((p == c) & (t == c)).sum(), ((p == c) | (t == c)).sum()]
            self._n[region] += np.array(row, np.int64)

    def compute(self) -> dict[str, float]:
        total = sum(int(v[0]) for v in self._n.values())
        if total == 0:
            raise ValueError("no labelled cells were accumulated; the split is empty")
        out: dict[str, float] = {}
        for region, v in self._n.items():
            n = max(int(v[0]), 1)
            out[f"{region}_share"] = int(v[0]) / total
            out[f"{region}_accuracy"] = int(v[1]) / n
            out[f"{region}_iou_occupied"] = int(v[2]) / max(int(v[3]), 1)
            out[f"{region}_iou_free"] = int(v[4]) / max(int(v[5]), 1)
            out[f"{region}_iou_mean"] = (out[f"{region}_iou_occupied"]
                                         + out[f"{region}_iou_free"]) / 2
        return out



def near_camera_mask(radius: float = 1.0) -> np.ndarray:
    """(128, 128) bool: local-map cells whose centre lies within ``radius`` m of the camera
    (the bottom-centre of the egocentric map, ``pointnav_env.conventions.local_map_grid``)."""
    from pointnav_env.conventions import local_map_grid  # lazy import: numpy-only helper

    xy = local_map_grid()
    return np.hypot(xy[..., 0], xy[..., 1]) <= radius


@dataclass
class NearWallRecall:
    """Near-wall recall: of the truly occupied cells within ``radius`` m of the camera, the
    share predicted occupied (argmax classes). The cells an agent walks into next; a mapper
    that paints a free fan over a wall in front of it scores 0."""

    radius: float = 1.0
    _tp: int = 0
    _n: int = 0

    def __post_init__(self) -> None:
        self._mask = near_camera_mask(self.radius)

    def update(self, pred: np.ndarray, target: np.ndarray) -> None:
        """pred, target: (B, 128, 128) class indices."""
        pred, target = np.asarray(pred), np.asarray(target)
        occ = (target == CLASSES["occupied"]) & self._mask
        self._n += int(occ.sum())
        self._tp += int((occ & (pred == CLASSES["occupied"])).sum())

    def compute(self) -> dict[str, float]:
        """``{"near_wall_recall": TP / N or nan, "near_wall_cells": N}``."""
        return {"near_wall_recall": self._tp / self._n if self._n else float("nan"),
                "near_wall_cells": self._n}


def pooled_miou(counts: np.ndarray) -> np.ndarray:
    """Mean over the classes of the pooled IoU: ``counts`` (..., samples, 2, 3) [TP, FP, FN]
    -> (...) in [0, 1], the same number as :meth:`LayoutMetrics.compute`'s ``iou_mean``."""
    c = np.asarray(counts).sum(-3)
    iou = c[..., 0] / np.maximum(c.sum(-1), 1)
    return iou.mean(-1)


def paired_miou_bootstrap(counts_a: np.ndarray, counts_b: np.ndarray, n_boot: int = 2000,
                          level: float = 0.95, seed: int = 0) -> dict[str, float]:
    """mIoU(a) - mIoU(b) on the same frames (``counts`` (samples, 2, 3) each, frame for
    frame), with a percentile interval and a two-sided p-value from resampling the frames
    (both models keep the same resampled frames; frames of one house are correlated, so the
    interval is optimistic)."""
    a, b = np.asarray(counts_a), np.asarray(counts_b)
    if a.shape != b.shape or a.ndim != 3:
        raise ValueError(f"paired counts need the same frames, got {a.shape} and {b.shape}")
    rng = np.random.default_rng(seed)
    idx = rng.integers(0, len(a), (n_boot, len(a)))
    d = pooled_miou(a[idx]) - pooled_miou(b[idx])
    q = (1.0 - level) / 2.0
    diff = float(pooled_miou(a) - pooled_miou(b))
    p = 1.0 if np.all(d == 0) else float(min(1.0, 2 * min((d <= 0).mean(), (d >= 0).mean())))
    return {"diff": diff, "lo": float(np.quantile(d, q)), "hi": float(np.quantile(d, 1 - q)),
            "p_value": p}
