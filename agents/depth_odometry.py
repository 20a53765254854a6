"""Depth odometry: the agent's planar motion between frames from its depth images, fused
with the (noisy) odometry increment, so that pose drift grows far slower than odometry's.

Classical, no learning (chosen by measurement against the scan-to-map matcher and the raw
odometry, ``python -m experiments.bench_pose``):

1. **Points.** Each depth image is unprojected (:func:`pointnav_env.local_maps.depth_points`)
   and the points in the obstacle band (0.2-1.5 m above the floor: walls and furniture; the
   floor carries no planar information) within ``max_range`` are projected to the floor
   plane and thinned on a ``voxel`` grid: a 2-D scan in the agent frame (x ahead, y left).
2. **Keyframe matching.** The current scan is registered to a keyframe scan by Gauss-Newton
   on point-to-line distances (each keyframe point has a normal from its neighbours, scipy's
   cKDTree), Huber-weighted, with correspondences farther than ``max_pair_distance``
   dropped. The odometry increment since the keyframe is both the initial guess and a
   Gaussian prior (information ``1 / prior_std^2``), so a degenerate scan (a single wall, a
   blank view) falls back to odometry along the directions it cannot observe, and an empty
   one gives odometry exactly. This is the maximum a posteriori SE(2) increment under those
   two noise models.
3. **Keyframes.** Matching to a keyframe instead of to the previous frame keeps the error
   from accumulating every step; a new keyframe is taken when the agent has moved more than
   ``keyframe_distance`` or turned more than ``keyframe_angle_deg`` from it, or when fewer
   than ``min_pairs`` correspondences remain.
4. **Submap** (``submap_keyframes`` > 0, the ``depth+submap`` estimator). Instead of the last
   keyframe alone, each scan is matched against the union of the last ``submap_keyframes``
   keyframes' scans, placed in the start frame at their estimated poses, with the last
   estimate advanced by this step's odometry increment as the prior (one step's noise). A
   turn in place or a return to a place seen a few keyframes ago is then matched against
   the scans seen there, instead of chaining keyframe to keyframe, whose errors add up.

5. **Gate** (``gate_sigma`` > 0): a match whose pose is more than ``gate_sigma`` standard
   deviations of one step's odometry noise from the odometry's prediction (Mahalanobis) is
   rejected and the prediction kept. Measured on ``train`` walks: 3 or 4 sigma reject good
   corrections and drift more; 6 sigma changes nothing there and rejects the rare wrong
   matches of navigating agents (an 8 cm jump on a turn, docs/results.md "Noisy PointNav").
6. **Manhattan heading** (``manhattan_gain`` > 0). Indoor walls, and the furniture standing
   along them, mostly run along two perpendicular directions. The first scan with enough
   structure fixes those directions in the start frame (the episode starts with no heading
   error); afterwards each scan's normals, rotated by the estimated heading, are compared
   with them modulo 90 deg (:func:`manhattan_offset`: a robust mean of the residuals within
   ``manhattan_window_deg``), and ``manhattan_gain`` of the offset is removed from the
   heading each step. The submap's matches are relative, so they keep a heading error once
   made; this is an absolute reference, so heading drift stays bounded where walls are seen.
   Scans without a clear pair of directions (few inliers) leave the heading alone.
   ``manhattan_reference_scans`` > 1 fixes the directions as the mean (modulo 90 deg) of
   the first that many structured scans' instead of the first one's.
7. **Levelled submap** (``manhattan_level_keyframes``). A heading error made while the walls
   were not seen (a blank view, a turn among furniture) is stored in the keyframes placed
   then, and every later match against the submap holds the estimate to it, against the
   Manhattan step (measured on a replayed ``train`` episode: a 1.2 deg error kept for 100
   steps). Levelled, each keyframe's scan enters the submap rotated about the keyframe by
   its own Manhattan offset, so the submap is aligned with the walls wherever they were
   measured, and a match corrects the heading toward them instead of holding it away.

Frames: poses (x, y, yaw) in the episode's start frame, as the ``pose`` sensor gives them;
increments via :mod:`pointnav_env.se2`.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np
from scipy.spatial import cKDTree

from pointnav_env import se2
from pointnav_env.conventions import (
    CAMERA_HEIGHT,
    HFOV_DEG,
    OBSTACLE_MAX_HEIGHT,
    OBSTACLE_MIN_HEIGHT,
    wrap_angle,
)
from pointnav_env.local_maps import depth_points


@dataclass(frozen=True)
class DepthOdometryConfig:
    """Rules of :class:`DepthOdometry` (metres, degrees at this edge). Chosen on ``train``
    houses with one-step matches (``/tmp``-free record: docs/results.md, "Noisy PointNav")."""

    max_range: float = 4.0            # m: farther points are too sparse at 128 px
    voxel: float = 0.02               # m: scan thinning grid
    max_points: int = 3000            # per scan, after thinning (evenly subsampled)
    # m: > 0 keeps only the floor cells whose points span at least this height (walls and
    # furniture sides, not horizontal tops)
    min_height_span: float = 0.0
    normal_neighbours: int = 6        # keyframe points used for each normal
    max_pair_distance: float = 0.04   # m: farther correspondences are dropped
    huber: float = 0.01               # m: residuals beyond this are down-weighted
    point_std: float = 0.01           # m: noise of one point-to-line residual
    # odometry increment noise per step (forward, lateral m, heading deg), the prior's std;
    # the env's odometry noise at multiplier 1 (pointnav_env.noise.ODOMETRY_STD)
    prior_std: tuple[float, float, float] = (0.01, 0.01, 0.5)
    iterations: int = 12
    min_pairs: int = 40               # fewer: keep the prior and take a new keyframe
    keyframe_distance: float = 0.75   # m
    keyframe_angle_deg: float = 30.0
    submap_keyframes: int = 0         # > 0: match against this many recent keyframes (step 4)
    # > 0: a match whose pose differs from the odometry's prediction by more than this many
    # standard deviations of one step's odometry noise (Mahalanobis) is rejected: the
    # prediction is kept (step 5)
    gate_sigma: float = 0.0
    manhattan_gain: float = 0.0       # > 0: step 6, the fraction of the offset removed a step
    manhattan_window_deg: float = 5.0  # residuals (mod 90 deg) counted as inliers
    manhattan_min_inliers: int = 40    # fewer inlier normals: no measurement this step
    manhattan_min_fraction: float = 0.3  # or fewer than this share of the scan's normals
    # the wall directions are the circular mean (mod 90 deg) of the first this many
    # structured scans' directions, at their estimated headings (1: the first scan alone)
    manhattan_reference_scans: int = 1
    # level the submap: each keyframe's scan is placed at its estimated heading less its own
    # Manhattan offset (when measured), so that the submap carries no heading error that
    # the match would hold the estimate to (step 7)
    manhattan_level_keyframes: bool = False
    hfov_deg: float = HFOV_DEG
    camera_height: float = CAMERA_HEIGHT

    def __post_init__(self) -> None:
        if min(self.max_range, self.voxel, self.point_std, self.max_pair_distance) <= 0 or \
                min(self.prior_std) <= 0:
            raise ValueError("max_range, voxel, point_std, max_pair_distance and prior_std "
                             "must be positive")
        if self.submap_keyframes < 0:
            raise ValueError(f"submap_keyframes must be >= 0, got {self.submap_keyframes}")
        if self.manhattan_reference_scans < 1:
            raise ValueError("manhattan_reference_scans must be >= 1, got "
                             f"{self.manhattan_reference_scans}")


def planar_scan(depth: np.ndarray, config: DepthOdometryConfig | None = None) -> np.ndarray:
    """(N, 2) float64 floor-plane points (forward, left; m) of the obstacle-band pixels of a
    depth image, thinned to one per ``voxel`` cell (the cell's mean), only the cells whose
    points span ``min_height_span`` m of height (when > 0), and at most ``max_points``."""
    c = config or DepthOdometryConfig()
    p = depth_points(depth, c.hfov_deg, c.camera_height)
    keep = (p[:, 2] >= OBSTACLE_MIN_HEIGHT) & (p[:, 2] <= OBSTACLE_MAX_HEIGHT) & (
        np.hypot(p[:, 0], p[:, 1]) <= c.max_range)
    xy = p[keep, :2].astype(np.float64)
    if len(xy) == 0:
        return np.zeros((0, 2))
    cells = np.floor(xy / c.voxel).astype(np.int64)
    _, inverse, counts = np.unique(cells, axis=0, return_inverse=True, return_counts=True)
    inverse = inverse.reshape(-1)
    sums = np.zeros((len(counts), 2))
    np.add.at(sums, inverse, xy)
    pts = sums / counts[:, None]
    if c.min_height_span > 0:
        # vertical surfaces only: a table top or a bed seen from above fills floor cells at
        # one height, in rows that follow the camera's pixel rows (they turn with the view)
        z = p[keep, 2]
        low, high = np.full(len(counts), np.inf), np.full(len(counts), -np.inf)
        np.minimum.at(low, inverse, z)
        np.maximum.at(high, inverse, z)
        pts = pts[high - low >= c.min_height_span]
    if len(pts) > c.max_points:
        pts = pts[np.linspace(0, len(pts) - 1, c.max_points).astype(np.int64)]
    return pts


def manhattan_offset(normals: np.ndarray, heading: float, reference: float,
                     window_deg: float, min_inliers: int, min_fraction: float = 0.0
                     ) -> float | None:
    """The heading offset (rad) that best aligns a scan's normal directions (N, 2) in the
    agent frame, rotated by ``heading``, with the directions ``reference`` + k * 90 deg: the
    mean of the residuals modulo 90 deg within ``window_deg`` of their mode (sought within
    3 x the window of 0, then refined within the window). ``None`` when fewer than
    ``min_inliers`` normals, or fewer than ``min_fraction`` of them, are inliers."""
    if len(normals) < min_inliers:
        return None
    quarter = math.pi / 2
    angles = np.arctan2(normals[:, 1], normals[:, 0]) + heading - reference
    res = (angles + quarter / 2) % quarter - quarter / 2          # in [-45, 45) deg
    window = math.radians(window_deg)
    centre = 0.0
    for width in (3 * window, window):
        inl = np.abs(res - centre) <= width
        if inl.sum() < max(min_inliers, min_fraction * len(res)):
            return None
        centre = float(res[inl].mean())
    return centre


def manhattan_reference(normals: np.ndarray, heading: float, window_deg: float,
                        min_inliers: int, min_fraction: float) -> float | None:
    """The directions (rad, modulo 90 deg, in the frame ``heading`` is in) that a scan's
    normals (N, 2, agent frame) line up with: the peak of their histogram modulo 90 deg
    (1 deg bins, counted within ``window_deg``), refined by :func:`manhattan_offset`; ``None``
    when fewer than ``min_inliers`` normals or ``min_fraction`` of them are near the peak."""
    if len(normals) < min_inliers:
        return None
    deg = np.degrees(np.arctan2(normals[:, 1], normals[:, 0]) + heading) % 90.0
    hist = np.bincount(np.floor(deg).astype(np.int64) % 90, minlength=90).astype(np.float64)
    w = int(round(window_deg))
    near = sum(np.roll(hist, k) for k in range(-w, w + 1))           # circular window sums
    peak = math.radians(float(np.argmax(near)) + 0.5)
    offset = manhattan_offset(normals, heading, peak, window_deg, min_inliers, min_fraction)
    return None if offset is None else peak + offset


def circular_mean_quarter(angles: list[float] | np.ndarray) -> float:
    """The mean (rad, in [0, 90) deg) of directions defined modulo 90 deg: the angle of the
    mean of their unit vectors at four times the angle, divided by four."""
    a = 4.0 * np.asarray(angles, np.float64)
    return float(math.atan2(np.sin(a).mean(), np.cos(a).mean()) / 4.0) % (math.pi / 2)


def scan_normals(points: np.ndarray, k: int) -> np.ndarray:
    """(N, 2) unit normals of a 2-D scan: the least-variance direction of each point's ``k``
    nearest neighbours (itself included)."""
    if len(points) < 3:
        return np.tile([1.0, 0.0], (len(points), 1))
    k = min(k, len(points))
    _, idx = cKDTree(points).query(points, k=k)
    nb = points[idx] - points[idx].mean(axis=1, keepdims=True)           # (N, k, 2)
    cov = np.einsum("nki,nkj->nij", nb, nb)
    _, vecs = np.linalg.eigh(cov)                                          # ascending
    return vecs[:, :, 0]


@dataclass
class _Keyframe:
    pose: np.ndarray         # estimated pose of the keyframe (start frame)
    sensed: np.ndarray       # the pose sensor's reading at the keyframe
    points: np.ndarray       # (N, 2) scan
    normals: np.ndarray
    tree: cKDTree


@dataclass
class DepthOdometry:
    """Per-episode pose estimate from depth + odometry; :meth:`update` once per step."""

    config: DepthOdometryConfig = field(default_factory=DepthOdometryConfig)
    noise_multiplier: float = 1.0     # the odometry noise level the prior assumes
    pose: np.ndarray | None = None
    last_pairs: int = 0
    rejected: int = 0                 # matches rejected by the gate this episode
    manhattan: float | None = None    # the episode's wall directions (rad, mod 90 deg)
    _key: _Keyframe | None = None
    _last_sensed: np.ndarray | None = None
    _submap: list[tuple[np.ndarray, np.ndarray]] = field(default_factory=list)
    _submap_key: _Keyframe | None = None
    _references: list[float] = field(default_factory=list)  # first scans' wall directions

    def reset(self) -> None:
        self.pose, self._key, self.last_pairs, self._last_sensed = None, None, 0, None
        self.rejected, self.manhattan = 0, None
        self._submap, self._submap_key, self._references = [], None, []

    def _keyframe(self, pose: np.ndarray, sensed: np.ndarray, scan: np.ndarray,
                  normals: np.ndarray | None = None) -> None:
        """Make ``scan`` the keyframe at ``pose`` (``normals``: its normals, if this step
        already computed them)."""
        if normals is None:
            normals = scan_normals(scan, self.config.normal_neighbours)
        submap = self.config.submap_keyframes > 0   # then only the submap's tree is queried
        self._key = _Keyframe(pose.copy(), sensed.copy(), scan, normals,
                              cKDTree(scan) if len(scan) and not submap else None)
        if submap:
            # the scan and its normals in the start frame, at the keyframe's estimated pose
            # (less its own Manhattan offset when levelling, step 7)
            yaw = float(pose[2]) - (self._level_offset(normals, float(pose[2])) or 0.0)
            cos, sin = math.cos(yaw), math.sin(yaw)
            rot = np.array([[cos, sin], [-sin, cos]])       # row vectors: p @ rot = R p
            if len(scan):
                self._submap.append((scan @ rot + pose[:2], normals @ rot))
            self._submap = self._submap[-self.config.submap_keyframes:]
            if self._submap:
                pts = np.concatenate([p for p, _ in self._submap])
                nrm = np.concatenate([n for _, n in self._submap])
                self._submap_key = _Keyframe(np.zeros(3), np.zeros(3), pts, nrm, cKDTree(pts))
            else:
                self._submap_key = None

    def update(self, depth: np.ndarray, sensed: np.ndarray) -> np.ndarray:
        """The estimated pose (3,) for this step from its depth image (H, W[, 1]) m and the
        pose sensor's (noisy) reading ``sensed`` (x, y, yaw)."""
        sensed = np.asarray(sensed, np.float64)
        scan = planar_scan(depth, self.config)
        if self.pose is None or self._key is None:
            self.pose, self._last_sensed = sensed.copy(), sensed.copy()
            _, normals = self._manhattan(scan)
            self._keyframe(self.pose, sensed, scan, normals)
            return self.pose
        key = self._key
        predicted = se2.compose(self.pose, se2.relative(self._last_sensed, sensed))
        if self._submap_key is not None:
            # the submap is in the start frame: the prior is the prediction, one step's noise
            pose, self.last_pairs = self.match(self._submap_key, scan, predicted, steps=1.0)
            inc = se2.relative(key.pose, pose)
        else:
            prior = se2.relative(key.sensed, sensed)     # odometry increment since the key
            # start from the last estimate advanced by this step's odometry increment:
            # closer than the prior, whose error grows with the steps since the keyframe
            inc, self.last_pairs = self.match(key, scan, prior, se2.relative(key.pose, predicted))
        c = self.config
        pose = se2.compose(key.pose, inc)
        if c.gate_sigma > 0 and self.correction_sigma(predicted, pose) > c.gate_sigma:
            self.rejected += 1
            pose, inc = predicted, se2.relative(key.pose, predicted)
        self.pose, self._last_sensed = pose, sensed.copy()
        turned, normals = self._manhattan(scan)
        if turned:
            # the keyframe moves with the estimate (the correction is rigid about the agent),
            # so that the increment since it, and the odometry prior, stay as matched
            key.pose = se2.compose(self.pose, se2.relative(pose, key.pose))
        if (math.hypot(inc[0], inc[1]) > c.keyframe_distance
                or abs(inc[2]) > math.radians(c.keyframe_angle_deg)
                or self.last_pairs < c.min_pairs):
            self._keyframe(self.pose, sensed, scan, normals)
        return self.pose

    def _manhattan(self, scan: np.ndarray) -> tuple[bool, np.ndarray | None]:
        """Step 6 on this step's scan: fix the episode's wall directions (the first scan with
        enough structure) or pull the heading toward them. Returns whether the heading
        changed, and the scan's normals when they were computed (else ``None``)."""
        c = self.config
        if c.manhattan_gain <= 0 or len(scan) < c.manhattan_min_inliers:
            return False, None
        normals = scan_normals(scan, c.normal_neighbours)
        if self.manhattan is None:
            ref = manhattan_reference(normals, float(self.pose[2]), c.manhattan_window_deg,
                                      c.manhattan_min_inliers, c.manhattan_min_fraction)
            if ref is not None:
                self._references.append(ref)
                if len(self._references) >= c.manhattan_reference_scans:
                    refs = self._references   # one scan: its direction as measured
                    self.manhattan = refs[0] if len(refs) == 1 else circular_mean_quarter(refs)
            return False, normals
        offset = manhattan_offset(normals, float(self.pose[2]), self.manhattan,
                                  c.manhattan_window_deg, c.manhattan_min_inliers,
                                  c.manhattan_min_fraction)
        if offset is None:
            return False, normals
        self.pose = self.pose.copy()
        self.pose[2] = float(wrap_angle(self.pose[2] - c.manhattan_gain * offset))
        return True, normals

    def _level_offset(self, normals: np.ndarray, heading: float) -> float | None:
        """Step 7: the Manhattan offset (rad) of a keyframe's scan (normals (N, 2), agent
        frame) at the estimated ``heading`` (rad), when levelling is on and it is measured;
        else ``None``."""
        c = self.config
        if not c.manhattan_level_keyframes or self.manhattan is None:
            return None
        return manhattan_offset(normals, heading, self.manhattan,
                                c.manhattan_window_deg, c.manhattan_min_inliers,
                                c.manhattan_min_fraction)

    def _step_std(self) -> np.ndarray:
        """(3,) one step's odometry noise std (forward m, lateral m, heading rad) at the
        assumed noise level."""
        c = self.config
        return np.array([c.prior_std[0], c.prior_std[1], math.radians(c.prior_std[2])]) * \
            max(self.noise_multiplier, 1e-3)

    def correction_sigma(self, predicted: np.ndarray, pose: np.ndarray) -> float:
        """How far ``pose`` is from the odometry's ``predicted`` pose, in standard deviations
        of one step's odometry noise (Mahalanobis distance in the predicted frame)."""
        d = se2.relative(predicted, pose)
        return float(np.sqrt(np.sum((d / self._step_std()) ** 2)))

    def match(self, key: _Keyframe, scan: np.ndarray, prior: np.ndarray,
              guess: np.ndarray | None = None, steps: float | None = None
              ) -> tuple[np.ndarray, int]:
        """The MAP increment (3,) of ``scan``'s frame in the keyframe's frame, and the
        number of correspondences used at the last iteration. ``guess`` (default: the
        prior) starts the iterations; the correspondence gate shrinks from 3x to 1x
        ``max_pair_distance`` over the first third of them. The prior's std grows with the
        steps since the keyframe (random walk): ``steps``, estimated from the prior's size
        when not given."""
        c = self.config
        xi = np.asarray(prior if guess is None else guess, np.float64).copy()
        if steps is None:
            steps = max(1.0, math.hypot(prior[0], prior[1]) / 0.25 + abs(prior[2])
                        / math.radians(10.0))
        std = self._step_std() * math.sqrt(steps)
        w_prior = np.diag(1.0 / std ** 2)
        if key.tree is None or len(scan) == 0:
            return xi, 0
        pairs = 0
        for it in range(c.iterations):
            gate = c.max_pair_distance * max(1.0, 3.0 - 6.0 * it / max(c.iterations, 1))
            cos, sin = math.cos(xi[2]), math.sin(xi[2])
            p = scan @ np.array([[cos, sin], [-sin, cos]]) + xi[:2]
            dist, idx = key.tree.query(p, distance_upper_bound=gate)
            ok = np.isfinite(dist)
            pairs = int(ok.sum())
            if pairs < 3:
                break
            q, n, s, pp = key.points[idx[ok]], key.normals[idx[ok]], scan[ok], p[ok]
            r = np.einsum("ij,ij->i", n, pp - q)                       # point-to-line
            dp = np.stack([-sin * s[:, 0] - cos * s[:, 1], cos * s[:, 0] - sin * s[:, 1]], -1)
            jac = np.stack([n[:, 0], n[:, 1], np.einsum("ij,ij->i", n, dp)], -1)
            a = np.abs(r)
            w = np.where(a <= c.huber, 1.0, c.huber / np.maximum(a, 1e-12)) / c.point_std ** 2
            h = (jac * w[:, None]).T @ jac + w_prior
            g = (jac * w[:, None]).T @ r + w_prior @ _diff(xi, prior)
            step = np.linalg.solve(h, g)
            xi = xi - step
            xi[2] = float(wrap_angle(xi[2]))
            if gate <= c.max_pair_distance and np.abs(step[:2]).max() < 1e-5 \
                    and abs(step[2]) < 1e-6:
                break
        return xi, pairs


def _diff(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    d = np.asarray(a, np.float64) - np.asarray(b, np.float64)
    d[2] = float(wrap_angle(d[2]))
    return d
