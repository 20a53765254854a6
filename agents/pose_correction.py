"""Pose correction by matching each local map against the global map (opt-in).

With noisy odometry the navigator's pose drifts and its map smears. A correlative scan-to-map
match corrects the pose each step: the odometry increment gives a predicted pose; a small grid
of poses around it (+-``xy_radius`` m, +-``yaw_radius_deg``) is scored by how well the local
map's occupied and free cells agree with the global map, and the best pose is taken when it
beats the prediction by ``min_gain`` (agreement: the mean over the local cells the global map knows
of +1 where it
confirms their class and -1 where it contradicts it; minus a small prior toward the
prediction). This is a classical stand-in for OccAnt's learned pose
estimator (ours; not OccAnt's method); exhaustive search written with numpy, because a few
hundred cells x a few hundred candidates is one vectorised lookup (~10 ms).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from agents.global_map import probs_to_channels
from pointnav_env import se2
from pointnav_env.conventions import LOCAL_MAP_RESOLUTION, GridSpec, wrap_angle


@dataclass(frozen=True)
class PoseCorrectionConfig:
    xy_radius: float = 0.10          # m, search half-width around the predicted position
    xy_step: float = 0.025           # m
    yaw_radius_deg: float = 3.0
    yaw_step_deg: float = 1.0
    max_points: int = 300            # local cells of each class used for the score
    min_occupied: int = 10           # fewer occupied (5 cm) local cells: nothing to match
    min_known: int = 50              # fewer local cells the global map knows: keep odometry
    min_gain: float = 0.01           # mean agreement a candidate must add over the prediction
    prior: float = 0.02              # agreement cost of moving to the edge of the window


def _sample(points: np.ndarray, n: int) -> np.ndarray:
    if len(points) <= n:
        return points
    return points[np.linspace(0, len(points) - 1, n).astype(np.int64)]


def coarse_points(local_probs: np.ndarray, resolution: float, max_points: int
                  ) -> tuple[np.ndarray, np.ndarray]:
    """The local map at the global map's ``resolution`` (2 x 2 averages for 5 cm), as the
    agent-frame centres (P, 2) of its explored cells and their occupancy in [-1, 1]
    (2 P(occ | explored) - 1), at most ``max_points`` occupied and ``max_points`` free ones.
    Matching at the global map's own resolution keeps blur the same on both sides."""
    ch = probs_to_channels(local_probs)                               # (2, 128, 128)
    f = max(1, int(round(resolution / LOCAL_MAP_RESOLUTION)))
    n = ch.shape[1] // f
    occ_e = (ch[0] * ch[1])[: n * f, : n * f].reshape(n, f, n, f).sum(axis=(1, 3))
    exp_sum = ch[1][: n * f, : n * f].reshape(n, f, n, f).sum(axis=(1, 3))
    explored, occ = exp_sum / f ** 2, occ_e / np.maximum(exp_sum, 1e-6)
    r = LOCAL_MAP_RESOLUTION * f
    rows, cols = np.meshgrid(np.arange(n), np.arange(n), indexing="ij")
    xy = np.stack([(n - rows - 0.5) * r, (n / 2 - cols - 0.5) * r], axis=-1)
    known = explored > 0.6
    v = 2.0 * occ - 1.0
    occupied, free = known & (v > 0), known & (v <= 0)
    pts = np.concatenate([_sample(xy[occupied], max_points), _sample(xy[free], max_points)])
    val = np.concatenate([_sample(v[occupied], max_points), _sample(v[free], max_points)])
    return pts, val


def match_pose(global_map: np.ndarray, grid: GridSpec, local_probs: np.ndarray,
               predicted: np.ndarray, cfg: PoseCorrectionConfig | None = None) -> np.ndarray:
    """The pose (x, y, yaw; the global map's frame, m and rad) near ``predicted`` at which the
    local map best agrees with the global map.

    Args:
        global_map: (2, N, N) ``[P(occ | explored), P(explored)]`` on ``grid``.
        local_probs: (3, 128, 128) class probabilities (unknown, occupied, free) of the local
            map, egocentric (:func:`pointnav_env.conventions.local_map_grid`).
        predicted: (3,) the pose from odometry.

    Returns ``predicted`` unchanged when the local map has too little structure, the global
    map too little overlap, or no candidate gains ``min_gain``.
    """
    cfg = cfg or PoseCorrectionConfig()
    predicted = np.asarray(predicted, np.float64)
    pts, value = coarse_points(local_probs, grid.resolution, cfg.max_points)
    if int((value > 0).sum()) < cfg.min_occupied:
        return predicted
    n_yaw = int(round(cfg.yaw_radius_deg / cfg.yaw_step_deg))
    n_xy = int(round(cfg.xy_radius / cfg.xy_step))
    yaws = predicted[2] + np.radians(cfg.yaw_step_deg * np.arange(-n_yaw, n_yaw + 1))
    steps = cfg.xy_step * np.arange(-n_xy, n_xy + 1)
    dx, dy = (a.ravel() for a in np.meshgrid(steps, steps, indexing="ij"))
    c, s = np.cos(yaws)[:, None], np.sin(yaws)[:, None]
    wx, wy = c * pts[:, 0] - s * pts[:, 1], s * pts[:, 0] + c * pts[:, 1]  # (Y, P)
    x = predicted[0] + dx[None, :, None] + wx[:, None, :]                # (Y, S, P)
    y = predicted[1] + dy[None, :, None] + wy[:, None, :]
    col = np.floor((x - grid.x_min) / grid.resolution).astype(np.int64)
    row = np.floor((grid.y_max - y) / grid.resolution).astype(np.int64)
    n_rows, n_cols = global_map.shape[1:]
    inside = (row >= 0) & (row < n_rows) & (col >= 0) & (col < n_cols)
    row, col = np.clip(row, 0, n_rows - 1), np.clip(col, 0, n_cols - 1)
    known = (global_map[1][row, col] > 0.6) & inside
    # agreement in [-1, 1] per known cell, 0 where the global map knows nothing; a small
    # prior toward the prediction breaks the ties of featureless directions (along a wall)
    n_known = known.sum(axis=-1)                                                  # (Y, S)
    agree = (known * value * (2.0 * global_map[0][row, col] - 1.0)).sum(axis=-1)
    agree = np.where(n_known >= cfg.min_known, agree / np.maximum(n_known, 1), -np.inf)
    offset = (np.hypot(dx, dy)[None, :] / max(cfg.xy_radius, 1e-9)
              + np.abs(np.arange(-n_yaw, n_yaw + 1))[:, None] / max(n_yaw, 1))
    score = agree - cfg.prior * offset
    centre = (n_yaw, len(dx) // 2)
    if n_known[centre] < cfg.min_known:
        return predicted
    best = np.unravel_index(int(np.argmax(score)), score.shape)
    if score[best] - score[centre] < cfg.min_gain:
        return predicted
    return np.array([predicted[0] + dx[best[1]], predicted[1] + dy[best[1]],
                     float(wrap_angle(yaws[best[0]]))])


def compose_increment(corrected: np.ndarray, sensed_before: np.ndarray,
                      sensed_now: np.ndarray) -> np.ndarray:
    """Apply the odometry increment ``sensed_before -> sensed_now`` (seen in the agent frame
    at ``sensed_before``) to ``corrected``: the predicted corrected pose (x, y, yaw). In
    float64: :func:`pointnav_env.sensors.pose_in_start_frame` computes the same increment but
    returns float32, whose rounding would accumulate over hundreds of steps."""
    return se2.compose(corrected, se2.relative(sensed_before, sensed_now))
