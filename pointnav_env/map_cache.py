"""An on-disk cache of a scene file's top-down maps, so that a second run on a scan does not
rebuild its navigability (seconds to minutes for a million triangles).

Entries are keyed by the file's sha256 and every parameter the maps depend on (storey floor
and ceiling, agent radius and height, how the file was read, :data:`MAPS_VERSION`), and
stored as ``<cache>/topdown/<key>.npz``: the coarse (navigability) and fine (layout) layers,
bit-packed. The cache folder is ``$INDOPOINTNAV_CACHE`` (default ``~/.cache/indopointnav``);
set it to an empty string to turn the cache off. Procedural houses are never cached (their
maps are cheap and their ids are not files).
"""

from __future__ import annotations

import hashlib
import io
import json
import os
from pathlib import Path
from typing import Any

import numpy as np

from pointnav_env.conventions import GridSpec
from pointnav_env.hashing import file_sha256
from pointnav_env.provenance import write_atomic
from pointnav_env.topdown import TopDownMaps

MAPS_VERSION = 1
"""Bump when :mod:`pointnav_env.topdown` changes what it computes: old entries then miss."""
_LAYERS = ("floor", "obstacle", "view_blocking")


def cache_dir() -> Path | None:
    """The cache folder, or ``None`` when ``INDOPOINTNAV_CACHE`` is set empty."""
    value = os.environ.get("INDOPOINTNAV_CACHE")
    if value == "":
        return None
    return Path(value) if value else Path.home() / ".cache" / "indopointnav"


def cache_key(scene_file: str | Path, params: dict[str, Any]) -> str:
    """Hex key of the maps of ``scene_file`` (its bytes' sha256) built with ``params``."""
    blob = json.dumps({"sha256": file_sha256(scene_file), "params": params,
                       "version": MAPS_VERSION}, sort_keys=True, default=str)
    return hashlib.sha256(blob.encode()).hexdigest()[:32]


def _pack(prefix: str, maps: TopDownMaps) -> dict[str, np.ndarray]:
    g = maps.grid
    out = {f"{prefix}grid": np.array([g.x_min, g.y_max, g.resolution, *g.shape], np.float64),
           f"{prefix}floor_z": np.array(maps.floor_z, np.float64)}
    for name in _LAYERS:
        out[f"{prefix}{name}"] = np.packbits(getattr(maps, name).ravel())
    return out


def _unpack(prefix: str, z: Any) -> TopDownMaps:
    x_min, y_max, res, rows, cols = z[f"{prefix}grid"].tolist()
    grid = GridSpec(x_min, y_max, res, (int(rows), int(cols)))
    n = grid.shape[0] * grid.shape[1]
    layers = {name: np.unpackbits(z[f"{prefix}{name}"], count=n).astype(bool).reshape(grid.shape)
              for name in _LAYERS}
    return TopDownMaps(grid, floor_z=float(z[f"{prefix}floor_z"]), **layers)


def load_maps(key: str) -> tuple[TopDownMaps, TopDownMaps] | None:
    """The (coarse, fine) maps stored under ``key``, or ``None`` (missing, unreadable or
    cache off: the caller rebuilds them)."""
    folder = cache_dir()
    path = folder / "topdown" / f"{key}.npz" if folder else None
    if path is None or not path.is_file():
        return None
    try:
        with np.load(path) as z:
            return _unpack("coarse_", z), _unpack("fine_", z)
    except (OSError, ValueError, KeyError):  # a corrupt entry is rebuilt and overwritten
        return None


def save_maps(key: str, coarse: TopDownMaps, fine: TopDownMaps) -> Path | None:
    """Store the maps under ``key`` (atomically); ``None`` when the cache is off."""
    folder = cache_dir()
    if folder is None:
        return None
    buf = io.BytesIO()
    np.savez_compressed(buf, **_pack("coarse_", coarse), **_pack("fine_", fine))
    return write_atomic(folder / "topdown" / f"{key}.npz", buf.getvalue())
