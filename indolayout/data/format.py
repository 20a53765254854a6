"""The IndoScene dataset on disk (format ``indoscene-v1``).

::

    <out>/<name>/<subset>/                 e.g. data/indoscene/main/train/
        manifest.json                      format, split, config, provenance, houses, totals
        house_<seed>/
            rgb/<frame:06d>.png            (H, W, 3) 8-bit RGB
            depth/<frame:06d>.png          16-bit PNG, millimetres (uint16), 0 = no hit;
                                           clipped at 65.535 m
            layout/<frame:06d>.png         8-bit amodal label, value = class * 127
                                           (0 unknown, 127 occupied, 254 free)
            visible/<frame:06d>.png        8-bit visible-only label, same encoding
            poses.json                     {"frames": [{"frame", "x", "y", "yaw", "step"}]}
                                           world frame, Z up, metres, yaw rad CCW from +X
            house.json                     written LAST: scene_id, seed, split, num_frames,
                                           filter counts, coverage, licenses, area_m2,
                                           num_rooms, sha256 of every other file

A house folder is written as ``house_<seed>.tmp/`` and renamed when complete, so a folder
named ``house_<seed>/`` with a house.json is always whole.
"""

from __future__ import annotations

import hashlib
import json
from pathlib import Path
from typing import Any

import cv2
import numpy as np

from pointnav_env.conventions import FREE, LOCAL_MAP_SIZE, OCCUPIED, UNKNOWN
from pointnav_env.hashing import file_sha256

FORMAT = "indoscene-v1"
LABEL_SCALE = 127
DEPTH_MAX_MM = 65535
FRAME_DIRS = ("rgb", "depth", "layout", "visible")
HOUSE_JSON = "house.json"
POSES_JSON = "poses.json"
MANIFEST_JSON = "manifest.json"


def house_dirname(seed: int) -> str:
    return f"house_{int(seed)}"


def frame_name(k: int) -> str:
    return f"{int(k):06d}.png"


# --- encodings ----------------------------------------------------------------------------
def encode_label(classes: np.ndarray) -> np.ndarray:
    """(H, W) class indices in {0, 1, 2} -> (H, W) uint8 ``class * 127``."""
    c = np.asarray(classes)
    if c.ndim != 2:
        raise ValueError(f"label must be (H, W), got shape {c.shape}")
    if c.size and (c.min() < 0 or c.max() > 2):
        raise ValueError(f"label classes must be in {{0, 1, 2}}, got range [{c.min()}, {c.max()}]")
    return (c.astype(np.uint8) * LABEL_SCALE).astype(np.uint8)


