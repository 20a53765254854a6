"""Sweet Home 3D's photographic texture catalog (wood, tile, marble, brick, stone), read
straight from the application's jar (a zip; no Java runtime needed).

The jar ships in the Debian package ``sweethome3d``; ``scripts/install.sh`` downloads that
package and extracts the jar into ``.venv/share/sweethome3d/`` without installing it. It is
looked for, in order, at ``$INDOPOINTNAV_SH3D_JAR``, ``/usr/share/sweethome3d/sweethome3d.jar``
and ``<sys.prefix>/share/sweethome3d/sweethome3d.jar``; :func:`open_textures` returns
``None`` when none exists, and the house generator then uses its procedural textures.

Every texture keeps its catalog record (id, name, creator, licence: "GNU GPL / CC-BY 3.0
(c) Emmanuel Puybaret / eTeks") for the scene's licence list, and its real size in metres.
"""

from __future__ import annotations

import io
import os
import sys
import zipfile
from dataclasses import dataclass
from functools import lru_cache
from pathlib import Path

import cv2
import numpy as np

from pointnav_env.scenes.scene import LicenseRecord, Texture

JAR_ENV_VAR = "INDOPOINTNAV_SH3D_JAR"
PROPERTIES = "com/eteks/sweethome3d/io/DefaultTexturesCatalog.properties"
TEXTURE_PX = 256  # textures are resampled to this square size

# Which photos are indoor surfaces, what kind each is, and which look it belongs to: the
# "heldout" look is never used by standard houses (a generalisation split of world v2).
KINDS: dict[str, tuple[str, str]] = {  # catalog id suffix -> (kind, look)
    "woodenFloor": ("wood", "standard"), "oldWoodenFloor": ("wood", "heldout"),
    "greyTile": ("tile", "standard"), "beigeTile": ("tile", "standard"),
    "lightBlueTile": ("tile", "standard"), "redTiles": ("tile", "standard"),
    "blackAndWhiteTiles": ("tile", "heldout"), "darkBlueTile": ("tile", "heldout"),
    "pavingStone": ("stone", "standard"), "stoneTiles": ("stone", "heldout"),
    "roughcast": ("plaster", "standard"), "wallBeigeTile": ("wall_tile", "standard"),
    "blueTiles": ("wall_tile", "heldout"), "smallBricks": ("brick", "standard"),
    "smallWhiteBricks": ("brick", "standard"), "smallRedBricks": ("brick", "heldout"),
    "stoneWall": ("stone_wall", "standard"), "stone2Wall": ("stone_wall", "standard"),
    "stone3Wall": ("stone_wall", "heldout"), "marbleWall": ("marble", "heldout"),
}
LOOKS = ("standard", "heldout")


class TextureCatalogError(ValueError):
    """The jar is not a readable Sweet Home 3D texture catalog."""


@dataclass(frozen=True)
class PhotoTexture:
    """One catalog photo: ``texture`` (TEXTURE_PX square, sRGB) covering ``size_m`` metres
    of surface per repeat, its ``kind`` (wood, tile, ...), ``look`` and licence record."""

    texture: Texture
    size_m: float
    kind: str
    look: str
    surface: str  # "floor" or "wall" (the catalog's category)
    license: LicenseRecord


def find_jar() -> Path | None:
    """The Sweet Home 3D jar on this machine (see the module docstring), or ``None``."""
    env = os.environ.get(JAR_ENV_VAR)
    candidates = ([Path(env).expanduser()] if env else []) + [
        Path("/usr/share/sweethome3d/sweethome3d.jar"),
        Path(sys.prefix) / "share" / "sweethome3d" / "sweethome3d.jar"]
    return next((p for p in candidates if p.is_file()), None)


def _properties(text: str) -> dict[str, str]:
    """A Java .properties file's ``key=value`` lines (comments and blanks skipped)."""
    out = {}
    for line in text.splitlines():
        line = line.strip()
        if line and not line.startswith(("#", "!")) and "=" in line:
            key, value = line.split("=", 1)
            out[key.strip()] = value.strip()
    return out


