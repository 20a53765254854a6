"""Frames, units, map classes and world <-> grid conversion: the single source of truth.

Units are metres, radians and seconds inside the code; degrees appear only at user-facing edges.

World frame
    Right-handed, **Z up**, the floor at ``z = 0``. Meshes stored Y-up (glTF, Habitat scenes,
    Sweet Home 3D OBJ) are rotated into it on load with :func:`up_axis_rotation`.

Agent pose
    ``(x, y, yaw)``: position on the floor plane and heading, yaw counter-clockwise from +X.
    The camera looks along the heading.

Top-down grids
    Images: row grows toward -Y, column toward +X. A :class:`GridSpec` carries the world
    position of the top-left corner of cell (0, 0), the cell size and the shape, and converts
    between world points and cells with one pair of functions.

Egocentric local map
    128 x 128 cells at 0.025 m (3.2 m x 3.2 m) in front of the agent; the agent sits at the
    bottom-centre facing up, so row 0 is farthest ahead.

Map classes
    ``UNKNOWN = 0, OCCUPIED = 1, FREE = 2`` (IndoLayout's label convention).
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Literal

import numpy as np

# --- map classes --------------------------------------------------------------------------
UNKNOWN: int = 0
OCCUPIED: int = 1
FREE: int = 2
MAP_CLASS_NAMES: tuple[str, str, str] = ("unknown", "occupied", "free")

# --- heights of the obstacle band (OccAnt) -----------------------------------------------
OBSTACLE_MIN_HEIGHT: float = 0.2
"""Geometry lower than this above the floor does not block the agent (m)."""
OBSTACLE_MAX_HEIGHT: float = 1.5
"""Geometry higher than this above the floor does not block the agent (m)."""

# --- agent and camera (Habitat PointNav defaults) ----------------------------------------
AGENT_RADIUS: float = 0.1
AGENT_HEIGHT: float = 1.5
CAMERA_HEIGHT: float = 1.25
HFOV_DEG: float = 90.0
FORWARD_STEP: float = 0.25
TURN_ANGLE_DEG: float = 10.0
SUCCESS_DISTANCE: float = 0.2
MAX_DEPTH: float = 50.0  # m: the renderer's far plane and the depth sensor's upper bound

# --- maps --------------------------------------------------------------------------------
GLOBAL_MAP_RESOLUTION: float = 0.05
LOCAL_MAP_SIZE: int = 128
LOCAL_MAP_RESOLUTION: float = 0.025
LOCAL_MAP_EXTENT: float = LOCAL_MAP_SIZE * LOCAL_MAP_RESOLUTION  # 3.2 m

UpAxis = Literal["x", "y", "z", "-x", "-y", "-z"]


def wrap_angle(angle: float | np.ndarray) -> float | np.ndarray:
    """Wrap radians into [-pi, pi). Works on floats and arrays alike."""
    return (angle + math.pi) % (2.0 * math.pi) - math.pi


def up_axis_rotation(up: UpAxis) -> np.ndarray:
    """4 x 4 homogeneous rotation that maps a file's ``up`` axis onto the world's +Z.

    For ``"y"`` (glTF, OBJ, Habitat) this is the standard Y-up -> Z-up change
    ``(x, y, z) -> (x, -z, y)``, so a glTF's "forward" -Z becomes +Y.
    """
    table = {
        "z": np.eye(3),
        "-z": np.diag([1.0, -1.0, -1.0]),
        "y": np.array([[1.0, 0, 0], [0, 0, -1.0], [0, 1.0, 0]]),
        "-y": np.array([[1.0, 0, 0], [0, 0, 1.0], [0, -1.0, 0]]),
        "x": np.array([[0, 0, -1.0], [0, 1.0, 0], [1.0, 0, 0]]),
        "-x": np.array([[0, 0, 1.0], [0, 1.0, 0], [-1.0, 0, 0]]),
    }
    if up not in table:
        raise ValueError(f"unknown up axis {up!r}; choose one of {sorted(table)}")
    out = np.eye(4)
    out[:3, :3] = table[up]
    return out


def habitat_to_world(points: np.ndarray) -> np.ndarray:
    """Habitat's Y-up positions ``[x, y, z]`` -> our Z-up ``[x, -z, y]``. Shape (..., 3)."""
    p = np.asarray(points, dtype=np.float64)
    return np.stack([p[..., 0], -p[..., 2], p[..., 1]], axis=-1)


def world_to_habitat(points: np.ndarray) -> np.ndarray:
    """Inverse of :func:`habitat_to_world`. Shape (..., 3)."""
    p = np.asarray(points, dtype=np.float64)
    return np.stack([p[..., 0], p[..., 2], -p[..., 1]], axis=-1)


