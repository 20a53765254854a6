"""Finding an IndoScene dataset's split folders and finished houses on disk (format of
:mod:`indolayout.data.format`), and verifying their checksums."""

from __future__ import annotations

import warnings
from collections.abc import Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

from indolayout.data.format import (
    HOUSE_JSON,
    CorruptSampleError,
    read_json,
    read_manifest,
    read_poses,
    sha256_file,
    verify_house,
)

MAKE_HINT = "generate it with `python -m experiments.make_dataset` (see its --help)"


def _is_split_folder(p: Path) -> bool:
    return (p / "manifest.json").is_file() or any(
        c.is_dir() and c.name.startswith("house_") for c in p.iterdir())


def find_split_folders(root: str | Path, split: str | None = None) -> list[Path]:
    """Split folders under ``root``.

    ``root`` may be a split folder itself, a dataset name folder (``data/indoscene/main``,
    holding subsets) or a dataset root (``data/indoscene``, holding ``<name>/<subset>``).
    ``split`` narrows the search: ``"main/train"`` or ``"main"`` (all its subsets).
    Folders ending in ``.tmp`` are skipped. Raises ValueError when nothing is found.
    """
    root = Path(root)
    if not root.is_dir():
        raise ValueError(f"dataset folder {root} does not exist; {MAKE_HINT}")
    base = root / split if split else root
    if split and not base.is_dir():
        raise ValueError(f"no split {split!r} under {root} (no folder {base}); {MAKE_HINT}")
    found: list[Path] = []
    if _is_split_folder(base):
        found.append(base)
    else:
        for child in sorted(base.iterdir()):
            if not child.is_dir() or child.name.endswith(".tmp"):
                continue
            if _is_split_folder(child):
                found.append(child)
                continue
            found.extend(g for g in sorted(child.iterdir()) if g.is_dir()
                         and not g.name.endswith(".tmp") and _is_split_folder(g))
    if not found:
        raise ValueError(f"no split folder (a folder with manifest.json or house_* folders) "
                         f"under {base}; {MAKE_HINT}")
    return found


@dataclass(frozen=True)
class HouseRecord:
    """One finished house folder: its frames and poses (from poses.json), its house.json."""

    folder: Path
    split: str
    frames: np.ndarray  # (n,) int64
    poses: np.ndarray  # (n, 3) float32 [x, y, yaw]
    info: dict[str, Any]
    steps: np.ndarray | None = None  # (n,) int64 env step of each frame, when recorded

    @property
    def name(self) -> str:
        return self.folder.name


def _split_name(folder: Path, manifest: dict[str, Any] | None) -> str:
    if manifest and isinstance(manifest.get("split"), str):
        return manifest["split"]
    return f"{folder.parent.name}/{folder.name}"


def load_houses(split_folder: Path) -> tuple[list[HouseRecord], dict[str, Any] | None]:
    """Finished houses of one split folder (sorted by name) and its manifest (or None).

    Unfinished houses (no house.json) are skipped with a warning; ``.tmp`` folders silently.
    """
    manifest = read_manifest(split_folder)
    split = _split_name(split_folder, manifest)
    houses: list[HouseRecord] = []
    for folder in sorted(p for p in split_folder.iterdir()
                         if p.is_dir() and p.name.startswith("house_")):
        if folder.name.endswith(".tmp"):
            continue
        if not (folder / HOUSE_JSON).is_file():
            warnings.warn(f"ignoring unfinished house {folder} (no house.json); finish it by "
                          f"re-running the generator, which resumes", stacklevel=3)
            continue
        info = read_json(folder / HOUSE_JSON)
        rows = read_poses(folder)
        frames = np.array([int(r["frame"]) for r in rows], dtype=np.int64)
        poses = np.array([[r["x"], r["y"], r["yaw"]] for r in rows],
                         dtype=np.float32).reshape(-1, 3)
        n_declared = info.get("num_frames")
        if n_declared is not None and int(n_declared) != len(frames):
            raise CorruptSampleError(f"{folder}: house.json says {n_declared} frames, "
                                     f"poses.json lists {len(frames)}; regenerate this house")
        steps = np.array([int(r.get("step", i)) for i, r in enumerate(rows)], dtype=np.int64)
        houses.append(HouseRecord(folder, split, frames, poses, info, steps))
    return houses, manifest


def verify_houses(houses: Sequence[HouseRecord], manifest: dict[str, Any] | None,
                  split_folder: Path) -> list[str]:
    """Every mismatch between the files and their sha256 in house.json (and of house.json
    against the manifest), one line per file; empty when all match."""
    problems: list[str] = []
    listed = (manifest or {}).get("houses", {})
    for h in houses:
        want_house = listed.get(h.name, {}).get("sha256_house_json")
        if want_house and sha256_file(h.folder / HOUSE_JSON) != want_house:
            problems.append(f"{h.folder / HOUSE_JSON}: sha256 differs from manifest.json")
        problems += verify_house(h.folder, split_folder)
    return problems
