"""PoseEstimator: one class for the navigator's pose sources; depth+depthmap corrects drift
from the depth camera alone, whatever the mapper predicts."""

from __future__ import annotations

from dataclasses import replace

import numpy as np
import pytest

from agents.mappers import one_hot
from agents.pose_estimation import POSE_ESTIMATORS, PoseEstimator


@pytest.fixture(scope="module")
def noisy_walk():
    """(observations, true poses (T, 3) in the start frame) of a fixed 60-action walk with
    4x odometry noise in a val house."""
    from pointnav_env.env import IndoPointNavEnv
    from pointnav_env.sensors import episode_start, pose_in_start_frame

    env = IndoPointNavEnv(split="val", num_scenes=1, catalog="none", odometry_noise=4.0,
                          sensors=("local_map", "pose", "depth"))
    obs, _ = env.reset(seed=11)
    actions = ([2] * 6 + [1] * 4 + [3] * 9 + [1] * 5 + [2] * 12 + [1] * 4 + [3] * 20)[:60]
    observations, truth = [], []
    for action in actions:
        a = env.sim.agent
        observations.append(obs)
        truth.append(pose_in_start_frame(a.x, a.y, a.yaw, episode_start(env.episode)))
        obs, *_ = env.step(action)
    env.close()
    return observations, np.array(truth, np.float64)


def _run(source, observations, local_of):
    est = PoseEstimator(source, odometry_noise=4.0, own_map=True)
    return np.array([est.update(o, local_of(o)) for o in observations])


def test_depthmap_corrects_the_drift_and_ignores_the_mappers_map(noisy_walk):
    observations, truth = noisy_walk
    oracle = _run("depth+depthmap", observations, lambda o: one_hot(o["local_map"]))
    rng = np.random.default_rng(0)
    junk = _run("depth+depthmap", observations,
                lambda o: one_hot(rng.integers(0, 3, (128, 128)).astype(np.uint8)))
    np.testing.assert_array_equal(oracle, junk)  # a learned mapper's guesses cannot move it
    odometry = np.array([np.asarray(o["pose"], np.float64) for o in observations])
    err = lambda p: float(np.hypot(*(p[-1, :2] - truth[-1, :2])))
    assert err(odometry) > 0.05  # the noise is real
    assert err(oracle) < 0.5 * err(odometry)
    # the scan source does use the given local map: junk maps change its estimate
    rng = np.random.default_rng(0)
    scan_junk = _run("depth+scan", observations,
                     lambda o: one_hot(rng.integers(0, 3, (128, 128)).astype(np.uint8)))
    scan_oracle = _run("depth+scan", observations, lambda o: one_hot(o["local_map"]))
    assert not np.array_equal(scan_junk, scan_oracle)


def test_none_is_the_sensor_and_bad_input_is_named(noisy_walk):
    observations, _ = noisy_walk
    est = PoseEstimator("none")
    for o in observations[:5]:
        np.testing.assert_array_equal(est.update(o), np.asarray(o["pose"], np.float64))
    with pytest.raises(
        ValueError, match="valid: " + ", ".join(POSE_ESTIMATORS).replace("+", r"\+")
    ):
        PoseEstimator("gps")
    with pytest.raises(ValueError, match="depth sensor"):
        PoseEstimator("depth+depthmap").update({"pose": np.zeros(3)})
    scan = PoseEstimator("scan", own_map=True)
    scan.update(observations[0], one_hot(observations[0]["local_map"]))
    with pytest.raises(ValueError, match="local map"):
        scan.update(observations[1])


def test_each_depth_estimator_brings_its_rules_and_keeps_the_callers():
    from agents.depth_odometry import DepthOdometryConfig
    from agents.pose_estimation import ESTIMATOR_RULES, PoseEstimator

    plain = PoseEstimator("depth").depth_odometry_cfg
    assert plain == DepthOdometryConfig()
    man = PoseEstimator("depth+manhattan").depth_odometry_cfg
    for key, value in ESTIMATOR_RULES["depth+manhattan"].items():
        assert getattr(man, key) == value and getattr(plain, key) != value
    sub = PoseEstimator("depth+submap").depth_odometry_cfg
    assert sub.submap_keyframes == man.submap_keyframes and sub.manhattan_gain == 0
    mine = PoseEstimator(
        "depth+manhattan", depth_odometry=DepthOdometryConfig(manhattan_gain=0.5)
    ).depth_odometry_cfg
    assert mine.manhattan_gain == 0.5 and mine.min_height_span == man.min_height_span
    far = PoseEstimator("depth+manhattan6m").depth_odometry_cfg
    assert far.max_range == 6.0 and man.max_range == plain.max_range == 4.0
    assert replace(far, max_range=4.0) == man
