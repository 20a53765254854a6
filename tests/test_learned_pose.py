"""The learned pose estimator: raster geometry, the pair input, the training targets, the
estimator's protocol and its checkpoint errors (agents/learned_pose.py,
experiments/train_pose.py)."""

from __future__ import annotations

import math

import numpy as np
import pytest
import torch

from agents.learned_pose import (
    RESIDUAL_STD,
    LearnedOdometry,
    PoseNet,
    PoseNetConfig,
    blurred_raster,
    candidates,
    correlation_volume,
    load_pose_net,
    pair_features,
    save_pose_net,
)
from pointnav_env import se2

CFG = PoseNetConfig()


def _walls(rng: np.random.Generator) -> np.ndarray:
    """Points 2 cm apart on three walls of a room, in the current agent frame."""
    t = np.arange(0, 3.0, 0.02)
    return np.concatenate([np.stack([np.full_like(t, 2.5), t - 1.5], 1),
                           np.stack([t[:100] * 0.8, np.full(100, 1.2)], 1),
                           np.stack([t[:100] * 0.8, np.full(100, -1.3)], 1)])


def test_the_raster_peaks_at_one_on_an_isolated_point_and_drops_what_is_outside():
    c = CFG.cell
    ras = blurred_raster(np.array([[2.0 + c / 2, 0.3 + c / 2]]), CFG)
    row, col = np.unravel_index(np.argmax(ras), ras.shape)
    assert (row, col) == (int((CFG.extent - 2.0) / c) - 1, int((CFG.extent / 2 - 0.3) / c) - 1)
    assert ras.max() == pytest.approx(1.0, rel=0.05)
    assert blurred_raster(np.array([[-0.5, 0.0], [CFG.extent + 1, 0.0]]), CFG).max() == 0


def test_the_volume_peaks_at_the_correction_that_undoes_the_odometry_error():
    current = _walls(np.random.default_rng(0))
    true = np.array([0.25, 0.02, math.radians(8.0)])       # current frame in the previous
    previous = se2.from_frame(true, current)                # the same walls, previous frame
    cand = candidates(CFG)
    assert len(cand) == CFG.volume and np.abs(cand).max(0)[2] == pytest.approx(CFG.max_turn)
    for error in ([0.0, 0.0, 0.0], [0.02, -0.01, math.radians(1.0)], [-0.01, 0.03, -0.0087]):
        u = true + np.array(error)                          # the noisy odometry increment
        vol = correlation_volume(previous, current, u, CFG)
        best = cand[np.argmax(vol)]
        # the correction r with compose(u, r) = true is about -error (the grid is 1 cm,
        # 0.5 deg)
        r = se2.relative(u, true)
        np.testing.assert_allclose(best[:2], r[:2], atol=0.006)
        assert abs(best[2] - r[2]) <= math.radians(0.26)
    assert correlation_volume(np.zeros((0, 2)), current, true, CFG).max() == 0
    f = pair_features(previous, current, true, CFG)
    assert f.shape == (CFG.features,) and f[:CFG.volume].max() == pytest.approx(1.0)


def test_training_targets_recover_the_true_increment():
    from experiments.train_pose import Walks, make_features

    rng = np.random.default_rng(1)
    scans = [_walls(rng) for _ in range(5)]
    true = np.array([[0.25, 0.0, 0.0], [0.0, 0.0, math.radians(10)], [0.1, -0.02, -0.1],
                     [0.0, 0.01, math.radians(-10)]])
    walks = Walks(scans, np.array([[0, 1], [1, 2], [2, 3], [3, 4]]), true)
    x, y, u = make_features(walks, np.arange(4), rng, CFG, mirror=False)
    assert x.shape == (4, CFG.features)
    for k in range(4):
        np.testing.assert_allclose(se2.compose(u[k], y[k] * RESIDUAL_STD), true[k], atol=1e-6)
    assert np.abs(u - true).max() > 1e-3                     # the odometry noise is drawn


def _zero_net() -> PoseNet:
    net = PoseNet(CFG)
    torch.nn.init.zeros_(net.net[-1].weight)
    torch.nn.init.zeros_(net.net[-1].bias)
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
    x = torch.rand(2, CFG.features)
    torch.testing.assert_close(loaded(x), net.eval()(x))
    with pytest.raises(FileNotFoundError, match="train_pose"):
        load_pose_net(tmp_path / "missing.pt")
    (tmp_path / "bad.pt").write_bytes(b"not a torch file")
    with pytest.raises(ValueError, match="corrupt"):
        load_pose_net(tmp_path / "bad.pt")
    torch.save({"format": "something-else"}, tmp_path / "other.pt")
    with pytest.raises(ValueError, match="not a indopointnav-posenet-v2"):
        load_pose_net(tmp_path / "other.pt")
    with pytest.raises(ValueError, match="positive"):
        PoseNetConfig(cell=0.0)


def test_the_shipped_network_corrects_odometry_steps_on_a_train_walk():
    """On 80 steps of a noisy walk in a train house (the network's own kind of data, not
    its recorded walks), its corrected increments are closer to the true ones than the
    odometry's, in translation and heading."""
    import gymnasium as gym

    import pointnav_env  # noqa: F401 - registers the env
    from agents.depth_odometry import planar_scan
    from pointnav_env.follower import ShortestPathFollower, wandering_action
    from pointnav_env.sensors import episode_start, pose_in_start_frame

    est = LearnedOdometry()
    env = gym.make("IndoPointNav-v0", split="train", num_scenes=3, catalog="none",
                   sensors=("depth", "pose"), actuation_noise=1.0, odometry_noise=1.0)
    u_env = env.unwrapped
    obs, _ = env.reset(seed=5)
    follower, rng = ShortestPathFollower(u_env), np.random.default_rng(5)
    prev = None
    err = {"net": [], "odometry": []}
    for _ in range(80):
        a = u_env.sim.agent
        true = pose_in_start_frame(a.x, a.y, a.yaw, episode_start(u_env.episode))
        scan, sensed = planar_scan(obs["depth"]), np.asarray(obs["pose"], np.float64)
        if prev is not None:
            t, u = se2.relative(prev[2], true), se2.relative(prev[1], sensed)
            corrected = se2.compose(u, est.correction(prev[0], scan, u))
            for k, inc in (("net", corrected), ("odometry", u)):
                d = inc - t
                err[k].append((math.hypot(d[0], d[1]), abs(se2.wrap_angle(d[2]))))
        prev = (scan, sensed, true)
        obs, _, term, trunc, _ = env.step(wandering_action(follower, rng, 0.2))
        if term or trunc:
            break
    env.close()
    net, odo = np.mean(err["net"], 0), np.mean(err["odometry"], 0)
    assert net[0] < 0.9 * odo[0] and net[1] < 0.9 * odo[1]
