"""A model of a mapper's errors, to corrupt ground-truth local maps the way that mapper
would (issue 35: a policy trained render-free on ``IndoMapNav-v0`` should see maps like those
it will get from IndoLayout, OccAnt RGB or ANS RGB).

Per local-map cell the model holds P(predicted class | true class), a 3 x 3 confusion over
(unknown, occupied, free), in bins of what the errors measurably depend on:

* **range**: the cell centre's distance from the agent (m; the agent stands at the local
  map's bottom-centre), bins :data:`RANGE_EDGES`;
* **side**: the cell's bearing from the heading, left of -:data:`CENTRE_DEG`, centre, right;
* **edge**: whether a cell of another class lies within :data:`EDGE_CELLS` cells in the truth
  (mappers blur boundaries: most hallucinated and missed obstacle cells sit next to one).

Missed obstacles are the occupied row's mass on free and unknown, hallucinated ones the
occupied column's mass in the other rows. Errors of real mappers come in blobs, not salt and
pepper: the uniform draw that picks each cell's predicted class comes from a smooth random
field (white noise blurred by a Gaussian of ``sigma`` cells, rank-transformed to uniform, so
each cell's draw is still uniform and its rates the fitted ones, while neighbours err
together); ``sigma`` is fitted so that the corrupted maps' error blobs have the mapper's mean
size (0: independent cells).

:func:`fit` counts confusions on (truth, prediction) pairs; :meth:`ErrorModel.corrupt`
draws a corrupted class map. Shipped models: ``agents/weights/map_errors_<mapper>.json``
(``python -m experiments.fit_map_errors``, on train houses)."""

from __future__ import annotations

import json
import math
import zlib
from dataclasses import dataclass, field
from functools import lru_cache
from pathlib import Path
from typing import Any

import cv2
import numpy as np

from pointnav_env.conventions import LOCAL_MAP_RESOLUTION, LOCAL_MAP_SIZE

RANGE_EDGES: tuple[float, ...] = (0.0, 0.5, 1.0, 1.5, 2.0, 2.5, 3.0, 4.0)
"""Range bin edges (m) from the agent."""
CENTRE_DEG: float = 15.0
"""Half-width (deg) of the centre side bin."""
EDGE_CELLS: int = 3
"""A cell is an edge cell when another class lies within this many cells (7.5 cm)."""
CLASSES = 3
N_SIDES, N_EDGE = 3, 2
WEIGHTS_DIR = Path(__file__).resolve().parent / "weights"


def n_bins() -> int:
    """Number of (range, side, edge) bins."""
    return (len(RANGE_EDGES) - 1) * N_SIDES * N_EDGE


@lru_cache(maxsize=2)
def _geometry_bins(size: int = LOCAL_MAP_SIZE) -> np.ndarray:
    """(size, size) int64 bin index of each cell without the edge bit: range * N_SIDES +
    side, from the cell centre's position relative to the agent (bottom-centre)."""
    r, c = np.mgrid[:size, :size]
    ahead = (size - r - 0.5) * LOCAL_MAP_RESOLUTION
    left = (size / 2 - c - 0.5) * LOCAL_MAP_RESOLUTION
    dist = np.hypot(ahead, left)
    rng = np.clip(np.searchsorted(RANGE_EDGES, dist, side="right") - 1, 0,
                  len(RANGE_EDGES) - 2)
    bearing = np.degrees(np.arctan2(left, ahead))  # + = left
    side = np.where(bearing > CENTRE_DEG, 0, np.where(bearing < -CENTRE_DEG, 2, 1))
    out = (rng * N_SIDES + side).astype(np.int64)
    out.setflags(write=False)
    return out


def range_bins(size: int = LOCAL_MAP_SIZE) -> np.ndarray:
    """(size, size) int64 range bin (index into :data:`RANGE_EDGES`) of each cell."""
    return _geometry_bins(size) // N_SIDES


def cell_bins(truth: np.ndarray) -> np.ndarray:
    """(H, W) uint8 true classes -> (H, W) int64 bin index of each cell:
    (range * N_SIDES + side) * N_EDGE + edge."""
    t = np.asarray(truth, np.uint8)
    k = 2 * EDGE_CELLS + 1
    kernel = np.ones((k, k), np.uint8)
    edge = (cv2.dilate(t, kernel) != cv2.erode(t, kernel)).astype(np.int64)
    return _geometry_bins(t.shape[0]) * N_EDGE + edge


