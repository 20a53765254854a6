"""Closed, outward-facing primitives (boxes, frusta, cylinders, ellipsoids; triangles that
own their vertices) and their assembly into a :class:`FurnitureModel` in the model frame."""

from __future__ import annotations

from collections.abc import Sequence
from typing import NamedTuple

import numpy as np
import trimesh

from pointnav_env.scenes.furniture.specs import _BLOCKS_VIEW, _PLACEMENT
from pointnav_env.scenes.furniture_model import FurnitureModel


# --- primitives -----------------------------------------------------------------------------
class _Part(NamedTuple):
    """Closed primitive(s): (T, 3, 3) triangle corners in metres and a (4,) uint8 RGBA
    colour, or a (T, 4) colour per triangle."""

    tris: np.ndarray
    color: np.ndarray


_BOX_TRIS = trimesh.creation.box(extents=(1.0, 1.0, 1.0)).triangles.copy()  # (12, 3, 3)
_SPHERE_TRIS = trimesh.creation.icosphere(subdivisions=1).triangles.copy()  # (80, 3, 3)


def _aabb(lo: Sequence[float], hi: Sequence[float], color: np.ndarray) -> _Part:
    """Axis-aligned box between corners ``lo`` and ``hi`` (m), 12 outward triangles."""
    lo_, hi_ = np.asarray(lo, dtype=float), np.asarray(hi, dtype=float)
    return _Part(_BOX_TRIS * (hi_ - lo_) + (lo_ + hi_) / 2.0, color)


def _box(size: Sequence[float], center: Sequence[float], color: np.ndarray) -> _Part:
    """Axis-aligned box of ``size`` (m) centred at ``center`` (m)."""
    return _Part(_BOX_TRIS * np.asarray(size, dtype=float) + np.asarray(center, dtype=float),
                 color)


def _frustum(xy: Sequence[float], z0: float, z1: float, r0: Sequence[float],
             r1: Sequence[float], color: np.ndarray, sections: int = 12) -> _Part:
    """Vertical (elliptic) frustum on axis ``xy`` from ``z0`` to ``z1`` with (rx, ry) radii
    ``r0`` at the bottom and ``r1`` at the top (m); a zero top radius makes a cone."""
    a = np.linspace(0.0, 2.0 * np.pi, sections, endpoint=False)
    ring = np.stack([np.cos(a), np.sin(a)], axis=1)
    nxt = np.roll(ring, -1, axis=0)
    cx, cy = float(xy[0]), float(xy[1])

    def pts(r: Sequence[float], z: float, u: np.ndarray) -> np.ndarray:
        return np.column_stack([cx + r[0] * u[:, 0], cy + r[1] * u[:, 1], np.full(len(u), z)])

    b, bn = pts(r0, z0, ring), pts(r0, z0, nxt)
    t, tn = pts(r1, z1, ring), pts(r1, z1, nxt)
    cb = np.broadcast_to([cx, cy, z0], b.shape)
    ct = np.broadcast_to([cx, cy, z1], b.shape)
    if max(r1) <= 0.0:
        tris = [np.stack([b, bn, ct], 1), np.stack([cb, bn, b], 1)]
    else:
        tris = [np.stack([b, bn, tn], 1), np.stack([b, tn, t], 1),
                np.stack([cb, bn, b], 1), np.stack([ct, t, tn], 1)]
    return _Part(np.concatenate(tris), color)


def _cylinder(xy: Sequence[float], z0: float, z1: float, radius: float,
              color: np.ndarray) -> _Part:
    """Vertical cylinder of ``radius`` (m) on axis ``xy`` from ``z0`` to ``z1``, 12 sides."""
    return _frustum(xy, z0, z1, (radius, radius), (radius, radius), color)


def _ellipsoid(center: Sequence[float], radii: Sequence[float], color: np.ndarray) -> _Part:
    """Icosphere (subdivisions=1, 80 triangles) scaled to ``radii`` (m) at ``center``."""
    return _Part(_SPHERE_TRIS * np.asarray(radii, dtype=float) + np.asarray(center, dtype=float),
                 color)


def _tilted(part: _Part, pivot: Sequence[float], tilt: float, azimuth: float) -> _Part:
    """``part`` rotated about ``pivot`` so that its +Z leans by ``tilt`` rad toward the
    horizontal direction ``azimuth`` (rad, CCW from +X)."""
    k = np.array([-np.sin(azimuth), np.cos(azimuth), 0.0])
    kx = np.array([[0.0, -k[2], k[1]], [k[2], 0.0, -k[0]], [-k[1], k[0], 0.0]])
    rot = np.eye(3) + np.sin(tilt) * kx + (1.0 - np.cos(tilt)) * (kx @ kx)
    p = np.asarray(pivot, dtype=float)
    return _Part((part.tris - p) @ rot.T + p, part.color)


def _assemble(parts: Sequence[_Part]) -> trimesh.Trimesh:
    """Concatenate parts into one unmerged mesh and move it into the model frame (footprint
    bbox centred on the origin in X and Y, lowest point at z = 0)."""
    tris = np.concatenate([p.tris for p in parts])
    colors = np.concatenate([np.repeat(p.color, 3, axis=0) if p.color.ndim == 2
                             else np.broadcast_to(p.color, (3 * len(p.tris), 4))
                             for p in parts])
    verts = tris.reshape(-1, 3)
    lo, hi = verts.min(axis=0), verts.max(axis=0)
    verts = verts - np.array([(lo[0] + hi[0]) / 2.0, (lo[1] + hi[1]) / 2.0, lo[2]])
    faces = np.arange(len(verts), dtype=np.int64).reshape(-1, 3)
    return trimesh.Trimesh(vertices=verts, faces=faces, vertex_colors=colors, process=False)


def _finish(category: str, parts: Sequence[_Part]) -> FurnitureModel:
    return FurnitureModel(category=category, mesh=_assemble(parts),
                          blocks_view=category in _BLOCKS_VIEW, placement=_PLACEMENT[category])
