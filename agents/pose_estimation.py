"""The pose the navigator believes, from the pose sensor (noisy odometry), the depth image and
the local maps: one class for every ``pose_estimator`` of :class:`agents.navigator_config.
NavigatorConfig`, used by the navigator and by ``experiments.bench_pose``.

Sources (the increment predicts, a match corrects):

* ``none``: the pose sensor's reading.
* ``scan``: the last estimate advanced by the odometry increment, then the mapper's local map
  matched against the map built so far (:func:`agents.pose_correction.match_pose`).
* ``depth``: :class:`agents.depth_odometry.DepthOdometry` (depth scans fused with odometry).
* ``depth+scan``: the depth odometry's increment predicts, the scan match corrects.
* ``depth+depthmap``: as ``depth+scan``, but what is matched is the **depth projection's**
  local map (:class:`agents.mappers.DepthMapper`) against a map of depth projections the
  estimator keeps for itself, at its own estimates. A learned mapper's predicted map is
  neither matched nor matched against: its guesses (amodal cells, a wrong wall) move the
  estimate when they are matched against earlier guesses (``depth+scan`` with IndoLayout:
  0.53 m median pose error at STOP, docs/results.md "Noise").
* ``depth+submap``: the depth odometry matched against a submap of its last
  :data:`SUBMAP_KEYFRAMES` keyframes' scans instead of the last keyframe alone
  (:class:`agents.depth_odometry.DepthOdometry`, step 4): fine 2 cm points, never a
  mapper's prediction.
* ``depth+manhattan``: ``depth+submap`` on vertical surfaces only (floor cells whose points
  span :data:`MIN_HEIGHT_SPAN` of height: a table top seen from above fills cells in rows
  that turn with the camera, and was matched as if it were a wall) and with the Manhattan
  heading step (:class:`agents.depth_odometry.DepthOdometry`, step 6): each scan's wall
  directions, compared modulo 90 deg with the episode's first ones, pull the heading back by
  :data:`MANHATTAN_GAIN` of their offset a step; a match more than :data:`GATE_SIGMA`
  standard deviations of one step's odometry noise away from the prediction is rejected
  (step 5: a wrong match, measured, not a drift). An absolute heading reference for
  buildings whose walls run along two perpendicular directions (every generated house; most
  real ones); scans without such structure leave the heading to the submap.
* ``depth+manhattan6m``: ``depth+manhattan`` with a 6 m scan range instead of 4 m
  (:data:`FAR_RANGE`): a scan holds about one point per image column that sees a vertical
  surface within range, about 100 a frame at 4 m, and the columns that see a wall farther
  away gave none (chosen on ``train`` PointNav, 390 paired episodes:
  results/pointnav/noise_v7/).
* ``learned``: the odometry increments, each corrected by a small CNN from the two frames'
  depth scans (:mod:`agents.learned_pose`, as ANS / OccAnt's pose estimators; shipped
  weights ``agents/weights/pose_net.pt``).

Frames: every pose is (x, y, yaw) in the episode's start frame, metres and radians; local
maps are (3, 128, 128) class probabilities in the egocentric frame.
"""

from __future__ import annotations

from dataclasses import replace

import numpy as np

from agents.depth_odometry import DepthOdometry, DepthOdometryConfig
from agents.global_map import GlobalMapConfig, global_grid, probs_to_channels, register
from agents.pose_correction import PoseCorrectionConfig, compose_increment, match_pose

POSE_ESTIMATORS = ("none", "scan", "depth", "depth+scan", "depth+depthmap", "depth+submap",
                   "depth+manhattan", "depth+manhattan6m", "learned")
# the sources that correct their reading by matching a local map against a global one
MAP_MATCHING = ("scan", "depth+scan", "depth+depthmap")
SUBMAP_KEYFRAMES = 60  # chosen on train walks: results/pose/train_submap_selection/
MIN_HEIGHT_SPAN = 0.1  # m; chosen on train PointNav: results/pointnav/noise_v5/train/
MANHATTAN_GAIN = 0.1   # chosen on train PointNav: results/pointnav/noise_v5/train/
GATE_SIGMA = 6.0       # chosen on train PointNav: results/pointnav/noise_v5/train/
FAR_RANGE = 6.0        # m; chosen on train PointNav: results/pointnav/noise_v7/train*/
# the depth odometry's rules (agents.depth_odometry.DepthOdometryConfig) of each estimator
ESTIMATOR_RULES: dict[str, dict[str, float]] = {
    "depth+submap": {"submap_keyframes": SUBMAP_KEYFRAMES},
    "depth+manhattan": {"submap_keyframes": SUBMAP_KEYFRAMES,
                        "min_height_span": MIN_HEIGHT_SPAN, "manhattan_gain": MANHATTAN_GAIN,
                        "gate_sigma": GATE_SIGMA},
}
ESTIMATOR_RULES["depth+manhattan6m"] = {**ESTIMATOR_RULES["depth+manhattan"],
                                        "max_range": FAR_RANGE}


