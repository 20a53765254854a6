"""Repairs for scanned meshes: triangle winding made consistent within each connected surface.

Scans come with patches of flipped triangles (their normals point into the wall or down
through the floor). Rendering is unaffected (unlit, no face culling), but the top-down
layers read a surface's side from its normal (:mod:`pointnav_env.topdown`): a flipped floor
patch would look like a ceiling. The repair orients every connected surface (triangles
joined through shared edges, after merging coincident vertices) consistently, and gives it
the orientation most of its area had in the file: a flipped patch inside a floor is turned
back; a surface flipped as a whole is left as it is (nothing in the geometry says which side
is right).

Written here rather than with :func:`trimesh.repair.fix_winding`: that walks the face graph
in Python, minutes for a million triangles; this is one connected-components call on the
graph's double cover (each face once as it is and once flipped), a few seconds.
"""

from __future__ import annotations

import numpy as np
import trimesh
from scipy.sparse import coo_matrix
from scipy.sparse.csgraph import connected_components


def _edge_forward(faces: np.ndarray, edges: np.ndarray) -> np.ndarray:
    """(P,) bool: whether each face (P, 3) runs along its edge (P, 2) as u -> v."""
    pos_u = np.argmax(faces == edges[:, :1], axis=1)
    pos_v = np.argmax(faces == edges[:, 1:], axis=1)
    return (pos_v - pos_u) % 3 == 1


def consistent_flips(vertices: np.ndarray, faces: np.ndarray) -> np.ndarray:
    """(F,) bool: the faces to reverse so that every connected surface is wound
    consistently, keeping the orientation of the larger share of its area.

    vertices: (V, 3) float; faces: (F, 3) int. Surfaces that cannot be oriented (a Moebius
    strip, non-manifold edges with conflicting neighbours) are left as they are."""
    n = len(faces)
    if n == 0:
        return np.zeros(0, bool)
    geo = trimesh.Trimesh(vertices, faces, process=False)
    geo.merge_vertices()
    pairs, edges = geo.face_adjacency, geo.face_adjacency_edges
    f = geo.faces
    inconsistent = _edge_forward(f[pairs[:, 0]], edges) == _edge_forward(f[pairs[:, 1]], edges)
    # double cover: node i = face i as it is, node n + i = face i reversed
    a, b = pairs[:, 0], pairs[:, 1]
    shift = np.where(inconsistent, n, 0)
    rows = np.concatenate([a, a + n])
    cols = np.concatenate([b + shift, (b + n + shift) % (2 * n)])
    graph = coo_matrix((np.ones(len(rows), bool), (rows, cols)), shape=(2 * n, 2 * n))
    _, label = connected_components(graph, directed=False)
    keep_label, flip_label = label[:n], label[n:]
    orientable = keep_label != flip_label
    flip = orientable & (keep_label > flip_label)  # every face joins its surface's lower sheet
    surface = np.minimum(keep_label, flip_label)
    area = geo.area_faces
    flipped_share = (np.bincount(surface, weights=area * flip, minlength=2 * n)
                     / np.maximum(np.bincount(surface, weights=area, minlength=2 * n), 1e-30))
    majority_flipped = flipped_share[surface] > 0.5
    return orientable & (flip ^ majority_flipped)


def repair_winding(mesh: trimesh.Trimesh) -> int:
    """Reverse, in place, the faces :func:`consistent_flips` names; returns how many."""
    flips = consistent_flips(np.asarray(mesh.vertices), np.asarray(mesh.faces))
    if flips.any():
        faces = np.asarray(mesh.faces).copy()
        faces[flips] = faces[flips][:, ::-1]
        mesh.faces = faces
    return int(flips.sum())
