"""Calibration of a mapper's class probabilities: does a cell called occupied with p = 0.8 turn
out occupied 80 % of the time?

For each class c in (occupied, free), one-vs-rest: every cell's predicted p(c) falls in one
of ``bins`` equal-width bins of [0, 1]; per bin, its mean predicted p(c) (confidence) and the
share of its cells whose true class is c (frequency). The expected calibration error is
``ECE_c = sum_b (n_b / N) |frequency_b - confidence_b|`` (Naeini et al., AAAI 2015; Guo et
al., ICML 2017, in its per-class form). Counts accumulate over a split, so a split of any
size fits in memory. A mapper that calls everything "unknown" with p = 1 is calibrated on
occupied and free only if those cells are rare where it says so: ECE rewards saying "unsure".
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from indolayout.metrics import CLASSES


@dataclass
class Calibration:
    """Per-class reliability histograms; :meth:`update` with batches, then read."""

    bins: int = 15
    count: dict[str, np.ndarray] = field(default_factory=dict)
    conf_sum: dict[str, np.ndarray] = field(default_factory=dict)
    hits: dict[str, np.ndarray] = field(default_factory=dict)

    def __post_init__(self) -> None:
        if self.bins < 1:
            raise ValueError(f"bins must be >= 1, got {self.bins}")
        for name in CLASSES:
            self.count.setdefault(name, np.zeros(self.bins, np.int64))
            self.conf_sum.setdefault(name, np.zeros(self.bins, np.float64))
            self.hits.setdefault(name, np.zeros(self.bins, np.int64))

    def update(self, probs: np.ndarray, labels: np.ndarray, mask: np.ndarray | None = None
               ) -> None:
        """Add a batch: ``probs`` (N, 3, H, W) class probabilities (unknown, occupied, free;
        summing to 1), ``labels`` (N, H, W) true class indices, ``mask`` (N, H, W) bool of
        the cells to count (default all)."""
        probs, labels = np.asarray(probs, np.float64), np.asarray(labels)
        if (probs.ndim != 4 or probs.shape[1] != 3
                or probs.shape[0:1] + probs.shape[2:] != labels.shape):
            raise ValueError(f"probs must be (N, 3, H, W) and labels (N, H, W); got "
                             f"{probs.shape} and {labels.shape}")
        keep = np.ones(labels.shape, bool) if mask is None else np.asarray(mask, bool)
        for name, c in CLASSES.items():
            p = probs[:, c][keep]
            b = np.clip((p * self.bins).astype(np.int64), 0, self.bins - 1)
            self.count[name] += np.bincount(b, minlength=self.bins)
            self.conf_sum[name] += np.bincount(b, weights=p, minlength=self.bins)
            self.hits[name] += np.bincount(b, weights=(labels[keep] == c),
                                           minlength=self.bins).astype(np.int64)

    def reliability(self, name: str) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """(confidence, frequency, cells) per bin for class ``name``; NaN in empty bins."""
        n = self.count[name]
        with np.errstate(invalid="ignore", divide="ignore"):
            return self.conf_sum[name] / n, self.hits[name] / n, n

    def ece(self, name: str) -> float:
        """Expected calibration error of class ``name`` (0 = calibrated, at most 1)."""
        conf, freq, n = self.reliability(name)
        total = n.sum()
        if total == 0:
            raise ValueError("no cells were counted; call update() with a batch first")
        ok = n > 0
        return float((n[ok] / total * np.abs(freq[ok] - conf[ok])).sum())

    def summary(self) -> dict[str, float]:
        """``{"ece_occupied": ..., "ece_free": ..., "ece_mean": ...}``."""
        out = {f"ece_{name}": self.ece(name) for name in CLASSES}
        out["ece_mean"] = float(np.mean(list(out.values())))
        return out
