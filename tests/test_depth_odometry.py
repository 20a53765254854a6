"""Depth odometry (agents.depth_odometry): scans from depth, the MAP match against known
motions, the odometry prior on degenerate and empty scans, and drift on a real trajectory."""

from __future__ import annotations

import math

import numpy as np
import pytest

from agents.depth_odometry import DepthOdometry, DepthOdometryConfig, planar_scan, scan_normals
from pointnav_env import se2


def _wall_depth(distance: float, size: int = 64) -> np.ndarray:
    """z-depth of a wall filling the view ``distance`` m ahead (every pixel hits it)."""
    return np.full((size, size), distance, np.float32)


def test_planar_scan_of_a_wall_lies_on_the_wall():
    scan = planar_scan(_wall_depth(2.0))
    assert len(scan) > 10
    np.testing.assert_allclose(scan[:, 0], 2.0, atol=1e-6)
    # 90 deg field of view: the wall spans left = -2..2 m, within the 4 m range
    assert scan[:, 1].min() < -1.8 and scan[:, 1].max() > 1.8
    assert np.abs(scan_normals(scan, 6)[:, 0]).min() > 0.99  # normals along x


def _room(n: int = 400) -> np.ndarray:
    """Points on three walls of a 4 x 3 m room around the origin (keyframe frame)."""
    t = np.linspace(0, 1, n)
    return np.concatenate([np.stack([np.full(n, 2.0), -1.5 + 3 * t], 1),      # front
                           np.stack([-2 + 4 * t, np.full(n, 1.5)], 1),        # left
                           np.stack([-2 + 4 * t, np.full(n, -1.5)], 1)])      # right


def _seen_from(points: np.ndarray, pose) -> np.ndarray:
    return se2.to_frame(pose, points)


def _key(vo: DepthOdometry, points: np.ndarray):
    vo._keyframe(np.zeros(3), np.zeros(3), points)
    return vo._key


def test_match_recovers_a_known_motion_from_a_wrong_prior():
    truth = np.array([0.21, -0.03, math.radians(8.0)])
    vo = DepthOdometry()
    key = _key(vo, _room())
    prior = truth + np.array([0.02, -0.015, math.radians(0.8)])   # a noisy odometry step
    inc, pairs = vo.match(key, _seen_from(_room(), truth), prior)
    assert pairs > 500
    np.testing.assert_allclose(inc[:2], truth[:2], atol=2e-3)
    assert abs(inc[2] - truth[2]) < math.radians(0.05)


def test_a_single_wall_keeps_the_prior_along_it_and_an_empty_scan_keeps_it_all():
    wall = np.stack([np.full(600, 2.0), np.linspace(-1.5, 1.5, 600)], 1)
    truth = np.array([0.25, 0.0, 0.0])
    prior = np.array([0.23, 0.04, 0.0])   # off by 2 cm across the wall, 4 cm along it
    vo = DepthOdometry()
    inc, _ = vo.match(_key(vo, wall), _seen_from(wall, truth), prior)
    assert abs(inc[0] - truth[0]) < 3e-3         # across the wall: observed
    assert abs(inc[1] - prior[1]) < 1e-2         # along it: unobservable, the prior stays
    empty, pairs = vo.match(_key(vo, wall), np.zeros((0, 2)), prior)
    assert pairs == 0
    np.testing.assert_array_equal(empty, prior)


def test_first_update_returns_the_sensor_and_bad_config_is_refused():
    vo = DepthOdometry()
    first = vo.update(_wall_depth(2.0), np.array([1.0, 2.0, 0.3]))
    np.testing.assert_array_equal(first, [1.0, 2.0, 0.3])
    with pytest.raises(ValueError, match="positive"):
        DepthOdometryConfig(voxel=0.0)