def _square(img: np.ndarray, width_m: float, height_m: float) -> tuple[np.ndarray, float]:
    """Tile a W x H photo of a ``width_m`` x ``height_m`` patch along its shorter side
    until nearly square, and resample it to TEXTURE_PX square. Returns the image and the
    metres it covers per repeat (the squared patch's width)."""
    if height_m < width_m:
        k = max(1, round(width_m / height_m))
        img, height_m = np.concatenate([img] * k, axis=0), height_m * k
    elif width_m < height_m:
        k = max(1, round(height_m / width_m))
        img, width_m = np.concatenate([img] * k, axis=1), width_m * k
    img = cv2.resize(img, (TEXTURE_PX, TEXTURE_PX), interpolation=cv2.INTER_AREA)
    return np.ascontiguousarray(img), float(width_m)


def read_catalog(jar: str | Path) -> list[PhotoTexture]:
    """The indoor photos (:data:`KINDS`) of the jar's default texture catalog.

    Raises:
        TextureCatalogError: the file is missing, not a zip, or has no texture catalog.
    """
    from PIL import Image

    jar = Path(jar)
    try:
        zf = zipfile.ZipFile(jar)
    except (OSError, zipfile.BadZipFile) as e:
        raise TextureCatalogError(f"{jar}: not a readable Sweet Home 3D jar ({e}); reinstall "
                                  "with scripts/install.sh or unset $" + JAR_ENV_VAR) from e
    with zf:
        try:
            props = _properties(zf.read(PROPERTIES).decode("latin-1"))
        except KeyError:
            raise TextureCatalogError(f"{jar} has no {PROPERTIES}: not Sweet Home 3D's jar"
                                      ) from None
        licence = props.get("license", "GNU GPL / CC-BY 3.0 (c) Emmanuel Puybaret / eTeks")
        out = []
        for key, tex_id in sorted(props.items()):
            if not key.startswith("id#") or tex_id.split("#")[-1] not in KINDS:
                continue
            n = key[3:]
            short = tex_id.split("#")[-1]
            img = np.asarray(Image.open(io.BytesIO(zf.read(props[f"image#{n}"].lstrip("/"))))
                             .convert("RGB"))
            img, size = _square(img, float(props[f"width#{n}"]) / 100,
                                float(props[f"height#{n}"]) / 100)
            kind, look = KINDS[short]
            out.append(PhotoTexture(
                Texture(f"sh3d:{short}", img), size, kind, look,
                props.get(f"category#{n}", "Floor").lower(),
                LicenseRecord(f"sh3d-texture:{tex_id}", props.get(f"creator#{n}", "eTeks"),
                              licence, f"Sweet Home 3D {props.get('version', '')} "
                              f"default textures ({jar.name})")))
    if not out:
        raise TextureCatalogError(f"{jar}: its texture catalog lists none of the expected "
                                  "photos")
    return out


@lru_cache(maxsize=4)
def _cached(jar: str, mtime_ns: int) -> tuple[PhotoTexture, ...]:
    return tuple(read_catalog(jar))


def open_textures(jar: str | Path | None = None) -> tuple[PhotoTexture, ...] | None:
    """The photo textures from ``jar`` (default :func:`find_jar`), read once per process;
    ``None`` when no jar is found."""
    path = Path(jar) if jar is not None else find_jar()
    if path is None:
        return None
    if not path.is_file():
        raise TextureCatalogError(f"Sweet Home 3D jar {str(path)!r} does not exist")
    return _cached(str(path), path.stat().st_mtime_ns)


def choose(textures: tuple[PhotoTexture, ...], kinds: tuple[str, ...], look: str,
           rng: np.random.Generator) -> PhotoTexture | None:
    """One photo of one of ``kinds`` in ``look``, drawn uniformly; ``None`` if none."""
    if look not in LOOKS:
        raise ValueError(f"unknown look {look!r}; valid: {', '.join(LOOKS)}")
    pool = [t for t in textures if t.kind in kinds and t.look == look]
    return pool[int(rng.integers(len(pool)))] if pool else None
