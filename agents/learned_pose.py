"""A learned pose estimator, as Active Neural SLAM's and OccAnt's: a small CNN that regresses
the correction to the noisy odometry increment between two consecutive frames.

Input (:func:`pair_input`): the two frames' depth scans (:func:`agents.depth_odometry.
planar_scan`: obstacle-band points projected to the floor) rasterised in the frame the
odometry predicts for the current step. The previous scan is moved by the odometry increment
``u``, so if ``u`` were exact both rasters would show the same walls at the same cells; what
is left is the odometry's error, a shift of a few cells and a small rotation. Channels:
previous scan, current scan, then two coordinate channels (CoordConv), so that the network
can tell a rotation (a shift that grows with the distance) from a translation.

Output: ``r`` = the true increment seen from the odometry's, ``true = compose(u, r)``,
(forward m, left m, yaw rad), predicted in units of the odometry noise's per-step standard
deviation (:data:`pointnav_env.noise.ODOMETRY_STD`). A blank view gives no evidence, and the
mean-squared-error optimum there is ``r = 0``: the odometry.

Frames: scans and increments in the agent frame (x ahead, y left, metres); poses (x, y, yaw)
in the episode's start frame, as the ``pose`` sensor gives them.
"""

from __future__ import annotations

import json
from dataclasses import asdict, dataclass
from pathlib import Path
from typing import Any

import numpy as np
import torch
from torch import nn

from agents.depth_odometry import DepthOdometryConfig, planar_scan
from pointnav_env import se2
from pointnav_env.noise import ODOMETRY_STD

FORMAT = "indopointnav-posenet-v1"
WEIGHTS = Path(__file__).resolve().parent / "weights" / "pose_net.pt"
RESIDUAL_STD = np.asarray(ODOMETRY_STD, np.float64)  # (forward m, left m, yaw rad) per step


@dataclass(frozen=True)
class PoseNetConfig:
    """Raster geometry (cells, metres) and width of :class:`PoseNet`."""

    grid: int = 96            # cells per side
    cell: float = 0.03        # m: the raster covers 0..2.88 m ahead, +-1.44 m to the side
    width: int = 32           # channels of the first convolution (then 2x, 4x, 4x)
    hidden: int = 256

    def __post_init__(self) -> None:
        if self.grid < 16 or self.grid % 16 or self.cell <= 0 or self.width < 1:
            raise ValueError(f"grid must be a multiple of 16 (>= 16), cell and width positive; "
                             f"got {self}")


def rasterise(points: np.ndarray, cfg: PoseNetConfig) -> np.ndarray:
    """(grid, grid) float32 raster of agent-frame points (N, 2) m: each point is split
    bilinearly among its four nearest cell centres (so a shift of a fraction of a cell
    changes the raster), then clipped to 1. Row 0 is the farthest row ahead, column 0 the
    leftmost; points outside the raster are dropped."""
    g = cfg.grid
    out = np.zeros((g + 1) * (g + 1), np.float32)
    if len(points):
        row = (g * cfg.cell - points[:, 0]) / cfg.cell - 0.5     # continuous cell indices
        col = (g * cfg.cell / 2 - points[:, 1]) / cfg.cell - 0.5
        ok = (row >= 0) & (row < g - 1) & (col >= 0) & (col < g - 1)
        row, col = row[ok], col[ok]
        r0, c0 = np.floor(row).astype(np.int64), np.floor(col).astype(np.int64)
        fr, fc = (row - r0).astype(np.float32), (col - c0).astype(np.float32)
        idx = np.concatenate([(r0 + dr) * (g + 1) + c0 + dc for dr in (0, 1) for dc in (0, 1)])
        w = np.concatenate([(1 - fr) * (1 - fc), (1 - fr) * fc, fr * (1 - fc), fr * fc])
        out = np.bincount(idx, weights=w, minlength=out.size).astype(np.float32)
    return np.minimum(out.reshape(g + 1, g + 1)[:g, :g], 1.0)


def move_points(points: np.ndarray, increment: np.ndarray) -> np.ndarray:
    """(N, 2) points of the previous frame seen from the frame reached by ``increment``
    (forward, left, yaw) expressed in the previous frame."""
    if len(points) == 0:
        return points
    return se2.to_frame(increment, points)


def pair_input(previous: np.ndarray, current: np.ndarray, increment: np.ndarray,
               cfg: PoseNetConfig) -> np.ndarray:
    """(2, grid, grid) float32: the previous scan moved by the odometry ``increment`` and the
    current scan, both rasterised in the predicted current frame."""
    return np.stack([rasterise(move_points(previous, increment), cfg), rasterise(current, cfg)])


class PoseNet(nn.Module):
    """(B, 2, G, G) rasters -> (B, 3) the odometry correction in noise-std units."""

    def __init__(self, cfg: PoseNetConfig | None = None) -> None:
        super().__init__()
        self.cfg = cfg or PoseNetConfig()
        w, g = self.cfg.width, self.cfg.grid
        lin = torch.linspace(-1.0, 1.0, g)
        self.register_buffer("coords", torch.stack(torch.meshgrid(lin, lin, indexing="ij"))[None],
                             persistent=False)

        def block(cin: int, cout: int, k: int) -> nn.Sequential:
            return nn.Sequential(nn.Conv2d(cin, cout, k, stride=2, padding=k // 2, bias=False),
                                 nn.BatchNorm2d(cout), nn.ReLU(inplace=True))

        self.features = nn.Sequential(block(4, w, 5), block(w, 2 * w, 3), block(2 * w, 4 * w, 3),
                                      block(4 * w, 4 * w, 3))
        self.head = nn.Sequential(nn.Flatten(), nn.Linear(4 * w * (g // 16) ** 2, self.cfg.hidden),
                                  nn.ReLU(inplace=True), nn.Linear(self.cfg.hidden, 3))

    def forward(self, rasters: torch.Tensor) -> torch.Tensor:
        coords = self.coords.expand(rasters.shape[0], -1, -1, -1)
        return self.head(self.features(torch.cat([rasters, coords], 1)))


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
    except Exception as e:  # noqa: BLE001 - torch raises many kinds on a bad file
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
        x = torch.from_numpy(pair_input(previous, current, increment, self.model.cfg))[None]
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