def test_on_a_noisy_trajectory_heading_drifts_far_less_than_odometry():
    import gymnasium as gym

    import pointnav_env  # noqa: F401 - registers the env
    from pointnav_env.follower import ShortestPathFollower, wandering_action
    from pointnav_env.sensors import episode_start, pose_in_start_frame

    env = gym.make("IndoPointNav-v0", split="train", num_scenes=1, catalog="none",
                   sensors=("depth", "pose"), actuation_noise=1.0, odometry_noise=1.0)
    u = env.unwrapped
    obs, _ = env.reset(seed=1)
    follower, rng, vo = ShortestPathFollower(u), np.random.default_rng(1), DepthOdometry()
    odo_err, vo_err = [], []
    for _ in range(150):
        a = u.sim.agent
        true = pose_in_start_frame(a.x, a.y, a.yaw, episode_start(u.episode)).astype(float)
        est = vo.update(obs["depth"], obs["pose"])
        odo_err.append(abs(math.remainder(float(obs["pose"][2]) - true[2], 2 * math.pi)))
        vo_err.append(abs(math.remainder(est[2] - true[2], 2 * math.pi)))
        obs, _, term, trunc, _ = env.step(wandering_action(follower, rng, 0.2))
        if term or trunc:
            break
    env.close()
    assert np.mean(vo_err) < 0.5 * np.mean(odo_err)


@pytest.mark.slow
def test_a_submap_closes_the_loop_when_turning_in_place():
    """Three full turns in place with 4x odometry noise: chaining keyframe to keyframe adds
    each match's heading error (measured: worse than the odometry in one of the three
    houses), matching against the recent keyframes' scans re-finds the first views."""
    from pointnav_env.env import IndoPointNavEnv
    from pointnav_env.sensors import episode_start, pose_in_start_frame

    final = {"odometry": [], "depth": [], "submap": []}
    for seed in (11, 12, 13):
        env = IndoPointNavEnv(split="val", num_scenes=1, catalog="none", odometry_noise=4.0,
                              actuation_noise=1.0, sensors=("pose", "depth"))
        obs, _ = env.reset(seed=seed)
        vos = {"depth": DepthOdometry(noise_multiplier=4.0),
               "submap": DepthOdometry(DepthOdometryConfig(submap_keyframes=30),
                                       noise_multiplier=4.0)}
        for _ in range(108):                               # 3 x 36 turns of 10 deg
            est = {k: vo.update(obs["depth"], obs["pose"]) for k, vo in vos.items()}
            est["odometry"] = np.asarray(obs["pose"], np.float64)
            a = env.sim.agent
            true = pose_in_start_frame(a.x, a.y, a.yaw, episode_start(env.episode))
            obs, *_ = env.step(2)
        env.close()
        for k, e in est.items():
            final[k].append(abs(math.remainder(e[2] - true[2], 2 * math.pi)))
    assert np.mean(final["odometry"]) > math.radians(5.0)    # the noise is real
    assert np.mean(final["submap"]) < 0.5 * np.mean(final["depth"])
    assert np.mean(final["submap"]) < math.radians(4.0)
    with pytest.raises(ValueError, match="submap_keyframes"):
        DepthOdometryConfig(submap_keyframes=-1)


def test_correction_sigma_is_the_mahalanobis_distance_of_one_odometry_step():
    vo = DepthOdometry(noise_multiplier=2.0)              # std 2 cm, 2 cm, 1 deg a step
    predicted = np.array([1.0, 2.0, math.pi / 2])          # facing +y
    moved = se2.compose(predicted, np.array([0.06, -0.02, math.radians(2.0)]))
    expected = math.sqrt((0.06 / 0.02) ** 2 + (0.02 / 0.02) ** 2 + 2.0 ** 2)
    assert vo.correction_sigma(predicted, moved) == pytest.approx(expected, rel=1e-9)
    assert vo.correction_sigma(predicted, predicted) == 0.0


@pytest.mark.parametrize("gate", [0.0, 4.0])
def test_the_gate_rejects_a_match_far_from_the_odometry_prediction(gate, monkeypatch):
    """A wrong match (here: forced to be 0.3 m and 5 deg off the odometry's prediction) is
    kept without the gate and rejected with it; a match within the gate is kept either way."""
    cfg = DepthOdometryConfig(submap_keyframes=10, gate_sigma=gate)
    vo = DepthOdometry(cfg)
    vo.update(_wall_depth(2.0), np.zeros(3))
    sensed = np.array([0.25, 0.0, 0.0])                    # the odometry: 0.25 m ahead
    wrong = np.array([0.55, 0.0, math.radians(5.0)])
    monkeypatch.setattr(vo, "match", lambda *a, **k: (wrong.copy(), 500))
    est = vo.update(_wall_depth(1.75), sensed)
    if gate:
        np.testing.assert_allclose(est, sensed, atol=1e-12)
        assert vo.rejected == 1
    else:
        np.testing.assert_allclose(est, wrong, atol=1e-12)
        assert vo.rejected == 0
    close = se2.compose(sensed, np.array([0.02, 0.01, math.radians(0.5)]))   # about 2.4 sigma
    monkeypatch.setattr(vo, "match", lambda *a, **k: (close.copy(), 500))
    np.testing.assert_allclose(vo.update(_wall_depth(1.75), sensed), close, atol=1e-12)


