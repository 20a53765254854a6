"""SE(2) frame math, written once: poses (x, y, yaw) in metres and radians, yaw
counter-clockwise from +X (``pointnav_env.conventions``), and points (x, y).

A pose ``a`` is also the frame it stands in: x ahead, y to the left. Then

- ``compose(a, d)`` is the pose reached by moving by ``d`` expressed in ``a``'s frame
  (odometry increments, noisy actuation);
- ``relative(a, b)`` is ``b`` seen from ``a`` (the inverse: ``compose(a, relative(a, b)) == b``),
  e.g. a world pose in an episode's start frame;
- ``to_frame(a, p)`` / ``from_frame(a, p)`` move points (..., 2) into and out of ``a``'s
  frame; ``polar_in_frame`` gives (distance, bearing) as the pointgoal sensor does.

Every function works in float64 and wraps yaw to [-pi, pi); callers cast where they need
float32 (sensors), so that rounding never accumulates in integrations.
"""

from __future__ import annotations

import math
from collections.abc import Sequence

import numpy as np

from pointnav_env.conventions import wrap_angle

__all__ = ["compose", "from_frame", "from_polar", "inverse", "polar_in_frame", "relative",
           "to_frame", "wrap_angle"]

PoseLike = Sequence[float] | np.ndarray


def _pose(p: PoseLike) -> tuple[float, float, float]:
    x, y, t = (float(v) for v in p[:3])
    return x, y, t


def compose(a: PoseLike, d: PoseLike) -> np.ndarray:
    """(3,) ``a`` followed by the increment ``d`` = (forward, left, dyaw) in ``a``'s frame."""
    x, y, t = _pose(a)
    f, l, dt = _pose(d)
    c, s = math.cos(t), math.sin(t)
    return np.array([x + c * f - s * l, y + s * f + c * l, float(wrap_angle(t + dt))])


def inverse(a: PoseLike) -> np.ndarray:
    """(3,) the pose ``i`` with ``compose(a, i) == (0, 0, 0)``."""
    x, y, t = _pose(a)
    c, s = math.cos(t), math.sin(t)
    return np.array([-c * x - s * y, s * x - c * y, float(wrap_angle(-t))])


def relative(a: PoseLike, b: PoseLike) -> np.ndarray:
    """(3,) ``b`` expressed in ``a``'s frame: (forward, left, yaw difference)."""
    x, y, t = _pose(a)
    bx, by, bt = _pose(b)
    dx, dy = bx - x, by - y
    c, s = math.cos(t), math.sin(t)
    return np.array([c * dx + s * dy, -s * dx + c * dy, float(wrap_angle(bt - t))])


def to_frame(a: PoseLike, points: np.ndarray) -> np.ndarray:
    """(..., 2) world points -> (forward, left) in ``a``'s frame."""
    x, y, t = _pose(a)
    p = np.asarray(points, float)
    dx, dy = p[..., 0] - x, p[..., 1] - y
    c, s = math.cos(t), math.sin(t)
    return np.stack([c * dx + s * dy, -s * dx + c * dy], axis=-1)


def from_frame(a: PoseLike, points: np.ndarray) -> np.ndarray:
    """(..., 2) (forward, left) points in ``a``'s frame -> world points."""
    x, y, t = _pose(a)
    p = np.asarray(points, float)
    c, s = math.cos(t), math.sin(t)
    return np.stack([x + c * p[..., 0] - s * p[..., 1], y + s * p[..., 0] + c * p[..., 1]],
                    axis=-1)


def polar_in_frame(a: PoseLike, point: PoseLike) -> np.ndarray:
    """(2,) (rho m, phi rad CCW, 0 = straight ahead) of a world point seen from ``a``."""
    f, l = to_frame(a, np.asarray(point[:2], float))
    return np.array([math.hypot(f, l), math.atan2(l, f)])


def from_polar(a: PoseLike, rho: float, phi: float) -> np.ndarray:
    """(2,) the world point at distance ``rho`` and bearing ``phi`` from ``a``."""
    x, y, t = _pose(a)
    return np.array([x + rho * math.cos(t + phi), y + rho * math.sin(t + phi)])