def confusion_counts(truth: np.ndarray, pred: np.ndarray) -> np.ndarray:
    """(n_bins, 3, 3) int64 counts of (bin, true class, predicted class) over one or more
    (H, W) class maps ((N, H, W) arrays are summed)."""
    t = np.asarray(truth).reshape(-1, *np.shape(truth)[-2:])
    p = np.asarray(pred).reshape(t.shape)
    out = np.zeros((n_bins(), CLASSES, CLASSES), np.int64)
    for ti, pi in zip(t, p, strict=True):
        idx = (cell_bins(ti) * CLASSES + ti) * CLASSES + pi
        out += np.bincount(idx.ravel().astype(np.int64),
                           minlength=out.size).reshape(out.shape)
    return out


@dataclass
class ErrorModel:
    """P(predicted class | true class) per (range, side, edge) bin; see the module docstring.

    ``confusion``: (n_bins, 3, 3) float64, rows sum to 1. ``sigma``: the draws' correlation
    length (cells, >= 0). ``meta``: what it was fitted on (mapper, frames, command, code
    version)."""

    confusion: np.ndarray
    sigma: float = 0.0
    meta: dict[str, Any] = field(default_factory=dict)

    def __post_init__(self) -> None:
        c = np.asarray(self.confusion, np.float64)
        if c.shape != (n_bins(), CLASSES, CLASSES):
            raise ValueError(f"confusion must be ({n_bins()}, 3, 3), got {c.shape}")
        if not np.allclose(c.sum(-1), 1.0, atol=1e-6) or (c < 0).any():
            raise ValueError("every confusion row must be a probability distribution")
        if not float(self.sigma) >= 0.0:
            raise ValueError(f"sigma must be >= 0 cells, got {self.sigma}")
        self.confusion, self.sigma = c, float(self.sigma)
        self._cumulative = np.cumsum(c, axis=-1)

    @classmethod
    def from_counts(cls, counts: np.ndarray, sigma: float = 0.0, prior: float = 1.0,
                    meta: dict[str, Any] | None = None) -> ErrorModel:
        """The smoothed estimate: each row's counts plus ``prior`` x (the pooled row of
        its true class over all bins, normalised), normalised (sparse bins fall back to
        the pooled rates)."""
        counts = np.asarray(counts, np.float64)
        pooled = counts.sum(0)
        pooled = pooled / np.maximum(pooled.sum(-1, keepdims=True), 1.0)
        pooled[pooled.sum(-1) == 0] = np.eye(CLASSES)[pooled.sum(-1) == 0]
        smoothed = counts + prior * pooled[None]
        return cls(smoothed / smoothed.sum(-1, keepdims=True), sigma, dict(meta or {}))

    def corrupt(self, truth: np.ndarray, rng: np.random.Generator) -> np.ndarray:
        """(H, W) uint8 true classes -> (H, W) uint8 classes drawn from the model: cell
        (r, c) takes the first class whose cumulative probability in its bin's row of its
        true class exceeds the cell's uniform draw (see :func:`smooth_uniform`)."""
        t = np.asarray(truth, np.uint8)
        u = smooth_uniform(t.shape, self.sigma, rng)
        row = cell_bins(t) * CLASSES + t  # the (bin, true class) row of each cell
        cum = self._cumulative.reshape(-1, CLASSES)
        return ((u >= cum[row, 0]).astype(np.uint8) + (u >= cum[row, 1])).astype(np.uint8)

    def corrupt_frame(self, truth: np.ndarray) -> np.ndarray:
        """:meth:`corrupt` with draws seeded by the frame itself (crc32 of its classes): a
        deterministic function of the view, as a mapper is (the same view gives the same
        map, however often and in whatever order it is seen)."""
        t = np.ascontiguousarray(truth, np.uint8)
        return self.corrupt(t, np.random.default_rng(zlib.crc32(t.tobytes())))

    # --- files ------------------------------------------------------------------------------
    def save(self, path: str | Path) -> Path:
        from pointnav_env.provenance import write_json

        return write_json(path, {"format": "indopointnav-map-errors-v1",
                                 "range_edges": list(RANGE_EDGES), "centre_deg": CENTRE_DEG,
                                 "edge_cells": EDGE_CELLS, "sigma": self.sigma,
                                 "confusion": np.round(self.confusion, 6).tolist(),
                                 "meta": self.meta})

    @classmethod
    def load(cls, path: str | Path) -> ErrorModel:
        """Read a model written by :meth:`save`; a clear error for a missing, corrupt or
        differently binned file."""
        p = Path(path)
        if not p.exists():
            raise FileNotFoundError(f"no mapper error model at {p}; fit one with `python -m "
                                    "experiments.fit_map_errors`")
        try:
            d = json.loads(p.read_text())
            if tuple(d["range_edges"]) != RANGE_EDGES or d["edge_cells"] != EDGE_CELLS or (
                    not math.isclose(d["centre_deg"], CENTRE_DEG)):
                raise ValueError("its bins differ from this code's (refit it)")
            conf = np.asarray(d["confusion"], np.float64)
            conf = conf / conf.sum(-1, keepdims=True)  # undo the file's 6-digit rounding
            return cls(conf, d["sigma"], d.get("meta", {}))
        except (KeyError, TypeError, ValueError, json.JSONDecodeError) as e:
            raise ValueError(f"{p} is not a valid mapper error model ({e}); refit it with "
                             "`python -m experiments.fit_map_errors`") from e


