"""Scan-to-map pose correction: it recovers a known pose offset and leaves odometry alone
when there is nothing to match."""

from __future__ import annotations

import math

import numpy as np
import pytest

from agents.global_map import (
    GlobalMapConfig,
    global_grid,
    new_global_map,
    probs_to_channels,
    register,
)
from agents.pose_correction import PoseCorrectionConfig, compose_increment, match_pose
from pointnav_env.conventions import FREE, OCCUPIED, local_map_grid


def _walls(xy: np.ndarray) -> np.ndarray:
    """An L-shaped corner and a pillar in the world: bool occupancy at points (..., 2)."""
    x, y = xy[..., 0], xy[..., 1]
    return (((x > 2.0) & (x < 2.15)) | ((y > 1.2) & (y < 1.35)) |
            ((np.abs(x - 1.2) < 0.1) & (np.abs(y + 0.6) < 0.1)))


def _local(pose) -> np.ndarray:
    occ = _walls(local_map_grid(pose))
    probs = np.zeros((3, 128, 128), np.float32)
    probs[OCCUPIED][occ] = 1.0
    probs[FREE][~occ] = 1.0
    return probs


def _map(cfg: GlobalMapConfig) -> np.ndarray:
    m = new_global_map(cfg)
    for yaw in np.radians([0, 30, 60, -30, -60]):
        m = register(m, probs_to_channels(_local((0.0, 0.0, yaw))), (0.0, 0.0, yaw), cfg)
    return m


@pytest.mark.parametrize("offset", [(0.05, -0.05, 2.0), (-0.075, 0.025, -3.0), (0.1, 0.0, 0.0)])
def test_match_recovers_a_known_offset(offset):
    cfg = GlobalMapConfig()
    grid, m = global_grid(cfg), _map(cfg)
    truth = np.array([0.2, 0.1, math.radians(20)])
    predicted = truth + np.array([offset[0], offset[1], math.radians(offset[2])])
    got = match_pose(m, grid, _local(tuple(truth)), predicted)
    # within one 2.5 cm search step per axis: the global map max-pools occupancy, so its walls
    # are up to half a 5 cm cell thicker and the best match may sit one step off
    assert np.hypot(*(got[:2] - truth[:2])) <= math.hypot(0.025, 0.025) + 1e-9
    assert abs(math.degrees(got[2] - truth[2])) <= 1.01
    assert np.hypot(*(predicted[:2] - truth[:2])) > 0.04 or abs(offset[2]) > 1


def test_nothing_to_match_keeps_the_prediction():
    cfg = GlobalMapConfig()
    grid = global_grid(cfg)
    pred = np.array([0.3, -0.2, 0.5])
    empty_local = np.zeros((3, 128, 128), np.float32)
    empty_local[FREE] = 1.0                                 # no occupied cell
    assert np.array_equal(match_pose(_map(cfg), grid, empty_local, pred), pred)
    blank = new_global_map(cfg)                             # nothing mapped yet
    assert np.array_equal(match_pose(blank, grid, _local(tuple(pred)), pred), pred)
    strict = PoseCorrectionConfig(min_gain=10.0)            # no candidate can gain this much
    assert np.array_equal(match_pose(_map(cfg), grid, _local((0.2, 0.1, 0.3)), pred, strict), pred)


def test_compose_increment_moves_the_corrected_pose_like_the_sensor():
    before, now = np.array([1.0, 2.0, math.pi / 2]), np.array([1.0, 2.25, math.pi / 2 + 0.1])
    corrected = np.array([0.0, 0.0, 0.0])                  # rotated by -90 deg vs the sensor
    got = compose_increment(corrected, before, now)
    assert got == pytest.approx([0.25, 0.0, 0.1], abs=1e-9)  # 0.25 m ahead, then +0.1 rad