def needs_depth(source: str) -> bool:
    """Whether the pose estimator ``source`` reads the env's depth sensor."""
    return source.startswith("depth") or source == "learned"


class PoseEstimator:
    """``reset()`` per episode, then ``update(...)`` once per step, before the step's map
    update.

    Args:
        source: one of :data:`POSE_ESTIMATORS`.
        map_cfg: the geometry (and aggregation) of the maps matched against.
        search: the scan match's search window and thresholds.
        depth_odometry: the depth odometry's rules; ``odometry_noise``: the odometry noise
            multiplier its prior assumes.
        own_map: for ``scan`` / ``depth+scan``, keep a map of the local maps given to
            :meth:`update` (registered at the estimates) instead of matching against the
            caller's; the navigator passes its global map, the benchmark has none.
        learned_weights: the ``learned`` source's network (default: the shipped one).
    """

    def __init__(self, source: str = "none", map_cfg: GlobalMapConfig | None = None,
                 search: PoseCorrectionConfig | None = None,
                 depth_odometry: DepthOdometryConfig | None = None,
                 odometry_noise: float = 1.0, own_map: bool = False,
                 learned_weights: str | None = None) -> None:
        if source not in POSE_ESTIMATORS:
            raise ValueError(f"unknown pose_estimator {source!r}; valid: "
                             f"{', '.join(POSE_ESTIMATORS)}")
        self.source = source
        self.map_cfg = map_cfg or GlobalMapConfig()
        self.grid = global_grid(self.map_cfg)
        self.search = search or PoseCorrectionConfig()
        self.depth_odometry_cfg = depth_odometry or DepthOdometryConfig()
        # the estimator's own rules, where the given config leaves them at their defaults
        default = DepthOdometryConfig()
        rules = {k: v for k, v in ESTIMATOR_RULES.get(source, {}).items()
                 if getattr(self.depth_odometry_cfg, k) == getattr(default, k)}
        if rules:
            self.depth_odometry_cfg = replace(self.depth_odometry_cfg, **rules)
        self.odometry_noise = float(odometry_noise)
        self.own_map = bool(own_map) or source == "depth+depthmap"
        self._depth_mapper = None
        self._learned = None
        self.learned_weights = learned_weights
        if source == "depth+depthmap":
            from agents.mappers import DepthMapper  # lazy import: mappers import torch lazily

            self._depth_mapper = DepthMapper()
        self.reset()

    @property
    def needs_depth(self) -> bool:
        return needs_depth(self.source)

    def reset(self) -> None:
        """A new episode: no estimate, empty maps, a fresh depth odometry."""
        self.pose: np.ndarray | None = None      # (3,) the last estimate
        self.reading: np.ndarray | None = None   # (3,) the increment source's last reading
        if self.source == "learned":
            if self._learned is None:
                from agents.learned_pose import LearnedOdometry  # lazy import: torch

                self._learned = LearnedOdometry(self.learned_weights)
            self._learned.reset()
            self.odometry = self._learned
        else:
            self.odometry = (DepthOdometry(self.depth_odometry_cfg, self.odometry_noise)
                             if self.needs_depth else None)
        n = self.map_cfg.size
        self.map = np.zeros((2, n, n), np.float32) if self.own_map else None

    def update(self, observation: dict[str, np.ndarray], local: np.ndarray | None = None,
               global_map: np.ndarray | None = None) -> np.ndarray:
        """This step's pose estimate (3,) float64.

        Args:
            observation: the env's observation; reads ``pose`` (and ``depth`` for the depth
                sources).
            local: (3, 128, 128) the mapper's local map (``scan`` / ``depth+scan``).
            global_map: (2, N, N) the map to match against when not ``own_map``.
        """
        sensed = np.asarray(observation["pose"], np.float64)
        if self.needs_depth and "depth" not in observation:
            raise ValueError(f"pose_estimator={self.source!r} needs the env's depth sensor; "
                             "add 'depth' to the env's sensors")
        reading = (np.array(self.odometry.update(observation["depth"], sensed), np.float64)
                   if self.odometry is not None else sensed)
        if self.source not in MAP_MATCHING:
            pose = reading
        else:
            matched = (self._depth_mapper.predict(observation) if self._depth_mapper is not None
                       else local)
            if matched is None:
                raise ValueError(f"pose_estimator={self.source!r} needs the step's local map")
            if self.pose is None:
                pose = reading
            else:
                against = self.map if self.own_map else global_map
                pose = match_pose(against, self.grid, matched,
                                  compose_increment(self.pose, self.reading, reading),
                                  self.search)
            if self.own_map:
                register(self.map, probs_to_channels(matched), tuple(pose), self.map_cfg,
                         inplace=True)
        self.pose, self.reading = np.asarray(pose, np.float64), reading
        return self.pose