def test_manhattan_offset_measures_the_heading_error_against_the_walls():
    """Walls along x and y seen from a pose turned 0.3 rad: the normals rotated by a heading
    estimate 2 deg too large are 2 deg off the axes (modulo 90 deg), whatever clutter adds."""
    from agents.depth_odometry import manhattan_offset, manhattan_reference

    truth = np.array([0.4, -0.2, 0.3])
    rng = np.random.default_rng(0)
    clutter = rng.uniform(-1.4, 1.4, (120, 2))             # scattered points: random normals
    seen = _seen_from(np.concatenate([_room(), clutter]), truth)
    normals = scan_normals(seen, 6)
    err = math.radians(2.0)
    off = manhattan_offset(normals, truth[2] + err, 0.0, 5.0, 150)
    assert off == pytest.approx(err, abs=math.radians(0.1))
    # the reference from the true heading: the axes (0 modulo 90 deg)
    ref = manhattan_reference(normals, truth[2], 5.0, 150, 0.3)
    assert abs(math.remainder(ref, math.pi / 2)) < math.radians(0.1)
    # too few normals, or none near the axes: no measurement
    assert manhattan_offset(normals[:100], truth[2], 0.0, 5.0, 150) is None
    diagonal = scan_normals(_seen_from(_room(), truth + np.array([0, 0, math.pi / 4])), 6)
    assert manhattan_offset(diagonal, truth[2], 0.0, 5.0, 150) is None


@pytest.mark.slow
def test_the_manhattan_step_bounds_heading_drift_on_a_noisy_walk():
    """A 300-step noisy walk at 3x odometry noise (a house's walls are axis-aligned): with
    the Manhattan step the submap odometry's final heading error is far below the one
    without it, and the episode's wall directions are the axes (the walk starts with no
    heading error)."""
    import gymnasium as gym

    import pointnav_env  # noqa: F401 - registers the env
    from pointnav_env.follower import ShortestPathFollower, wandering_action
    from pointnav_env.sensors import episode_start, pose_in_start_frame

    errs = {"off": [], "on": []}
    for seed in (3, 4):
        env = gym.make("IndoPointNav-v0", split="train", num_scenes=2, catalog="none",
                       sensors=("depth", "pose"), actuation_noise=1.0, odometry_noise=3.0)
        u = env.unwrapped
        obs, _ = env.reset(seed=seed)
        follower, rng = ShortestPathFollower(u), np.random.default_rng(seed)
        vos = {"off": DepthOdometry(DepthOdometryConfig(submap_keyframes=60),
                                    noise_multiplier=3.0),
               "on": DepthOdometry(DepthOdometryConfig(submap_keyframes=60,
                                                       manhattan_gain=0.3),
                                   noise_multiplier=3.0)}
        for _ in range(300):
            est = {k: vo.update(obs["depth"], obs["pose"]) for k, vo in vos.items()}
            a = u.sim.agent
            true = pose_in_start_frame(a.x, a.y, a.yaw, episode_start(u.episode))
            obs, _, term, trunc, _ = env.step(wandering_action(follower, rng, 0.2))
            if term or trunc:
                break
        env.close()
        # the episode starts at a random yaw in the house: the walls are at -yaw (mod 90)
        start_yaw = float(episode_start(u.episode)[2])
        ref = vos["on"].manhattan
        assert ref is not None
        assert abs(math.remainder(ref + start_yaw, math.pi / 2)) < math.radians(0.5)
        for k, e in est.items():
            errs[k].append(abs(math.remainder(e[2] - true[2], 2 * math.pi)))
    assert np.mean(errs["on"]) < 0.5 * np.mean(errs["off"]), errs


