"""The compiled registration (agents.map_kernels) against a numpy formulation of the module
docstring's rule (bincount mean, unbuffered max, then OccAnt's moving average or the max),
bit for bit, over random probabilistic and class maps, poses and successive registrations."""

from __future__ import annotations

import numpy as np
import pytest

from agents.global_map import (
    _EPS,
    MIN_SAMPLES,
    GlobalMapConfig,
    classes_to_channels,
    local_affine,
    new_global_map,
    register_into,
)


def _numpy_register(g: np.ndarray, local: np.ndarray, pose, cfg: GlobalMapConfig) -> None:
    """The reference: splat with bincount / maximum.at, aggregate with np.where."""
    m, k, (r0, r1, c0, c1) = local_affine(pose, cfg, local.shape[1])
    up = local.repeat(k, axis=1).repeat(k, axis=2)
    n = up.shape[1]
    r, c = np.mgrid[:n, :n]
    uv = np.column_stack([c.ravel(), r.ravel(), np.ones(n * n)]) @ m.T
    cols = np.rint(uv[:, 0]).astype(np.int64) - c0
    rows = np.rint(uv[:, 1]).astype(np.int64) - r0
    exp = up[1].reshape(-1)
    joint = up[0].reshape(-1) * exp
    h, w = r1 - r0, c1 - c0
    inside = (rows >= 0) & (rows < h) & (cols >= 0) & (cols < w)
    flat = rows[inside] * w + cols[inside]
    count = np.bincount(flat, minlength=h * w).reshape(h, w)
    mean = (np.bincount(flat, weights=exp[inside], minlength=h * w).reshape(h, w)
            / np.maximum(count, 1)).astype(np.float32)
    occ_max = np.zeros(h * w, np.float32)
    np.maximum.at(occ_max, flat, joint[inside])
    occ = np.clip(occ_max.reshape(h, w) / np.maximum(mean, np.float32(_EPS)), 0.0, 1.0)
    covered = count >= MIN_SAMPLES
    new = np.stack([np.where(covered, occ, 0.0), np.where(covered, mean, 0.0)]).astype(
        np.float32)
    old = g[:, r0:r1, c0:c1]
    if cfg.aggregation == "max":
        out = np.where(covered, np.maximum(old, new), old)
    else:
        update = covered & (new[1] > np.float32(cfg.threshold))
        empty = old[1] == 0.0
        mom = np.float32(cfg.momentum)
        blended = mom * old + (np.float32(1.0) - mom) * new
        out = np.where(update & ~empty, blended, np.where(update & empty, new, old))
    g[:, r0:r1, c0:c1] = out


def _random_local(rng: np.random.Generator, kind: str) -> np.ndarray:
    if kind == "classes":
        classes = rng.integers(0, 3, (128, 128))
        classes[:, :40] = 0  # an unknown band, as off the view wedge
        return classes_to_channels(classes)
    p = rng.dirichlet(np.ones(3), size=(128, 128)).transpose(2, 0, 1).astype(np.float32)
    explored = 1.0 - p[0]
    return np.stack([np.clip(p[1] / np.maximum(explored, 1e-6), 0, 1), explored]).astype(
        np.float32)


@pytest.mark.parametrize("aggregation", ["average", "max"])
@pytest.mark.parametrize("kind", ["classes", "probs"])
def test_compiled_registration_equals_numpy_bit_for_bit(aggregation, kind) -> None:
    rng = np.random.default_rng(7)
    cfg = GlobalMapConfig(size=161, aggregation=aggregation)
    fast, slow = new_global_map(cfg), new_global_map(cfg)
    for _ in range(12):  # successive registrations: blends, first copies and maxima
        pose = (rng.uniform(-3, 3), rng.uniform(-3, 3), rng.uniform(-np.pi, np.pi))
        local = _random_local(rng, kind)
        register_into(fast, local, pose, cfg)
        _numpy_register(slow, local, pose, cfg)
    assert fast.dtype == np.float32 and np.count_nonzero(fast[1]) > 1000
    np.testing.assert_array_equal(fast, slow)


def test_coarse_local_maps_are_upsampled_by_repetition() -> None:
    cfg = GlobalMapConfig(size=161, local_resolution=0.05)  # 2 x 2 samples per local cell
    fast, slow = new_global_map(cfg), new_global_map(cfg)
    rng = np.random.default_rng(3)
    for _ in range(4):
        local = _random_local(rng, "probs")[:, ::2, ::2].copy()
        pose = (rng.uniform(-2, 2), rng.uniform(-2, 2), rng.uniform(-np.pi, np.pi))
        register_into(fast, local, pose, cfg)
        _numpy_register(slow, local, pose, cfg)
    np.testing.assert_array_equal(fast, slow)


def test_registration_at_the_grid_edge_drops_outside_samples() -> None:
    cfg = GlobalMapConfig(size=41)  # 2 m: a 3.2 m local map hangs over the edge
    fast, slow = new_global_map(cfg), new_global_map(cfg)
    local = _random_local(np.random.default_rng(1), "classes")
    for pose in [(0.5, 0.0, 0.3), (-0.9, 0.4, 2.0)]:
        register_into(fast, local, pose, cfg)
        _numpy_register(slow, local, pose, cfg)
    np.testing.assert_array_equal(fast, slow)
    assert register_into(fast, local, (40.0, 40.0, 0.0), cfg) is None  # off the grid


def test_register_into_refuses_a_float64_map() -> None:
    cfg = GlobalMapConfig(size=41)
    with pytest.raises(ValueError, match="float32"):
        register_into(np.zeros((2, 41, 41)), _random_local(np.random.default_rng(0),
                                                           "classes"), (0, 0, 0), cfg)
