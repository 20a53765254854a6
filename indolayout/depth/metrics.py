"""The depth metrics of the thesis' Table 4.1 (Eigen et al. 2014, as used by P^2 Net):

* a1, a2, a3: share of pixels with ``max(pred / gt, gt / pred) < 1.25, 1.25^2, 1.25^3``;
* abs_rel: mean ``|pred - gt| / gt``;
* rmse: ``sqrt(mean (pred - gt)^2)`` (m).

Over the pixels with a reading in ``[min_depth, max_depth]``; predictions clamped to the same
range. ``median_scaling``: each image's prediction is multiplied by ``median(gt) /
median(pred)`` first, the custom for self-supervised monocular models (whose scale is not
observable from one image). Means are over all valid pixels of the set (pixel-weighted), and
rmse is the square root of the pooled mean squared error.
"""

from __future__ import annotations

import numpy as np

METRICS = ("a1", "a2", "a3", "abs_rel", "rmse")


class DepthMetrics:
    """Accumulates the Table 4.1 metrics over batches of (pred, gt) depth images (m)."""

    def __init__(self, min_depth: float = 0.1, max_depth: float = 10.0,
                 median_scaling: bool = False) -> None:
        self.min_depth, self.max_depth = float(min_depth), float(max_depth)
        self.median_scaling = bool(median_scaling)
        self.n = 0
        self.sums = dict.fromkeys(("a1", "a2", "a3", "abs_rel", "sq"), 0.0)
        self.scales: list[float] = []

    def update(self, pred: np.ndarray, gt: np.ndarray) -> None:
        """pred, gt: (B, H, W) or (B, 1, H, W) depth in m (gt 0 = no reading)."""
        pred = np.asarray(pred, np.float64).reshape(len(pred), -1)
        gt = np.asarray(gt, np.float64).reshape(len(gt), -1)
        if pred.shape != gt.shape:
            raise ValueError(f"pred and gt differ in shape: {pred.shape} vs {gt.shape}")
        for p, g in zip(pred, gt, strict=False):
            valid = (g >= self.min_depth) & (g <= self.max_depth) & np.isfinite(g)
            if not valid.any():
                continue
            p, g = p[valid], g[valid]
            if self.median_scaling:
                scale = float(np.median(g) / max(np.median(p), 1e-9))
                self.scales.append(scale)
                p = p * scale
            p = np.clip(p, self.min_depth, self.max_depth)
            ratio = np.maximum(p / g, g / p)
            self.n += g.size
            self.sums["a1"] += float((ratio < 1.25).sum())
            self.sums["a2"] += float((ratio < 1.25 ** 2).sum())
            self.sums["a3"] += float((ratio < 1.25 ** 3).sum())
            self.sums["abs_rel"] += float((np.abs(p - g) / g).sum())
            self.sums["sq"] += float(((p - g) ** 2).sum())

    def compute(self) -> dict[str, float]:
        """``{a1, a2, a3, abs_rel, rmse, pixels}`` (+ ``median_scale`` and its spread when
        median scaling)."""
        if self.n == 0:
            raise ValueError("no valid depth pixels were accumulated")
        out = {k: self.sums[k] / self.n for k in ("a1", "a2", "a3", "abs_rel")}
        out["rmse"] = float(np.sqrt(self.sums["sq"] / self.n))
        out["pixels"] = int(self.n)
        if self.scales:
            out["median_scale"] = float(np.median(self.scales))
            out["median_scale_std"] = float(np.std(self.scales))
        return out
