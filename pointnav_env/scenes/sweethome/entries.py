"""The types of the Sweet Home 3D catalog: a usable :class:`CatalogEntry`, the
:class:`RawEntry` fields as read from a library, and :class:`ModelLoadError`."""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path

from pointnav_env.scenes.furniture_model import Placement
from pointnav_env.scenes.scene import LicenseRecord

# --- catalog entries ------------------------------------------------------------------

@dataclass(frozen=True)
class CatalogEntry:
    """One usable model of the catalog. Sizes in metres, as the catalog gives them (the
    loaded model is scaled to exactly these).

    Attributes:
        id: the catalog id, e.g. ``"Blend Swap CC-0#bed1"``; unique over the libraries.
        name: English display name, e.g. ``"Bed"``.
        library: the library's file stem, e.g. ``"BlendSwap-CC-0"``.
        category: our category (one of ``scene.FURNITURE_CATEGORIES``).
        sh3d_category: Sweet Home 3D's category, e.g. ``"Bedroom"``.
        room_types: the room types it suits, e.g. ``("bedroom",)``.
        width, depth, height: extents along the model's X, Y (front-back) and Z.
        creator, license: attribution (license as ``"CC0"``, ``"CC-BY 3.0"``, ...).
        model_path_in_zip: the OBJ's path inside the zip, without a leading slash.
        zip_path: the ``.sh3f`` file.
        blocks_view, placement: as in :class:`FurnitureModel`.
        model_rotation: row-major 3 x 3 rotation of the Y-up OBJ, or ``None``.
        tags: the catalog's tags.
    """

    id: str
    name: str
    library: str
    category: str
    sh3d_category: str
    room_types: tuple[str, ...]
    width: float
    depth: float
    height: float
    creator: str
    license: str
    model_path_in_zip: str
    zip_path: Path
    blocks_view: bool
    placement: Placement
    model_rotation: tuple[float, ...] | None = None
    tags: tuple[str, ...] = ()

    @property
    def license_record(self) -> LicenseRecord:
        return LicenseRecord(asset=self.id, creator=self.creator, license=self.license,
                             source=f"Sweet Home 3D furniture library {self.library}")


class ModelLoadError(RuntimeError):
    """A catalog model could not be turned into a mesh."""


@dataclass(frozen=True)
class RawEntry:
    """The catalog's fields of one entry as read, sizes in metres (input of
    :func:`classify`)."""

    id: str
    name: str
    sh3d_category: str
    tags: tuple[str, ...]
    width: float
    depth: float
    height: float
    elevation: float
    door_or_window: bool
    light: bool
    creator: str
    model: str
    rotation: tuple[float, ...] | None
