"""The catalog: :class:`SweetHomeCatalog` (the usable entries of the installed libraries,
models loaded through a memory and a disk cache) and :func:`prebuild_cache`."""

from __future__ import annotations

import collections
import logging
import warnings
import zipfile
from collections.abc import Sequence
from pathlib import Path

import numpy as np

from pointnav_env.scenes.furniture_model import FurnitureModel
from pointnav_env.scenes.sweethome.cache import (
    _build_into_cache,
    _cache_key,
    _cache_path,
    _read_cache,
    _write_cache,
    default_cache_dir,
)
from pointnav_env.scenes.sweethome.entries import CatalogEntry, ModelLoadError
from pointnav_env.scenes.sweethome.library import _read_library
from pointnav_env.scenes.sweethome.processing import _model, process_model

log = logging.getLogger(__package__)  # the package's logger, as before the split

DEFAULT_CATALOG_DIR = Path("/usr/share/sweethome3d/furniture")
EXCLUDED_LIBRARIES: tuple[str, ...] = ("Reallusion",)  # people, not furniture


# --- the catalog ------------------------------------------------------------------------

class SweetHomeCatalog:
    """The usable furniture of the installed Sweet Home 3D libraries.

    Attributes:
        entries: usable entries (those whose model failed to load are removed).
        libraries: library stems read, e.g. ``["BlendSwap-CC-0", ...]``.
        excluded: ``(id, reason)`` of catalog entries left out by the category mapping.
        failures: ``(id, reason)`` of models that failed to load.
        catalog_dir, cache_dir: where the ``.sh3f`` files and the ``.npz`` cache live.

    Loaded models are cached on disk, one ``.npz`` per model (``vertices`` float32,
    ``faces`` int32, ``colors`` uint8, ``key`` and ``version``), keyed by the entry id,
    the zip's size and mtime and ``PROCESSING_VERSION``, and in memory (an LRU of
    ``memory_cache_size`` models). The in-memory models are shared: treat them as
    read-only (``FurnitureModel.placed`` copies).
    """

    def __init__(self, entries: list[CatalogEntry], libraries: list[str],
                 excluded: list[tuple[str, str]], catalog_dir: Path, cache_dir: Path,
                 memory_cache_size: int = 128):
        self.entries = entries
        self.libraries = libraries
        self.excluded = excluded
        self.failures: list[tuple[str, str]] = []
        self.catalog_dir = catalog_dir
        self.cache_dir = cache_dir
        self.memory_cache_size = memory_cache_size
        self._memory: collections.OrderedDict[str, FurnitureModel] = collections.OrderedDict()
        self._zips: dict[Path, zipfile.ZipFile] = {}

    @staticmethod
    def _library_files(path: Path) -> list[Path]:
        return sorted(p for p in path.glob("*.sh3f")
                      if p.stem.lower() not in {x.lower() for x in EXCLUDED_LIBRARIES})

    @staticmethod
    def available(path: str | Path | None = None) -> bool:
        """Whether a catalog folder with at least one ``.sh3f`` library exists."""
        p = Path(path) if path is not None else DEFAULT_CATALOG_DIR
        return p.is_dir() and any(p.glob("*.sh3f"))

    @classmethod
    def open(cls, path: str | Path | None = None, *,
             libraries: Sequence[str] | None = None,
             cache_dir: str | Path | None = None) -> SweetHomeCatalog:
        """Read the libraries' properties (no model is loaded yet).

        Args:
            path: the folder of ``.sh3f`` files; ``None`` for ``DEFAULT_CATALOG_DIR``.
            libraries: library stems to read (case-insensitive), ``None`` for all but the
                excluded ``Reallusion`` (people).
            cache_dir: ``None`` for :func:`default_cache_dir`.
        """
        root = Path(path) if path is not None else DEFAULT_CATALOG_DIR
        if not root.is_dir():
            raise FileNotFoundError(
                f"Sweet Home 3D furniture catalog not found at {root}: install it with "
                "'apt-get install -y sweethome3d-furniture' or pass catalog_path=...")
        files = cls._library_files(root)
        if not files:
            raise FileNotFoundError(f"no .sh3f furniture library in {root}: install "
                                    "'sweethome3d-furniture' or pass catalog_path=...")
        if libraries is not None:
            wanted = {x.lower() for x in libraries}
            unknown = wanted - {p.stem.lower() for p in files}
            if unknown:
                raise ValueError(f"unknown Sweet Home 3D libraries {sorted(unknown)}; "
                                 f"choose from {[p.stem for p in files]}")
            files = [p for p in files if p.stem.lower() in wanted]
        entries, excluded = [], []
        for f in files:
            e, x = _read_library(f)
            entries += e
            excluded += x
        cache = Path(cache_dir).expanduser() if cache_dir is not None else default_cache_dir()
        return cls(entries, [f.stem for f in files], excluded, root, cache)

    def entries_for(self, category: str, libraries: Sequence[str] | None = None
                    ) -> list[CatalogEntry]:
        """Usable entries of one of our categories, optionally from some libraries only."""
        libs = None if libraries is None else {x.lower() for x in libraries}
        return [e for e in self.entries if e.category == category
                and (libs is None or e.library.lower() in libs)]

    def get(self, entry_id: str) -> CatalogEntry:
        for e in self.entries:
            if e.id == entry_id:
                return e
        raise KeyError(f"no usable catalog entry {entry_id!r}")

    def load(self, entry: CatalogEntry) -> FurnitureModel:
        """The model of an entry in the model frame (see the module docstring), from the
        memory cache, the disk cache, or the zip.

        Raises:
            ModelLoadError: the model is broken; it is then recorded in ``failures``,
                removed from ``entries`` and a warning names it.
        """
        hit = self._memory.get(entry.id)
        if hit is not None:
            self._memory.move_to_end(entry.id)
            return hit
        try:
            key = _cache_key(entry)
            path = _cache_path(self.cache_dir, entry, key)
            arrays = _read_cache(path, key)
            if arrays is None:
                arrays = process_model(entry, self._zip(entry.zip_path))
                self._store(path, key, arrays)
        except Exception as e:
            reason = f"{type(e).__name__}: {e}"
            self._record_failure(entry, reason)
            raise ModelLoadError(f"Sweet Home 3D model {entry.id!r} failed to load: "
                                 f"{reason}") from e
        model = _model(entry, *arrays)
        self._memory[entry.id] = model
        while len(self._memory) > self.memory_cache_size:
            self._memory.popitem(last=False)
        return model

    def try_load(self, entry: CatalogEntry) -> FurnitureModel | None:
        """Like :meth:`load`, but ``None`` for a broken model (still recorded)."""
        try:
            return self.load(entry)
        except ModelLoadError:
            return None

    def _store(self, path: Path, key: str, arrays: tuple[np.ndarray, ...]) -> None:
        try:
            _write_cache(path, key, *arrays)
        except OSError as e:  # a read-only cache must not stop loading
            log.warning("could not write the cache file %s: %s", path, e)

    def _record_failure(self, entry: CatalogEntry, reason: str) -> None:
        if all(fid != entry.id for fid, _ in self.failures):
            self.failures.append((entry.id, reason))
            warnings.warn(f"Sweet Home 3D model {entry.id!r} ({entry.zip_path.name}:"
                          f"{entry.model_path_in_zip}) failed to load and is excluded: "
                          f"{reason}", RuntimeWarning, stacklevel=3)
        self.entries = [e for e in self.entries if e.id != entry.id]

    def _zip(self, path: Path) -> zipfile.ZipFile:
        zf = self._zips.get(path)
        if zf is None:
            zf = self._zips[path] = zipfile.ZipFile(path)
        return zf

    def close(self) -> None:
        """Close the open zip files (idempotent; they reopen on demand)."""
        for zf in self._zips.values():
            zf.close()
        self._zips.clear()

    def __getstate__(self) -> dict:
        state = self.__dict__.copy()  # without open zips and cached meshes
        state["_zips"] = {}
        state["_memory"] = collections.OrderedDict()
        return state

    def __len__(self) -> int:
        return len(self.entries)


def prebuild_cache(catalog: SweetHomeCatalog, workers: int = 1, progress: bool = True
                   ) -> list[tuple[str, str]]:
    """Process every entry of ``catalog`` into its disk cache, with a progress bar.

    ``workers > 1`` uses that many processes. Failures are recorded in
    ``catalog.failures`` (with a warning each) and returned.
    """
    from tqdm import tqdm

    entries = list(catalog.entries)
    bar = tqdm(total=len(entries), desc="Sweet Home 3D models", unit="model",
               disable=not progress)
    before = len(catalog.failures)
    if workers <= 1:
        for e in entries:
            reason = _build_into_cache(e, catalog.cache_dir)
            if reason is not None:
                catalog._record_failure(e, reason)
            bar.update()
    else:
        from concurrent.futures import ProcessPoolExecutor

        with ProcessPoolExecutor(max_workers=workers) as pool:
            reasons = pool.map(_build_into_cache, entries,
                               [catalog.cache_dir] * len(entries), chunksize=4)
            for e, reason in zip(entries, reasons, strict=True):
                if reason is not None:
                    catalog._record_failure(e, reason)
                bar.update()
    bar.close()
    return catalog.failures[before:]
