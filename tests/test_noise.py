"""Actuation and odometry noise: off changes nothing; statistics match the model."""

from __future__ import annotations

import math

import numpy as np
import pytest
from scipy.stats import truncnorm

from pointnav_env.env import MOVE_FORWARD, TURN_LEFT, IndoPointNavEnv
from pointnav_env.noise import (
    FORWARD_TRANSLATION,
    ODOMETRY_STD,
    TURN_ROTATION,
    NoiseConfig,
    Odometry,
    actuation_delta,
)

FAST = dict(
    split="val", num_scenes=1, catalog="none", sensors=("pose", "pointgoal_with_gps_compass")
)


def _expected(mean, var, low=None):
    sd = math.sqrt(var)
    a = -3.0 if low is None else max(-3.0, (low - mean) / sd)
    d = truncnorm(a, 3.0, loc=mean, scale=sd)
    return d.mean(), d.std()


def test_forward_noise_statistics_match_the_truncated_model():
    rng = np.random.default_rng(0)
    s = np.array([actuation_delta(rng, 0.25, 0.0, 1.0) for _ in range(4000)])
    (fm, fv), (lm, lv) = FORWARD_TRANSLATION
    mean_f, sd_f = _expected(fm, fv, low=-0.95 * 0.25)
    assert s[:, 0].mean() - 0.25 == pytest.approx(mean_f, abs=4 * sd_f / math.sqrt(4000))
    assert s[:, 0].std() == pytest.approx(sd_f, rel=0.06)
    mean_l, sd_l = _expected(lm, lv)
    assert s[:, 1].mean() == pytest.approx(mean_l, abs=4 * sd_l / math.sqrt(4000))
    assert (s[:, 0] > 0.25 * 0.05 - 1e-9).all()  # always moves forward


def test_turn_noise_has_the_sign_of_the_turn_and_scales_with_the_multiplier():
    rng = np.random.default_rng(1)
    turn = math.radians(10)
    left = np.array([actuation_delta(rng, 0.0, turn, 1.0)[2] for _ in range(3000)])
    right = np.array([actuation_delta(rng, 0.0, -turn, 1.0)[2] for _ in range(3000)])
    half = np.array([actuation_delta(rng, 0.0, turn, 0.5)[2] for _ in range(3000)])
    m, sd = _expected(*TURN_ROTATION, low=-0.95 * turn)
    assert left.mean() - turn == pytest.approx(m, abs=4 * sd / math.sqrt(3000))
    assert -(right.mean() + turn) == pytest.approx(m, abs=4 * sd / math.sqrt(3000))
    assert (half - turn).std() == pytest.approx(0.5 * (left - turn).std(), rel=0.1)


def test_zero_multiplier_is_exact():
    rng = np.random.default_rng(0)
    state = rng.bit_generator.state
    assert actuation_delta(rng, 0.25, 0.0, 0.0) == (0.25, 0.0, 0.0)
    assert rng.bit_generator.state == state  # no draw at all
    with pytest.raises(ValueError, match=">= 0"):
        NoiseConfig(actuation=-1)


def _rollout(**kw):
    env = IndoPointNavEnv(**FAST, **kw)
    obs, _ = env.reset(seed=3)
    out = [obs["pose"].copy()]
    poses = [(env.sim.agent.x, env.sim.agent.y, env.sim.agent.yaw)]
    for a in [MOVE_FORWARD, TURN_LEFT, MOVE_FORWARD, MOVE_FORWARD, TURN_LEFT, MOVE_FORWARD] * 3:
        obs, *_ = env.step(a)
        out.append(obs["pose"].copy())
        poses.append((env.sim.agent.x, env.sim.agent.y, env.sim.agent.yaw))
    env.close()
    return np.array(out), np.array(poses)


def test_noise_off_changes_nothing_and_noise_on_moves_differently():
    base, truth = _rollout()
    off, truth_off = _rollout(actuation_noise=0.0, odometry_noise=0.0)
    assert np.array_equal(base, off) and np.array_equal(truth, truth_off)
    noisy, truth_noisy = _rollout(actuation_noise=1.0)
    assert not np.allclose(truth, truth_noisy)
    # actuation noise alone: the pose sensor still reads the true pose
    odo, truth_odo = _rollout(odometry_noise=1.0)
    assert np.allclose(truth_odo, truth)  # no actuation noise: same true motion
    drift = np.abs(odo - base)
    assert drift[-1].max() > 0 and drift[0].max() == 0


def test_odometry_error_accumulates_like_a_random_walk():
    rng = np.random.default_rng(0)
    finals = []
    for _ in range(400):
        odo = Odometry(1.0)
        odo.reset(0.0, 0.0, 0.0)
        for _ in range(25):  # 25 pure turns of 0: only noise accumulates in heading
            odo.update((0.0, 0.0, 0.0), (0.0, 0.0, 0.0), rng)
        finals.append(odo.pose[2])
    assert np.std(finals) == pytest.approx(ODOMETRY_STD[2] * 5, rel=0.15)


@pytest.mark.parametrize("low", [None, 0.0, 0.02, 0.05])  # 0.05: the scipy fallback
def test_truncated_normal_sampler_matches_scipy_truncnorm(low):
    from scipy.stats import kstest, truncnorm

    from pointnav_env.noise import truncated_normal

    mean, var = 0.01, 0.0004
    sd = math.sqrt(var)
    a = -3.0 if low is None else max(-3.0, (low - mean) / sd)
    rng = np.random.default_rng(3)
    x = np.array([truncated_normal(rng, mean, var, low=low) for _ in range(3000)])
    assert x.min() >= mean + a * sd and x.max() <= mean + 3 * sd
    assert kstest(x, truncnorm(a, 3.0, loc=mean, scale=sd).cdf).pvalue > 0.01
    with pytest.raises(ValueError, match="empty truncation"):
        truncated_normal(rng, mean, var, low=mean + 4 * sd)


def test_info_reports_the_pose_sensor_drift():
    env = IndoPointNavEnv(**FAST, odometry_noise=3.0)
    obs, _ = env.reset(seed=5)
    x0, y0, t0 = env.sim.agent.x, env.sim.agent.y, env.sim.agent.yaw
    for a in [MOVE_FORWARD, TURN_LEFT, MOVE_FORWARD, MOVE_FORWARD] * 3:
        obs, _, _, _, info = env.step(a)
    # the true pose in the start frame (where the pose sensor reads) vs the sensor's reading
    c, s = math.cos(t0), math.sin(t0)
    dx, dy = env.sim.agent.x - x0, env.sim.agent.y - y0
    true_xy = np.array([c * dx + s * dy, -s * dx + c * dy])
    assert info["odometry_error"] == pytest.approx(
        float(np.hypot(*(obs["pose"][:2] - true_xy))), abs=1e-5
    )
    assert info["odometry_error"] > 0 and info["odometry_heading_error"] > 0
    env.close()
    clean = IndoPointNavEnv(**FAST)
    clean.reset(seed=5)
    assert "odometry_error" not in clean.step(MOVE_FORWARD)[4]
    clean.close()
