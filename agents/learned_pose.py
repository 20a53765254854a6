"""A learned pose estimator, as Active Neural SLAM's and OccAnt's: a small network that
regresses the correction to the noisy odometry increment between two consecutive frames.

Input (:func:`pair_features`): a **correlation volume** of the two frames' depth scans
(:func:`agents.depth_odometry.planar_scan`: obstacle-band points projected to the floor),
as learned visual odometry builds one (FlowNet's correlation layer, here over SE(2)). The
current scan is rasterised at 1 cm and blurred (a Gaussian of ``blur`` m); the previous scan
is moved by the odometry increment ``u`` and then by each of ``K = shifts^2 x turns``
candidate corrections around it (+-``max_shift`` m, +-``max_turn`` rad: three standard
deviations of the odometry noise), and each candidate scores the mean blurred raster value
under the moved points: how well the walls line up. The network is a small MLP on the
volume (normalised by its peak), the peak and the two scans' sizes (``log1p`` of the point
counts), so that it can learn when the volume is flat (a blank wall) and trust the odometry.

A first version regressed the correction from the two rasters with a CNN; trained on the
same pairs it did not learn in 2 epochs (held-out loss 0.996 against 1.0 for "no
correction", docs/results.md "Pose estimators"), so the network got the correlation built in.

Output: ``r`` = the true increment seen from the odometry's, ``true = compose(u, r)``,
(forward m, left m, yaw rad), predicted in units of the odometry noise's per-step standard
deviation (:data:`pointnav_env.noise.ODOMETRY_STD`). A blank view gives no evidence, and the
mean-squared-error optimum there is ``r = 0``: the odometry.

Frames: scans and increments in the agent frame (x ahead, y left, metres); poses (x, y, yaw)
in the episode's start frame, as the ``pose`` sensor gives them.
"""

from __future__ import annotations

import functools
import json
import math
from dataclasses import asdict, dataclass
from pathlib import Path
from typing import Any

import cv2
import numpy as np
import torch
from torch import nn

from agents.depth_odometry import DepthOdometryConfig, planar_scan
from pointnav_env import se2
from pointnav_env.noise import ODOMETRY_STD

FORMAT = "indopointnav-posenet-v2"
WEIGHTS = Path(__file__).resolve().parent / "weights" / "pose_net.pt"
RESIDUAL_STD = np.asarray(ODOMETRY_STD, np.float64)  # (forward m, left m, yaw rad) per step


@dataclass(frozen=True)
class PoseNetConfig:
    """Correlation-volume geometry (metres, radians, cells) and the MLP's width."""

    cell: float = 0.01           # m: raster of the current scan
    extent: float = 4.0          # m: the raster covers 0..extent ahead, +-extent / 2 aside
    blur: float = 0.015          # m: Gaussian sigma of the raster
    shifts: int = 7              # candidates per translation axis
    max_shift: float = 0.03      # m: 3 x the odometry's per-step std
    turns: int = 7
    max_turn: float = math.radians(1.5)
    hidden: int = 256

    def __post_init__(self) -> None:
        if min(self.cell, self.extent, self.blur, self.max_shift, self.max_turn) <= 0 or \
                self.shifts < 2 or self.turns < 2 or self.hidden < 1:
            raise ValueError(f"cell, extent, blur, max_shift and max_turn must be positive, "
                             f"shifts and turns >= 2; got {self}")

    @property
    def volume(self) -> int:
        return self.shifts * self.shifts * self.turns

    @property
    def features(self) -> int:
        return self.volume + 3


