"""Mesh builders for flat shading with baked per-vertex lighting.

Every face owns its vertices (no sharing across faces), so vertex normals are face normals
and a box's edges stay crisp after lighting is baked into vertex colours. Large faces are
built as regular grids so that baked lighting can vary across them.
"""

from __future__ import annotations

import math

import numpy as np
import trimesh


def grid_face(origin: np.ndarray, u: np.ndarray, v: np.ndarray, max_cell: float | None = None
              ) -> tuple[np.ndarray, np.ndarray]:
    """A planar parallelogram ``origin + s * u + t * v`` (s, t in [0, 1]) as a grid of
    quads no larger than ``max_cell`` metres a side. The face normal is ``u x v``.

    Returns vertices (N, 3) float64 and faces (M, 3) int64 (counter-clockwise seen from the
    normal's side)."""
    origin, u, v = (np.asarray(a, dtype=np.float64) for a in (origin, u, v))
    nu = 1 if max_cell is None else max(1, math.ceil(np.linalg.norm(u) / max_cell - 1e-9))
    nv = 1 if max_cell is None else max(1, math.ceil(np.linalg.norm(v) / max_cell - 1e-9))
    s, t = np.meshgrid(np.linspace(0, 1, nu + 1), np.linspace(0, 1, nv + 1), indexing="ij")
    verts = origin + s.reshape(-1, 1) * u + t.reshape(-1, 1) * v
    idx = np.arange((nu + 1) * (nv + 1)).reshape(nu + 1, nv + 1)
    a, b = idx[:-1, :-1].ravel(), idx[1:, :-1].ravel()
    c, d = idx[1:, 1:].ravel(), idx[:-1, 1:].ravel()
    faces = np.concatenate([np.stack([a, b, c], 1), np.stack([a, c, d], 1)])
    return verts, faces


def _unmerge(verts: np.ndarray, faces: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    return verts[faces.reshape(-1)], np.arange(faces.size).reshape(-1, 3)


def box_faces(lo: np.ndarray, hi: np.ndarray, max_cell: float | None = None,
              skip: tuple[str, ...] = ()) -> tuple[np.ndarray, np.ndarray]:
    """An axis-aligned box [lo, hi] with outward normals, as unmerged triangles.

    ``skip`` names faces to leave out: any of "-x", "+x", "-y", "+y", "-z", "+z" (e.g. a
    wall's top and bottom, which nobody sees). Returns (vertices (N, 3), faces (M, 3))."""
    lo, hi = np.asarray(lo, float), np.asarray(hi, float)
    dx, dy, dz = hi - lo
    X, Y, Z = np.array([dx, 0, 0]), np.array([0, dy, 0]), np.array([0, 0, dz])
    specs = {
        "-x": (lo, Z, Y), "+x": (lo + X, Y, Z),
        "-y": (lo, X, Z), "+y": (lo + Y, Z, X),
        "-z": (lo, Y, X), "+z": (lo + Z, X, Y),
    }
    vs, fs, n = [], [], 0
    for name, (o, a, b) in specs.items():
        if name in skip:
            continue
        v, f = grid_face(o, a, b, max_cell)
        v, f = _unmerge(v, f)
        vs.append(v)
        fs.append(f + n)
        n += len(v)
    return np.concatenate(vs), np.concatenate(fs)


def colored_mesh(verts: np.ndarray, faces: np.ndarray, rgb: tuple[int, int, int] | np.ndarray
                 ) -> trimesh.Trimesh:
    """A trimesh with one albedo colour on every vertex (process=False keeps faces apart)."""
    m = trimesh.Trimesh(verts, faces, process=False)
    col = np.empty((len(verts), 4), np.uint8)
    col[:, :3] = np.asarray(rgb, dtype=np.uint8)
    col[:, 3] = 255
    m.visual.vertex_colors = col
    return m


def box_mesh(lo: np.ndarray, hi: np.ndarray, rgb: tuple[int, int, int],
             max_cell: float | None = None, skip: tuple[str, ...] = ()) -> trimesh.Trimesh:
    """:func:`box_faces` with a colour."""
    v, f = box_faces(lo, hi, max_cell, skip)
    return colored_mesh(v, f, rgb)


def planar_uv(verts: np.ndarray, normals: np.ndarray, repeat_m: float) -> np.ndarray:
    """Box-projected texture coordinates from world positions: a face facing along X uses
    (y, z), along Y uses (x, z), along Z uses (x, y); ``repeat_m`` metres per texture
    repeat. Returns (N, 2) float32."""
    n = np.abs(np.asarray(normals))
    axis = n.argmax(axis=1)
    p = np.asarray(verts) / repeat_m
    uv = np.where(axis[:, None] == 0, p[:, [1, 2]],
                  np.where(axis[:, None] == 1, p[:, [0, 2]], p[:, [0, 1]]))
    return uv.astype(np.float32)
