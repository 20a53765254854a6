"""Turning a catalog model into its model-frame mesh (steps 3 to 6 of the package
docstring): :func:`process_model` (decimation, the model rotation, the frame and scale, flat
shading) and the :class:`FurnitureModel` made of it.
"""

from __future__ import annotations

import functools
import logging
import zipfile
from collections.abc import Callable

import numpy as np
import trimesh

from pointnav_env.conventions import up_axis_rotation
from pointnav_env.scenes.furniture_model import FurnitureModel
from pointnav_env.scenes.sweethome.entries import CatalogEntry, ModelLoadError
from pointnav_env.scenes.sweethome.obj_reader import _read_obj

log = logging.getLogger(__package__)  # the package's logger, as before the split

PROCESSING_VERSION = 3
"""Bump when the mesh processing changes: it invalidates every cached mesh."""
MAX_FACES = 8_000
FLAT_SHADING_MAX_FACES = 20_000


# --- the model-frame mesh ------------------------------------------------------------

def _proportion_error(extents: np.ndarray, target: np.ndarray) -> float:
    """Spread of log(extent / target) over the axes: 0 when the proportions match."""
    return float(np.ptp(np.log(np.maximum(extents, 1e-9) / target)))


def _model_rotation(entry: CatalogEntry, v_obj: np.ndarray) -> np.ndarray:
    """The entry's 3 x 3 model rotation, or the identity where the OBJ is evidently stored
    already rotated (its own proportions match the catalog's and the rotated ones do not;
    two Scopia tables)."""
    if entry.model_rotation is None:
        return np.eye(3)
    rot = np.array(entry.model_rotation, dtype=np.float64).reshape(3, 3)
    target = np.array([entry.width, entry.height, entry.depth])  # OBJ axes x, y, z
    ext = np.ptp(v_obj, axis=0)
    if _proportion_error(ext, target) < 0.05 and _proportion_error(
            np.ptp(v_obj @ rot.T, axis=0), target) > 0.15:
        log.debug("%s: ignoring modelRotation, the OBJ already fits", entry.id)
        return np.eye(3)
    return rot


def _to_model_frame(entry: CatalogEntry, v_obj: np.ndarray) -> np.ndarray:
    """OBJ (Y up, any unit) -> model frame (Z up, m, front -Y, footprint centred, z >= 0),
    scaled to the catalog's width x depth x height."""
    rot = np.eye(4)
    rot[:3, :3] = _model_rotation(entry, v_obj)
    v = trimesh.transform_points(v_obj, up_axis_rotation("y") @ rot)
    lo, hi = v.min(axis=0), v.max(axis=0)
    ext = hi - lo
    if np.any(ext <= 1e-9) or not np.all(np.isfinite(ext)):
        raise ModelLoadError(f"degenerate geometry (extents {ext})")
    target = np.array([entry.width, entry.depth, entry.height])
    centre = np.array([(lo[0] + hi[0]) / 2, (lo[1] + hi[1]) / 2, lo[2]])
    return (v - centre) * (target / ext)


@functools.cache
def _decimator() -> Callable | None:
    """``fast_simplification.simplify`` when it is installed (an optional dependency)."""
    try:
        import fast_simplification  # type: ignore[import-not-found]
    except ImportError:
        return None
    return fast_simplification.simplify


@functools.cache
def _decimator_name() -> str:
    """Part of the cache key: meshes decimated or not are cached apart."""
    if _decimator() is None:
        return "none"
    try:
        from importlib.metadata import version
        return f"fast_simplification-{version('fast_simplification')}"
    except Exception:
        return "fast_simplification"


def _decimate(v: np.ndarray, f: np.ndarray, c: np.ndarray
              ) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Quadric decimation to about ``MAX_FACES`` triangles, colours from the nearest
    original vertex; unchanged when no decimator is installed."""
    # looked up on the package, so that replacing them there (as a test does) takes effect
    simplify, max_faces = _decimator(), MAX_FACES
    if simplify is None or len(f) <= max_faces:
        return v, f, c
    from scipy.spatial import cKDTree

    # weld coincident vertices first: split seams would let parts crumble
    key = np.round(v / (np.ptp(v, axis=0).max() * 1e-6)).astype(np.int64)
    _, first, inverse = np.unique(key, axis=0, return_index=True, return_inverse=True)
    welded = inverse.reshape(-1)[f]
    welded = welded[(welded[:, 0] != welded[:, 1]) & (welded[:, 1] != welded[:, 2])
                    & (welded[:, 0] != welded[:, 2])]
    if len(welded) <= max_faces:
        return v, f, c
    v2, f2 = simplify(v[first].astype(np.float32), welded.astype(np.int32),
                      target_reduction=1.0 - max_faces / len(welded))
    if len(f2) == 0:
        return v, f, c
    nearest = cKDTree(v).query(v2)[1]
    return np.asarray(v2, dtype=np.float64), np.asarray(f2, dtype=np.int64), c[nearest]


def _clean(v: np.ndarray, f: np.ndarray, c: np.ndarray
           ) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Drop zero-area triangles and the vertices no triangle uses (they would count in
    the bounding box)."""
    size = float(np.ptp(v, axis=0).max()) if len(v) else 0.0
    area2 = np.linalg.norm(np.cross(v[f[:, 1]] - v[f[:, 0]], v[f[:, 2]] - v[f[:, 0]]), axis=1)
    f = f[area2 > 1e-12 * max(size, 1e-9) ** 2]
    if len(f) == 0:
        raise ModelLoadError("all triangles are degenerate")
    used, inverse = np.unique(f, return_inverse=True)
    return v[used], inverse.reshape(-1, 3), c[used]


def _finish(v: np.ndarray, f: np.ndarray, c: np.ndarray
            ) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Unmerge vertices (flat shading) for at most ``FLAT_SHADING_MAX_FACES`` triangles;
    cast to float32 / int32 / uint8."""
    if len(f) <= FLAT_SHADING_MAX_FACES:
        v, c = v[f].reshape(-1, 3), c[f].reshape(-1, 4)
        f = np.arange(len(v)).reshape(-1, 3)
    return (np.ascontiguousarray(v, np.float32), np.ascontiguousarray(f, np.int32),
            np.ascontiguousarray(c, np.uint8))


def process_model(entry: CatalogEntry, zf: zipfile.ZipFile | None = None
                  ) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """The model-frame mesh of an entry: vertices (N, 3) float32 m, faces (M, 3) int32,
    vertex colours (N, 4) uint8 RGBA. Raises :class:`ModelLoadError` (or what the OBJ
    parser raises) when the model is broken."""
    if zf is None:
        with zipfile.ZipFile(entry.zip_path) as own:
            return process_model(entry, own)
    v_obj, f, c = _clean(*_read_obj(zf, entry.model_path_in_zip))
    v_obj, f, c = _decimate(v_obj, f, c)  # before scaling, so the extents stay exact
    return _finish(_to_model_frame(entry, v_obj), f, c)


def _model(entry: CatalogEntry, v: np.ndarray, f: np.ndarray, c: np.ndarray
           ) -> FurnitureModel:
    mesh = trimesh.Trimesh(vertices=v, faces=f, vertex_colors=c, process=False,
                           validate=False)
    return FurnitureModel(category=entry.category, mesh=mesh, blocks_view=entry.blocks_view,
                          placement=entry.placement, source=entry.id,
                          license=entry.license_record)