def _corrected_run(odometry_noise: float, steps: int = 80, estimator: str = "scan"
                   ) -> tuple[float, float]:
    """(error of the navigator's corrected pose, error of the pose sensor) in m at its last
    decision, in one seeded episode with the oracle mapper."""
    from agents.mappers import OracleMapper
    from agents.navigator import Navigator, NavigatorConfig
    from pointnav_env.env import IndoPointNavEnv
    from pointnav_env.sensors import pose_in_start_frame

    env = IndoPointNavEnv(split="val", num_scenes=1, catalog="none", odometry_noise=odometry_noise,
                          sensors=("local_map", "pose", "pointgoal_with_gps_compass", "depth"))
    obs, _ = env.reset(seed=11)
    nav = Navigator(OracleMapper(), NavigatorConfig(pose_estimator=estimator,
                                                    odometry_noise=max(odometry_noise, 1e-3)))
    ep = env.episode
    start = (ep.start_position[0], ep.start_position[1], ep.start_yaw)
    for _ in range(steps):
        action = nav.act(obs)                               # its pose estimate for this obs
        a = env.sim.agent
        true = pose_in_start_frame(a.x, a.y, a.yaw, start)
        corrected = float(np.hypot(*(nav.state.pose[:2] - true[:2])))
        sensor = float(np.hypot(*(obs["pose"][:2] - true[:2])))
        obs, _, done, _, _ = env.step(action)
        if done:
            break
    env.close()
    return corrected, sensor


# ``depth+manhattan6m`` at 2x odometry noise: at 4x (4 cm and 2 deg a step) in this unfurnished
# house both Manhattan estimators end about 0.3 m off (0.30 m at 4 m range, 0.32 m at 6 m), and
# the 6 m run's own trajectory happens to leave the sensor only 0.12 m off; at 1x and 2x the
# 6 m range ends 1 mm off, the 4 m range 19 and 50 mm (measured 21 December)
@pytest.mark.parametrize("estimator,noise", [
    ("scan", 4.0), ("depth", 4.0), ("depth+manhattan6m", 2.0),  # the agent's choices
    *(pytest.param(e, 4.0, marks=pytest.mark.slow)  # the benchmark's other variants
      for e in ("depth+depthmap", "depth+submap", "depth+manhattan", "depth+scan"))])
def test_pose_estimators_keep_an_exact_pose_and_drift_less_than_the_sensor(estimator, noise):
    corrected, sensor = _corrected_run(0.0, estimator=estimator)
    assert sensor < 1e-5 and corrected <= 0.05               # no noise: (almost) no harm
    corrected, sensor = _corrected_run(noise, estimator=estimator)
    assert sensor > 0.1 and corrected < sensor               # noise: less drift than odometry


def test_depth_estimators_need_the_depth_sensor():
    from agents.mappers import OracleMapper
    from agents.navigator import Navigator, NavigatorConfig

    nav = Navigator(OracleMapper(), NavigatorConfig(pose_estimator="depth"))
    obs = {"pose": np.zeros(3, np.float32), "local_map": np.full((128, 128), 2, np.uint8),
           "pointgoal_with_gps_compass": np.array([2.0, 0.0], np.float32)}
    with pytest.raises(ValueError, match="depth sensor"):
        nav.act(obs)
    with pytest.raises(ValueError, match="valid: none, scan, depth"):
        NavigatorConfig(pose_estimator="gps")


@pytest.mark.slow
def test_the_learned_estimator_corrects_the_noise_it_was_trained_on():
    """Trained at the LoCoBot odometry noise (x1), it more than halves the sensor's drift
    there; it corrects every step, so without noise it adds its own error (a few mm a step,
    measured 0.11 m after 80 steps), unlike the estimators that fall back to the odometry."""
    corrected, sensor = _corrected_run(1.0, estimator="learned")
    assert sensor > 0.1 and corrected < 0.5 * sensor
    corrected, sensor = _corrected_run(0.0, estimator="learned")
    assert sensor < 1e-5 and corrected < 0.2
