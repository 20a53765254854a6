"""The on-disk cache of processed models: one ``.npz`` per model, keyed by the entry, its
zip's size and mtime, ``PROCESSING_VERSION`` and the decimator; written atomically."""

from __future__ import annotations

import hashlib
import logging
import os
import re
import tempfile
from pathlib import Path

import numpy as np

from pointnav_env.scenes.sweethome.entries import CatalogEntry
from pointnav_env.scenes.sweethome.processing import (
    PROCESSING_VERSION,
    _decimator_name,
    process_model,
)

log = logging.getLogger(__package__)  # the package's logger, as before the split

CACHE_ENV_VAR = "INDOPOINTNAV_CACHE"
"""If set, the cache lives in ``$INDOPOINTNAV_CACHE/sweethome3d``."""


# --- the on-disk cache ----------------------------------------------------------------

def default_cache_dir() -> Path:
    """``$INDOPOINTNAV_CACHE/sweethome3d`` if the variable is set, else
    ``~/.cache/indopointnav/sweethome3d``."""
    root = os.environ.get(CACHE_ENV_VAR)
    base = Path(root).expanduser() if root else Path.home() / ".cache" / "indopointnav"
    return base / "sweethome3d"


def _cache_key(entry: CatalogEntry) -> str:
    st = entry.zip_path.stat()
    return "|".join(map(str, (
        entry.id, entry.model_path_in_zip, st.st_size, st.st_mtime_ns, PROCESSING_VERSION,
        _decimator_name(), entry.width, entry.depth, entry.height, entry.model_rotation)))


def _cache_path(cache_dir: Path, entry: CatalogEntry, key: str) -> Path:
    slug = re.sub(r"[^A-Za-z0-9_.-]+", "_", entry.id)[:80]
    return cache_dir / f"{slug}-{hashlib.sha1(key.encode()).hexdigest()[:16]}.npz"


def _read_cache(path: Path, key: str) -> tuple[np.ndarray, np.ndarray, np.ndarray] | None:
    """The cached arrays, or ``None`` when the file is absent, stale or corrupt."""
    if not path.exists():
        return None
    try:
        # our own handle: np.load leaks the one it opens when the zip is corrupt
        with open(path, "rb") as fh, np.load(fh, allow_pickle=False) as z:
            if int(z["version"]) != PROCESSING_VERSION or str(z["key"]) != key:
                raise ValueError("stale key")
            v, f, c = z["vertices"], z["faces"], z["colors"]
        ok = (v.dtype == np.float32 and v.ndim == 2 and v.shape[1] == 3
              and f.dtype == np.int32 and f.ndim == 2 and f.shape[1] == 3 and len(f) > 0
              and c.dtype == np.uint8 and c.shape == (len(v), 4)
              and 0 <= f.min() and f.max() < len(v) and np.isfinite(v).all())
        if not ok:
            raise ValueError("bad arrays")
        return v, f, c
    except Exception as e:
        log.warning("rebuilding corrupt or stale cache file %s (%s)", path, e)
        path.unlink(missing_ok=True)
        return None


def _write_cache(path: Path, key: str, v: np.ndarray, f: np.ndarray, c: np.ndarray
                 ) -> None:
    """Write atomically: a temporary file in the same folder, then ``os.replace``."""
    path.parent.mkdir(parents=True, exist_ok=True)
    fd, tmp = tempfile.mkstemp(dir=path.parent, prefix=path.stem, suffix=".tmp")
    try:
        with os.fdopen(fd, "wb") as fh:
            np.savez(fh, vertices=v, faces=f, colors=c, key=np.array(key),
                     version=np.array(PROCESSING_VERSION))
        os.replace(tmp, path)
    except BaseException:
        Path(tmp).unlink(missing_ok=True)
        raise


def _build_into_cache(entry: CatalogEntry, cache_dir: Path) -> str | None:
    """Process one entry into the cache (for worker processes); the failure reason or
    ``None``."""
    try:
        key = _cache_key(entry)
        path = _cache_path(cache_dir, entry, key)
        if _read_cache(path, key) is None:
            _write_cache(path, key, *process_model(entry))
        return None
    except Exception as e:
        return f"{type(e).__name__}: {e}"