def test_the_height_span_filter_keeps_walls_and_drops_horizontal_tops():
    """A wall 3 m ahead over the upper rows and a table top 0.5 m below the camera over the
    lower rows: without the filter both are in the scan; with a 0.1 m span only the wall,
    whose floor cells each hold a column of points."""
    from pointnav_env.conventions import CAMERA_HEIGHT
    from pointnav_env.local_maps import _pixel_rays

    size = 128
    _, up = _pixel_rays(size, size, 90.0)
    depth = np.full((size, size), 3.0, np.float32)                # the wall
    below = up < -0.5 / 3.0                                       # rays that hit the top first
    depth[below] = -0.5 / up[below]                               # z-depth of the table top
    top = CAMERA_HEIGHT - 0.5
    assert 0.2 < top < 1.5                                         # inside the obstacle band
    everything = planar_scan(depth, DepthOdometryConfig())
    walls = planar_scan(depth, DepthOdometryConfig(min_height_span=0.1))
    assert (everything[:, 0] < 2.9).sum() > 100                    # the top's cells
    assert len(walls) > 50
    np.testing.assert_allclose(walls[:, 0], 3.0, atol=1e-5)        # only the wall is left


def test_circular_mean_quarter_averages_directions_modulo_90_degrees():
    from agents.depth_odometry import circular_mean_quarter

    deg = math.radians
    # 89.5 and 0.5 deg are 1 deg apart modulo 90: their mean is 0, not 45
    assert abs(math.remainder(circular_mean_quarter([deg(89.5), deg(0.5)]), math.pi / 2)) < 1e-9
    assert circular_mean_quarter([deg(10.0), deg(12.0), deg(102.0)]) == \
        pytest.approx(deg(34.0 / 3.0), abs=1e-3)


def test_the_wall_directions_are_the_mean_of_the_first_scans():
    """With ``manhattan_reference_scans=3`` the directions are unset until the third
    structured scan, then the mean of the three scans' own directions (each measured at its
    estimated heading: here 1, -2 and 4 deg off, so the directions are 1, -2 and 4 deg off
    the axes, and their mean 1 deg)."""
    from agents.depth_odometry import manhattan_reference

    truth = np.array([0.4, -0.2, 0.3])
    scan = _seen_from(_room(), truth)
    normals = scan_normals(scan, 6)
    cfg = DepthOdometryConfig(manhattan_gain=0.1, manhattan_reference_scans=3,
                              manhattan_min_inliers=150)
    vo = DepthOdometry(cfg)
    refs = []
    for k, err in enumerate((1.0, -2.0, 4.0)):
        vo.pose = truth + np.array([0.0, 0.0, math.radians(err)])
        refs.append(manhattan_reference(normals, float(vo.pose[2]), 5.0, 150, 0.3))
        turned, _ = vo._manhattan(scan)
        assert not turned                          # no correction while the reference forms
        assert (vo.manhattan is None) == (k < 2)
    expected = math.remainder(float(np.mean(refs)), math.pi / 2)
    assert math.remainder(vo.manhattan - expected, math.pi / 2) == pytest.approx(0.0, abs=1e-6)
    assert math.degrees(math.remainder(vo.manhattan, math.pi / 2)) == pytest.approx(1.0,
                                                                                   abs=0.1)


@pytest.mark.parametrize("level", [False, True])
def test_a_levelled_keyframe_enters_the_submap_along_the_walls(level: bool):
    """A keyframe taken with a heading estimate 1.5 deg too large: unlevelled, its scan is
    placed in the submap rotated by that error; levelled, it is rotated back by its own
    Manhattan offset, so the walls lie where they are (to the noise of the normals)."""
    truth = np.array([0.4, -0.2, 0.0])                 # the room's walls along the axes
    scan = _seen_from(_room(), truth)
    cfg = DepthOdometryConfig(submap_keyframes=60, manhattan_gain=0.1,
                              manhattan_level_keyframes=level, manhattan_min_inliers=150)
    vo = DepthOdometry(cfg)
    vo.manhattan = 0.0
    wrong = truth + np.array([0.0, 0.0, math.radians(1.5)])
    vo.pose = wrong.copy()
    vo._keyframe(wrong, wrong, scan)
    placed, _ = vo._submap[-1]
    # the front wall (x = 2 in the room's frame) in the start frame: its points' spread in x
    # shows its rotation (3 m long: 1.5 deg turns it by 7.9 cm end to end)
    front = np.abs(_room()[:, 0] - 2.0) < 1e-9
    spread = np.ptp(placed[front, 0])
    if level:
        assert spread < 0.005
        np.testing.assert_allclose(placed, _room(), atol=0.005)
    else:
        assert spread == pytest.approx(3.0 * math.sin(math.radians(1.5)), abs=0.002)
