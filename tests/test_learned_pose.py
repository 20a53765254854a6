"""The learned pose estimator: raster geometry, the pair input, the training targets, the
estimator's protocol and its checkpoint errors (agents/learned_pose.py,
experiments/train_pose.py)."""

from __future__ import annotations

import math

import numpy as np
import pytest
import torch

from agents.learned_pose import (RESIDUAL_STD, LearnedOdometry, PoseNet, PoseNetConfig,
                                 load_pose_net, pair_input, rasterise, save_pose_net)
from pointnav_env import se2

CFG = PoseNetConfig()


def test_a_point_on_a_cell_centre_fills_that_cell_and_a_half_way_point_splits():
    g, c = CFG.grid, CFG.cell
    # the centre of row r, column k: forward (g - r - 0.5) c, left (g / 2 - k - 0.5) c
    r, k = 10, 70
    centre = np.array([[(g - r - 0.5) * c, (g / 2 - k - 0.5) * c]])
    ras = rasterise(centre, CFG)
    assert ras[r, k] == pytest.approx(1.0) and ras.sum() == pytest.approx(1.0)
    # half a cell farther ahead: half in row r, half in row r - 1
    ras = rasterise(centre + [[c / 2, 0.0]], CFG)
    assert ras[r, k] == pytest.approx(0.5) and ras[r - 1, k] == pytest.approx(0.5)
    # behind the camera or beyond the raster: dropped
    assert rasterise(np.array([[-0.1, 0.0], [g * c + 1, 0.0], [1.0, g * c]]), CFG).sum() == 0


def test_with_the_true_increment_both_scans_coincide_and_a_wrong_one_shows():
    rng = np.random.default_rng(0)
    current = np.column_stack([rng.uniform(0.3, 2.5, 400), rng.uniform(-1.2, 1.2, 400)])
    u = np.array([0.25, 0.02, math.radians(8.0)])          # current frame in the previous
    previous = se2.from_frame(u, current)                   # the same points, previous frame
    x = pair_input(previous, current, u, CFG)
    np.testing.assert_allclose(x[0], x[1], atol=1e-5)
    wrong = pair_input(previous, current, u + [0.03, 0.0, 0.0], CFG)
    assert np.abs(wrong[0] - wrong[1]).sum() > 50


def test_training_targets_recover_the_true_increment():
    from experiments.train_pose import Walks, make_batch

    rng = np.random.default_rng(1)
    scans = [np.column_stack([rng.uniform(0.3, 2.5, 50), rng.uniform(-1, 1, 50)])
             for _ in range(5)]
    true = np.array([[0.25, 0.0, 0.0], [0.0, 0.0, math.radians(10)], [0.1, -0.02, -0.1],
                     [0.0, 0.01, math.radians(-10)]])
    walks = Walks(scans, np.array([[0, 1], [1, 2], [2, 3], [3, 4]]), true)
    x, y, u = make_batch(walks, np.arange(4), rng, CFG, mirror=False)
    assert x.shape == (4, 2, CFG.grid, CFG.grid)
    for k in range(4):
        np.testing.assert_allclose(se2.compose(u[k], y[k] * RESIDUAL_STD), true[k], atol=1e-6)
    assert np.abs(u - true).max() > 1e-3                     # the odometry noise is drawn


def _zero_net() -> PoseNet:
    net = PoseNet(CFG)
    torch.nn.init.zeros_(net.head[-1].weight)
    torch.nn.init.zeros_(net.head[-1].bias)
    return net


def test_a_network_that_predicts_no_correction_gives_the_sensor():
    est = LearnedOdometry(model=_zero_net())
    depth = np.full((32, 32), 2.0, np.float32)
    poses = [np.array([0.0, 0.0, 0.0]), np.array([0.24, 0.01, 0.02]),
             np.array([0.24, 0.01, 0.2]), np.array([0.5, 0.1, 0.21])]
    for p in poses:
        np.testing.assert_allclose(est.update(depth, p), p, atol=1e-9)
    est.reset()
    np.testing.assert_allclose(est.update(depth, poses[2]), poses[2])


def test_checkpoints_round_trip_and_bad_files_are_named(tmp_path):
    net = _zero_net()
    path = save_pose_net(tmp_path / "p.pt", net, {"epoch": 3})
    loaded, meta = load_pose_net(path)
    assert meta == {"epoch": 3}
    x = torch.rand(2, 2, CFG.grid, CFG.grid)
    torch.testing.assert_close(loaded(x), net.eval()(x))
    with pytest.raises(FileNotFoundError, match="train_pose"):
        load_pose_net(tmp_path / "missing.pt")
    (tmp_path / "bad.pt").write_bytes(b"not a torch file")
    with pytest.raises(ValueError, match="corrupt"):
        load_pose_net(tmp_path / "bad.pt")
    torch.save({"format": "something-else"}, tmp_path / "other.pt")
    with pytest.raises(ValueError, match="not a indopointnav-posenet-v1"):
        load_pose_net(tmp_path / "other.pt")
    with pytest.raises(ValueError, match="multiple of 16"):
        PoseNetConfig(grid=50)
