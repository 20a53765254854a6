"""Resolve a user's ``--catalog`` choice into a Sweet Home 3D catalog or ``None``."""

from __future__ import annotations

from pathlib import Path

HELD_OUT_LIBRARY = "Scopia"
"""The Sweet Home 3D library no training house uses: the held-out looks' furniture (the
layout dataset's ``shifted`` split, world v2's ``v2_heldout``)."""
TRAIN_LIBRARIES: tuple[str, ...] = ("BlendSwap-CC-0", "BlendSwap-CC-BY", "KatorLegaz")


def open_catalog_or_none(choice: str | Path | None):
    """``"auto"``: the installed catalog if present, else ``None``; ``"none"``/``None``: no
    catalog; a path: that catalog (a missing path raises ``FileNotFoundError``)."""
    from pointnav_env.scenes.sweethome import SweetHomeCatalog

    if choice is None or str(choice).lower() == "none":
        return None
    if str(choice).lower() == "auto":
        return SweetHomeCatalog.open() if SweetHomeCatalog.available() else None
    return SweetHomeCatalog.open(Path(choice))