FIELD_BANK = 64
"""Periodic smooth fields precomputed per (shape, sigma); each draw is one of them, circularly
shifted by a random offset (a shift of a periodic stationary field is another sample)."""


def smooth_uniform(shape: tuple[int, int], sigma: float, rng: np.random.Generator
                   ) -> np.ndarray:
    """(H, W) float64 draws, each uniform on [0, 1), correlated over ``sigma`` cells: one of
    :data:`FIELD_BANK` periodic fields of :func:`_field_bank`, circularly shifted by a uniform
    offset. ``sigma`` 0: independent uniforms."""
    h, w = shape
    if sigma <= 0:
        return rng.random((h, w))
    bank = _field_bank(h, w, float(sigma))
    k, dr, dc = int(rng.integers(len(bank))), int(rng.integers(h)), int(rng.integers(w))
    return np.roll(bank[k], (dr, dc), axis=(0, 1))


@lru_cache(maxsize=8)
def _field_bank(h: int, w: int, sigma: float) -> np.ndarray:
    """(FIELD_BANK, h, w) float64 periodic smooth fields (seeded, fixed): white noise on the
    torus blurred by a Gaussian of ``sigma`` cells (in Fourier space), then each field's values
    replaced by their ranks, (rank + 0.5) / (h w), so that every field is exactly uniform over
    its cells while neighbours keep their correlation (a Gaussian copula)."""
    rng = np.random.default_rng(int(sigma * 1000) + 7919 * h + w)
    fy, fx = np.fft.fftfreq(h)[:, None], np.fft.fftfreq(w)[None, :]
    transfer = np.exp(-2.0 * (math.pi * sigma) ** 2 * (fx ** 2 + fy ** 2))  # Gaussian, torus
    noise = rng.standard_normal((FIELD_BANK, h, w))
    field = np.real(np.fft.ifft2(np.fft.fft2(noise) * transfer)).reshape(FIELD_BANK, -1)
    ranks = field.argsort(axis=1).argsort(axis=1)  # each field's values -> exactly uniform
    out = ((ranks + 0.5) / (h * w)).reshape(FIELD_BANK, h, w)
    out.setflags(write=False)
    return out


def error_model_path(mapper: str) -> Path:
    """Where the shipped error model of a mapper name lives."""
    return WEIGHTS_DIR / f"map_errors_{mapper}.json"


def shipped_error_model(mapper: str) -> ErrorModel:
    """The error model fitted for a mapper name (``indolayout``, ``occant``, ``ans``)."""
    path = error_model_path(mapper)
    if not path.exists():
        have = sorted(p.stem.removeprefix("map_errors_") for p in
                      WEIGHTS_DIR.glob("map_errors_*.json"))
        listed = ", ".join(have) or "none"
        raise ValueError(f"no error model for mapper {mapper!r} (have: {listed}); fit one "
                         f"with `python -m experiments.fit_map_errors --mapper {mapper}`")
    return ErrorModel.load(path)


def error_blob_size(truth: np.ndarray, pred: np.ndarray) -> tuple[int, int]:
    """(total error cells, connected error blobs) of (N, H, W) class maps: cells whose
    predicted occupied-ness differs from the truth's, 8-connected."""
    t = np.asarray(truth).reshape(-1, *np.shape(truth)[-2:])
    p = np.asarray(pred).reshape(t.shape)
    cells = blobs = 0
    for ti, pi in zip(t, p, strict=True):
        wrong = ((ti == 1) != (pi == 1)).astype(np.uint8)
        cells += int(wrong.sum())
        blobs += cv2.connectedComponents(wrong, connectivity=8)[0] - 1
    return cells, blobs