def decode_label(image: np.ndarray) -> np.ndarray:
    """(H, W) uint8 in {0, 127, 254} -> (H, W) uint8 class indices; other values raise."""
    im = np.asarray(image)
    if im.ndim != 2:
        raise ValueError(f"label image must be single-channel (H, W), got shape {im.shape}")
    bad = (im % LABEL_SCALE != 0) | (im > 2 * LABEL_SCALE)
    if bad.any():
        raise ValueError(f"label image has values outside {{0, 127, 254}}: "
                         f"{sorted(set(np.unique(im[bad]).tolist()))[:5]}")
    return (im // LABEL_SCALE).astype(np.uint8)


def encode_depth(depth: np.ndarray) -> np.ndarray:
    """Depth (H, W) or (H, W, 1) float metres -> (H, W) uint16 millimetres (rounded);
    non-finite or <= 0 (no hit) -> 0; clipped at 65.535 m."""
    d = np.asarray(depth, dtype=np.float64)
    if d.ndim == 3 and d.shape[-1] == 1:
        d = d[..., 0]
    if d.ndim != 2:
        raise ValueError(f"depth must be (H, W) or (H, W, 1), got shape {d.shape}")
    mm = np.where(np.isfinite(d) & (d > 0), np.rint(d * 1000.0), 0.0)
    return np.clip(mm, 0, DEPTH_MAX_MM).astype(np.uint16)


def decode_depth(image: np.ndarray) -> np.ndarray:
    """(H, W) uint16 millimetres -> (H, W, 1) float32 metres (0 = no hit)."""
    im = np.asarray(image)
    if im.ndim != 2 or im.dtype != np.uint16:
        raise ValueError(f"depth image must be (H, W) uint16, got {im.shape} {im.dtype}")
    return (im.astype(np.float32) / 1000.0)[..., None]


# --- frames -------------------------------------------------------------------------------
def _write_png(path: Path, image: np.ndarray) -> None:
    path.parent.mkdir(parents=True, exist_ok=True)
    if not cv2.imwrite(str(path), image):
        raise OSError(f"could not write {path}")


def _read_png(path: Path, flags: int = cv2.IMREAD_UNCHANGED) -> np.ndarray:
    im = cv2.imread(str(path), flags)
    if im is None:
        raise FileNotFoundError(f"missing or unreadable image {path}")
    return im


def write_frame(folder: str | Path, k: int, sample: dict[str, np.ndarray]) -> None:
    """Write frame ``k`` of a house folder. ``sample``: ``rgb`` (H, W, 3) uint8 RGB,
    ``depth`` (H, W[, 1]) float m, ``local_map`` and ``visible_map`` (128, 128) classes."""
    folder = Path(folder)
    rgb = np.asarray(sample["rgb"])
    if rgb.ndim != 3 or rgb.shape[-1] != 3 or rgb.dtype != np.uint8:
        raise ValueError(f"rgb must be (H, W, 3) uint8, got {rgb.shape} {rgb.dtype}")
    name = frame_name(k)
    _write_png(folder / "rgb" / name, np.ascontiguousarray(rgb[..., ::-1]))  # cv2 is BGR
    _write_png(folder / "depth" / name, encode_depth(sample["depth"]))
    _write_png(folder / "layout" / name, encode_label(sample["local_map"]))
    _write_png(folder / "visible" / name, encode_label(sample["visible_map"]))


def read_frame(folder: str | Path, k: int) -> dict[str, np.ndarray]:
    """Frame ``k`` of a house folder: ``rgb`` (H, W, 3) uint8 RGB, ``depth`` (H, W, 1)
    float32 m, ``local_map`` / ``visible_map`` (128, 128) uint8 classes."""
    folder, name = Path(folder), frame_name(k)
    rgb = _read_png(folder / "rgb" / name, cv2.IMREAD_COLOR)[..., ::-1]
    return {"rgb": np.ascontiguousarray(rgb),
            "depth": decode_depth(_read_png(folder / "depth" / name)),
            "local_map": decode_label(_read_png(folder / "layout" / name)),
            "visible_map": decode_label(_read_png(folder / "visible" / name))}


def write_poses(folder: str | Path, frames: list[dict[str, Any]]) -> None:
    """Write a house folder's poses.json: ``frames`` of ``{"frame", "x", "y", "yaw",
    "step", ...}`` (world frame, metres, radians)."""
    (Path(folder) / POSES_JSON).write_text(json.dumps({"frames": frames}, indent=1,
                                                      default=_json_default))


def write_house_json(folder: str | Path, info: dict[str, Any]) -> dict[str, Any]:
    """Write house.json LAST (it marks the house finished): ``info`` (needs ``num_frames``)
    plus the sha256 of every other file of the folder. Returns what was written."""
    if "num_frames" not in info:
        raise ValueError("house.json needs num_frames")
    info = {**info, "sha256": folder_checksums(folder)}
    (Path(folder) / HOUSE_JSON).write_text(json.dumps(info, indent=1, default=_json_default))
    return info


def _json_default(o: Any) -> Any:
    if isinstance(o, np.generic):
        return o.item()
    if isinstance(o, np.ndarray):
        return o.tolist()
    raise TypeError(f"not JSON serialisable: {type(o).__name__}")


def read_json(path: str | Path) -> Any:
    """A JSON file of the dataset; :class:`CorruptSampleError` naming it if unreadable."""
    try:
        return json.loads(Path(path).read_text())
    except (OSError, json.JSONDecodeError) as e:
        raise CorruptSampleError(f"{path}: cannot read JSON ({e}); regenerate this house") from e


def read_poses(folder: str | Path) -> list[dict[str, Any]]:
    """The ``frames`` list of a house folder's poses.json, sorted by frame index."""
    path = Path(folder) / POSES_JSON
    doc = read_json(path)
    if not isinstance(doc, dict) or not isinstance(doc.get("frames"), list):
        raise CorruptSampleError(f"{path}: no 'frames' list; regenerate this house")
    return sorted(doc["frames"], key=lambda r: int(r["frame"]))


def read_manifest(split_folder: str | Path) -> dict[str, Any] | None:
    """A split folder's manifest.json (``None`` when it has none); a ``ValueError`` when it
    is of another format than this loader reads."""
    path = Path(split_folder) / MANIFEST_JSON
    if not path.is_file():
        return None
    manifest = read_json(path)
    if manifest.get("format", FORMAT) != FORMAT:
        raise ValueError(f"{path}: format {manifest.get('format')!r}, this loader reads "
                         f"{FORMAT!r}; regenerate the dataset")
    return manifest


# --- reading one file, checked (the loader's readers) -------------------------------------
_LUT = np.full(256, -1, dtype=np.int8)
_LUT[UNKNOWN * LABEL_SCALE] = UNKNOWN
_LUT[OCCUPIED * LABEL_SCALE] = OCCUPIED
_LUT[FREE * LABEL_SCALE] = FREE


class CorruptSampleError(RuntimeError):
    """An image of the dataset cannot be read or has the wrong shape, dtype or values."""


class DatasetIntegrityError(ValueError):
    """``verify=True`` found files whose sha256 does not match ``house.json`` (all listed)."""



def read_rgb(path: Path) -> np.ndarray:
    """(H, W, 3) uint8 RGB; :class:`CorruptSampleError` naming the file if unreadable."""
    img = cv2.imread(str(path), cv2.IMREAD_COLOR)
    if img is None or img.ndim != 3 or img.shape[2] != 3 or img.dtype != np.uint8:
        raise CorruptSampleError(_bad(path, img, "an 8-bit 3-channel PNG"))
    return cv2.cvtColor(img, cv2.COLOR_BGR2RGB)


def read_depth(path: Path) -> np.ndarray:
    """(H, W) float32 metres (0 = no hit) from a 16-bit millimetre PNG."""
    img = cv2.imread(str(path), cv2.IMREAD_UNCHANGED)
    if img is None or img.ndim != 2 or img.dtype != np.uint16:
        raise CorruptSampleError(_bad(path, img, "a 16-bit 1-channel PNG"))
    return img.astype(np.float32) * np.float32(0.001)


def read_label(path: Path) -> np.ndarray:
    """(128, 128) int8 class indices from an 8-bit ``class * 127`` PNG."""
    img = cv2.imread(str(path), cv2.IMREAD_UNCHANGED)
    if img is None or img.dtype != np.uint8 or img.shape != (LOCAL_MAP_SIZE, LOCAL_MAP_SIZE):
        raise CorruptSampleError(_bad(path, img, f"an 8-bit {LOCAL_MAP_SIZE} x "
                                                 f"{LOCAL_MAP_SIZE} 1-channel PNG"))
    classes = _LUT[img]
    if (classes < 0).any():
        bad = np.unique(img[classes < 0])[:8].tolist()
        raise CorruptSampleError(f"{path}: label values {bad} are not class * {LABEL_SCALE} "
                                 f"(allowed 0, 127, 254); regenerate this house")
    return classes


def _bad(path: Path, img: np.ndarray | None, want: str) -> str:
    if not path.exists():
        return f"{path}: file missing (expected {want}); regenerate this house"
    got = "unreadable (truncated or not a PNG)" if img is None else (
        f"shape {img.shape} dtype {img.dtype}")
    return f"{path}: {got}, expected {want}; regenerate this house"



# --- checksums ----------------------------------------------------------------------------
sha256_file = file_sha256  # the dataset's name for the project's one checksum


def folder_checksums(folder: str | Path, exclude: tuple[str, ...] = (HOUSE_JSON,)
                     ) -> dict[str, str]:
    """sha256 of every file under ``folder`` (relative POSIX paths, sorted), except
    ``exclude``."""
    folder = Path(folder)
    out = {}
    for p in sorted(folder.rglob("*")):
        rel = p.relative_to(folder).as_posix()
        if p.is_file() and rel not in exclude:
            out[rel] = sha256_file(p)
    return out


def read_house_json(folder: str | Path) -> dict[str, Any] | None:
    """A finished house's house.json, or ``None`` when missing or unreadable."""
    p = Path(folder) / HOUSE_JSON
    try:
        info = json.loads(p.read_text())
    except (OSError, ValueError):
        return None
    return info if isinstance(info, dict) and "num_frames" in info else None


def verify_house(folder: str | Path, split_folder: str | Path | None = None) -> list[str]:
    """One line per file of a house folder that disagrees with its house.json's sha256 table
    (missing, changed, or not listed); empty when the folder is intact. A table entry not in
    the house folder is looked up in ``split_folder`` (files a split's houses share)."""
    folder = Path(folder)
    info = read_house_json(folder)
    if info is None:
        return [f"{folder / HOUSE_JSON}: missing or unreadable"]
    table = info.get("sha256")
    if not table:
        return [f"{folder / HOUSE_JSON}: no sha256 table to verify against"]
    problems = []
    for rel, want in sorted(table.items()):
        path = folder / rel
        if not path.exists() and split_folder is not None and (Path(split_folder) / rel).exists():
            path = Path(split_folder) / rel
        if not path.is_file():
            problems.append(f"{path}: missing")
        elif sha256_file(path) != want:
            problems.append(f"{path}: sha256 mismatch")
    for path in sorted(q for q in folder.rglob("*") if q.is_file()):
        rel = path.relative_to(folder).as_posix()
        if rel != HOUSE_JSON and rel not in table:
            problems.append(f"{path}: not listed in house.json")
    return problems
