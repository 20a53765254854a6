"""Reading one Sweet Home 3D ``.sh3f`` library: its Java ``.properties`` catalog, its
licence, and its entries (usable ones as :class:`CatalogEntry`, the others with the
reason)."""

from __future__ import annotations

import re
import zipfile
from pathlib import Path

from pointnav_env.scenes.sweethome.categories import _blocks_view, _placement, _room_types, classify
from pointnav_env.scenes.sweethome.entries import CatalogEntry, RawEntry

# --- the properties format and the licence -------------------------------------------

def parse_properties(text: str) -> dict[str, str]:
    """Parse a Java ``.properties`` text (comments, ``key=value`` / ``key: value`` /
    ``key value``, backslash line continuation, ``\\uXXXX`` and other escapes)."""
    out: dict[str, str] = {}
    logical = ""
    for raw in text.splitlines():
        line = raw.lstrip()
        if not logical and (not line or line[0] in "#!"):
            continue
        trailing = len(line) - len(line.rstrip("\\"))
        if trailing % 2 == 1:
            logical += line[:-1]
            continue
        logical += line
        m = re.match(r"((?:[^=:\s\\]|\\.)*)\s*[=:\s]?\s*(.*)$", logical)
        logical = ""
        if m:
            out[_unescape(m.group(1))] = _unescape(m.group(2))
    return out


def _unescape(s: str) -> str:
    table = {"t": "\t", "n": "\n", "r": "\r", "f": "\f"}

    def sub(m: re.Match) -> str:
        g = m.group(1)
        if g.startswith("u"):
            return chr(int(g[1:], 16))
        return table.get(g, g)

    return re.sub(r"\\(u[0-9a-fA-F]{4}|.)", sub, s)


def _license_name(library_license: str, license_file: str) -> str:
    """A short licence name from a library's ``license=`` text, else its LICENSE.TXT."""
    for text in (library_license.lower(), license_file.lower()):
        if "public domain" in text or "creative commons zero" in text or "cc0" in text:
            return "CC0"
        if "attribution 3.0" in text:
            return "CC-BY 3.0 US" if "united states" in text else "CC-BY 3.0"
        if "attribution" in text:
            return "CC-BY"
    return library_license.strip() or "unknown (see LICENSE.TXT)"


# --- reading a library --------------------------------------------------------------

def _float(props: dict[str, str], key: str, default: float = 0.0) -> float:
    try:
        return float(props.get(key, default))
    except ValueError:
        return default


def _raw_entries(props: dict[str, str]) -> list[RawEntry]:
    numbers = sorted(int(k.split("#")[1]) for k in props if re.fullmatch(r"id#\d+", k))
    out = []
    for n in numbers:
        g = props.get
        try:
            rotation = tuple(float(x) for x in g(f"modelRotation#{n}", "").split())
        except ValueError:
            rotation = ()  # unreadable: ignored
        out.append(RawEntry(
            id=g(f"id#{n}", ""), name=g(f"name#{n}", ""),
            sh3d_category=g(f"category#{n}", ""),
            tags=tuple(t.strip() for t in g(f"tags#{n}", "").split(",") if t.strip()),
            width=_float(props, f"width#{n}") / 100.0,
            depth=_float(props, f"depth#{n}") / 100.0,
            height=_float(props, f"height#{n}") / 100.0,
            elevation=_float(props, f"elevation#{n}") / 100.0,
            door_or_window=g(f"doorOrWindow#{n}", "false").strip().lower() == "true",
            light=f"lightSourceX#{n}" in props,
            creator=g(f"creator#{n}", "unknown"),
            model=g(f"model#{n}", "").lstrip("/"),
            rotation=rotation if len(rotation) == 9 else None))
    return out


def _read_library(zip_path: Path) -> tuple[list[CatalogEntry], list[tuple[str, str]]]:
    """Usable entries of one library and the ``(id, reason)`` of those left out."""
    lib = zip_path.stem
    with zipfile.ZipFile(zip_path) as zf:
        props = parse_properties(zf.read("PluginFurnitureCatalog.properties")
                                 .decode("iso-8859-1"))
        names = {n.upper(): n for n in zf.namelist()}
        lic_file = (zf.read(names["LICENSE.TXT"]).decode("utf-8", "replace")
                    if "LICENSE.TXT" in names else "")
    license_name = _license_name(props.get("license", ""), lic_file)
    entries, excluded = [], []
    for raw in _raw_entries(props):
        category, reason = classify(raw)
        if category is None:
            excluded.append((raw.id, reason))
            continue
        entries.append(CatalogEntry(
            id=raw.id, name=raw.name, library=lib, category=category,
            sh3d_category=raw.sh3d_category,
            room_types=_room_types(category, raw.sh3d_category, raw.tags),
            width=raw.width, depth=raw.depth, height=raw.height, creator=raw.creator,
            license=license_name, model_path_in_zip=raw.model, zip_path=zip_path,
            blocks_view=_blocks_view(category, raw.height),
            placement=_placement(category, raw.name), model_rotation=raw.rotation,
            tags=raw.tags))
    return entries, excluded