def blurred_raster(points: np.ndarray, cfg: PoseNetConfig) -> np.ndarray:
    """(R, R) float32 raster of agent-frame points (N, 2) m at ``cell`` (row 0 = ``extent``
    ahead, column 0 = ``extent / 2`` to the left), each point split bilinearly among the
    four nearest cell centres (no half-cell quantisation), Gaussian-blurred and scaled so
    that an isolated point peaks at about 1."""
    n = int(round(cfg.extent / cfg.cell))
    ras = np.zeros((n, n), np.float32)
    if len(points):   # each point split bilinearly among its 4 nearest cell centres
        row = (cfg.extent - points[:, 0]) / cfg.cell - 0.5
        col = (cfg.extent / 2 - points[:, 1]) / cfg.cell - 0.5
        ok = (row >= 0) & (row < n - 1) & (col >= 0) & (col < n - 1)
        row, col = row[ok], col[ok]
        r0, c0 = np.floor(row).astype(np.int64), np.floor(col).astype(np.int64)
        fr, fc = row - r0, col - c0
        idx = np.concatenate([(r0 + dr) * n + c0 + dc for dr in (0, 1) for dc in (0, 1)])
        w = np.concatenate([(1 - fr) * (1 - fc), (1 - fr) * fc, fr * (1 - fc), fr * fc])
        ras = np.minimum(np.bincount(idx, weights=w, minlength=n * n), 1.0).astype(
            np.float32).reshape(n, n)
    sigma = cfg.blur / cfg.cell
    ras = cv2.GaussianBlur(ras, (0, 0), sigma)
    return ras * (2 * math.pi * sigma ** 2)


@functools.lru_cache(maxsize=8)
def _candidates(cfg: PoseNetConfig) -> np.ndarray:
    s = np.linspace(-cfg.max_shift, cfg.max_shift, cfg.shifts)
    t = np.linspace(-cfg.max_turn, cfg.max_turn, cfg.turns)
    tt, xx, yy = np.meshgrid(t, s, s, indexing="ij")
    out = np.stack([xx.ravel(), yy.ravel(), tt.ravel()], -1)
    out.setflags(write=False)
    return out


def candidates(cfg: PoseNetConfig) -> np.ndarray:
    """(K, 3) candidate corrections (forward m, left m, yaw rad), turn-major; read-only,
    computed once per config."""
    return _candidates(cfg)


def correlation_volume(previous: np.ndarray, current: np.ndarray, increment: np.ndarray,
                       cfg: PoseNetConfig) -> np.ndarray:
    """(K,) float32 mean blurred-raster value of the current scan under the previous scan's
    points moved by the odometry ``increment`` and then by each candidate correction
    (:func:`candidates`): the previous points seen from ``compose(increment, r_k)``."""
    cand = candidates(cfg).astype(np.float32)
    if len(previous) == 0 or len(current) == 0:
        return np.zeros(len(cand), np.float32)
    ras = blurred_raster(current, cfg)
    n = ras.shape[0]
    p = se2.to_frame(increment, previous).astype(np.float32)            # (N, 2) predicted
    cos, sin = np.cos(cand[:, 2]), np.sin(cand[:, 2])
    dx, dy = p[None, :, 0] - cand[:, None, 0], p[None, :, 1] - cand[:, None, 1]
    qx, qy = cos[:, None] * dx + sin[:, None] * dy, -sin[:, None] * dx + cos[:, None] * dy
    row = (cfg.extent - qx) / cfg.cell - 0.5                            # continuous cells
    col = (cfg.extent / 2 - qy) / cfg.cell - 0.5
    ok = (row >= 0) & (row < n - 1) & (col >= 0) & (col < n - 1)
    r0, c0 = np.floor(np.where(ok, row, 0)).astype(np.int64), \
        np.floor(np.where(ok, col, 0)).astype(np.int64)
    fr, fc = np.where(ok, row, 0) - r0, np.where(ok, col, 0) - c0
    val = (ras[r0, c0] * (1 - fr) * (1 - fc) + ras[r0, c0 + 1] * (1 - fr) * fc
           + ras[r0 + 1, c0] * fr * (1 - fc) + ras[r0 + 1, c0 + 1] * fr * fc) * ok
    return (val.sum(1) / len(previous)).astype(np.float32)


def pair_features(previous: np.ndarray, current: np.ndarray, increment: np.ndarray,
                  cfg: PoseNetConfig) -> np.ndarray:
    """(features,) float32: the correlation volume over its peak, the peak, and
    ``log1p`` of both scans' point counts."""
    vol = correlation_volume(previous, current, increment, cfg)
    peak = float(vol.max()) if len(vol) else 0.0
    return np.concatenate([vol / max(peak, 1e-6), [peak, math.log1p(len(previous)),
                                                    math.log1p(len(current))]]).astype(np.float32)