@dataclass(frozen=True)
class GridSpec:
    """A top-down grid: ``shape`` cells of ``resolution`` m, cell (0, 0) at the top-left.

    ``x_min`` is the world x of the left edge of column 0, ``y_max`` the world y of the top
    edge of row 0. Row grows toward -Y, column toward +X.
    """

    x_min: float
    y_max: float
    resolution: float
    shape: tuple[int, int]  # (rows, cols)

    def __post_init__(self) -> None:
        if self.resolution <= 0:
            raise ValueError(f"grid resolution must be positive, got {self.resolution}")
        if len(self.shape) != 2 or min(self.shape) <= 0:
            raise ValueError(f"grid shape must be two positive ints, got {self.shape}")

    @classmethod
    def covering(cls, xy_min: np.ndarray, xy_max: np.ndarray, resolution: float,
                 margin: float = 0.0) -> GridSpec:
        """The smallest grid of ``resolution`` that covers the box ``[xy_min, xy_max]``
        grown by ``margin`` metres on each side."""
        lo = np.asarray(xy_min, dtype=float) - margin
        hi = np.asarray(xy_max, dtype=float) + margin
        cols = max(1, int(math.ceil((hi[0] - lo[0]) / resolution - 1e-9)))
        rows = max(1, int(math.ceil((hi[1] - lo[1]) / resolution - 1e-9)))
        return cls(x_min=float(lo[0]), y_max=float(hi[1]), resolution=float(resolution),
                   shape=(rows, cols))

    @property
    def x_max(self) -> float:
        return self.x_min + self.shape[1] * self.resolution

    @property
    def y_min(self) -> float:
        return self.y_max - self.shape[0] * self.resolution

    def world_to_cell(self, xy: np.ndarray) -> np.ndarray:
        """World points (..., 2) [x, y] in metres -> integer cells (..., 2) [row, col].

        Cells outside the grid are returned as is; check them with :meth:`contains`.
        """
        p = np.asarray(xy, dtype=np.float64)
        if p.shape == (2,) and math.isfinite(p[0]) and math.isfinite(p[1]):  # one point: the
            return np.array([math.floor((self.y_max - p[1]) / self.resolution),  # same IEEE
                             math.floor((p[0] - self.x_min) / self.resolution)], np.int64)
        col = np.floor((p[..., 0] - self.x_min) / self.resolution)
        row = np.floor((self.y_max - p[..., 1]) / self.resolution)
        return np.stack([row, col], axis=-1).astype(np.int64)

    def cell_to_world(self, rc: np.ndarray) -> np.ndarray:
        """Cells (..., 2) [row, col] (ints or fractional) -> world points (..., 2) [x, y] of
        the cell centres, in metres."""
        c = np.asarray(rc, dtype=np.float64)
        x = self.x_min + (c[..., 1] + 0.5) * self.resolution
        y = self.y_max - (c[..., 0] + 0.5) * self.resolution
        return np.stack([x, y], axis=-1)

    def contains(self, rc: np.ndarray) -> np.ndarray:
        """Boolean (...,) whether cells (..., 2) [row, col] lie inside the grid."""
        c = np.asarray(rc)
        return (c[..., 0] >= 0) & (c[..., 0] < self.shape[0]) & (c[..., 1] >= 0) & (
            c[..., 1] < self.shape[1])

    def world_to_pixel_matrix(self) -> np.ndarray:
        """2 x 3 affine matrix mapping world [x, y, 1] to continuous pixel coordinates
        [u, v] = [col + 0.5, row + 0.5] at the cell centre convention used by OpenCV
        (pixel (u, v) = (col, row) centre at integer coordinates)."""
        r = self.resolution
        return np.array([[1.0 / r, 0.0, -self.x_min / r - 0.5],
                         [0.0, -1.0 / r, self.y_max / r - 0.5]])


def local_map_grid(pose: tuple[float, float, float] | None = None) -> np.ndarray:
    """World positions (128, 128, 2) [x, y] of the local-map cell centres for an agent pose.

    The agent stands at the bottom-centre of the map (between rows 127 and 128, at column
    64's left edge, i.e. the map's bottom edge midpoint), facing up (toward row 0).
    With ``pose=None`` the positions are in the agent frame (x forward, y left).
    """
    n, r = LOCAL_MAP_SIZE, LOCAL_MAP_RESOLUTION
    rows, cols = np.meshgrid(np.arange(n), np.arange(n), indexing="ij")
    forward = (n - rows - 0.5) * r
    left = (n / 2 - cols - 0.5) * r
    if pose is None:
        return np.stack([forward, left], axis=-1)
    x, y, yaw = pose
    c, s = math.cos(yaw), math.sin(yaw)
    return np.stack([x + c * forward - s * left, y + s * forward + c * left], axis=-1)


DIFFICULTIES: tuple[str, str, str] = ("easy", "medium", "hard")
DIFFICULTY_BANDS: dict[str, tuple[float, float]] = {
    "easy": (0.0, 5.0), "medium": (5.0, 10.0), "hard": (10.0, math.inf)}
"""Geodesic band of each difficulty, metres, ``[low, high)`` (OccAnt's evaluation split)."""


def difficulty_of(geodesic_distance: float) -> str:
    """PointNav difficulty by geodesic start-goal distance (:data:`DIFFICULTY_BANDS`):
    easy < 5 m <= medium < 10 m <= hard."""
    for name in DIFFICULTIES:
        if geodesic_distance < DIFFICULTY_BANDS[name][1]:
            return name
    return DIFFICULTIES[-1]