class PoseNet(nn.Module):
    """(B, features) -> (B, 3) the odometry correction in noise-std units."""

    def __init__(self, cfg: PoseNetConfig | None = None) -> None:
        super().__init__()
        self.cfg = cfg or PoseNetConfig()
        h = self.cfg.hidden
        self.net = nn.Sequential(nn.Linear(self.cfg.features, h), nn.ReLU(inplace=True),
                                 nn.Linear(h, h // 2), nn.ReLU(inplace=True), nn.Linear(h // 2, 3))

    def forward(self, features: torch.Tensor) -> torch.Tensor:
        return self.net(features)


def save_pose_net(path: str | Path, model: PoseNet, meta: dict[str, Any]) -> Path:
    """Write a self-describing checkpoint atomically (config, state dict, ``meta``)."""
    p = Path(path)
    p.parent.mkdir(parents=True, exist_ok=True)
    tmp = p.with_suffix(p.suffix + ".tmp")
    torch.save({"format": FORMAT, "config": asdict(model.cfg), "state_dict": model.state_dict(),
                "meta": meta}, tmp)
    tmp.replace(p)
    return p


def load_pose_net(path: str | Path | None = None) -> tuple[PoseNet, dict[str, Any]]:
    """The network (eval mode) and its ``meta``; clear errors for a missing, corrupt or
    foreign file."""
    p = Path(path) if path is not None else WEIGHTS
    if not p.is_file():
        raise FileNotFoundError(f"pose network {p} does not exist; train it with `python -m "
                                "experiments.train_pose --ship`")
    try:
        blob = torch.load(p, map_location="cpu", weights_only=False)
    except Exception as e:
        raise ValueError(f"{p} is corrupt or not a torch file ({e}); retrain it with "
                         "`python -m experiments.train_pose --ship`") from e
    if not isinstance(blob, dict) or blob.get("format") != FORMAT:
        raise ValueError(f"{p} is not a {FORMAT} checkpoint; retrain it with "
                         "`python -m experiments.train_pose --ship`")
    model = PoseNet(PoseNetConfig(**blob["config"]))
    model.load_state_dict(blob["state_dict"])
    return model.eval(), dict(blob.get("meta", {}))


class LearnedOdometry:
    """Per-episode pose from the odometry increments, each corrected by :class:`PoseNet`;
    :meth:`update` once per step (the same protocol as :class:`agents.depth_odometry.
    DepthOdometry`)."""

    def __init__(self, path: str | Path | None = None, model: PoseNet | None = None,
                 scan: DepthOdometryConfig | None = None) -> None:
        self.model = model.eval() if model is not None else load_pose_net(path)[0]
        self.scan_cfg = scan or DepthOdometryConfig()
        self.reset()

    def reset(self) -> None:
        self.pose: np.ndarray | None = None
        self._scan: np.ndarray | None = None
        self._sensed: np.ndarray | None = None

    @torch.no_grad()
    def correction(self, previous: np.ndarray, current: np.ndarray,
                   increment: np.ndarray) -> np.ndarray:
        """(3,) the predicted correction ``r`` (m, m, rad) of an odometry increment."""
        x = torch.from_numpy(pair_features(previous, current, increment, self.model.cfg))[None]
        return self.model(x)[0].double().numpy() * RESIDUAL_STD

    def update(self, depth: np.ndarray, sensed: np.ndarray) -> np.ndarray:
        """The estimated pose (3,) for this step from its depth image (H, W[, 1]) m and the
        pose sensor's reading ``sensed`` (x, y, yaw)."""
        sensed = np.asarray(sensed, np.float64)
        scan = planar_scan(depth, self.scan_cfg)
        if self.pose is None:
            self.pose = sensed.copy()
        else:
            u = se2.relative(self._sensed, sensed)
            self.pose = se2.compose(self.pose, se2.compose(u, self.correction(self._scan, scan, u)))
        self._scan, self._sensed = scan, sensed.copy()
        return self.pose


def shipped_info(path: Path = WEIGHTS) -> dict[str, Any]:
    """The shipped network's manifest (``pose_net.json`` beside it), or {} if absent."""
    m = path.with_suffix(".json")
    return json.loads(m.read_text()) if m.is_file() else {}
