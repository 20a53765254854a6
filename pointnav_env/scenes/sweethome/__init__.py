"""The Sweet Home 3D furniture catalog as a source of :class:`FurnitureModel`.

Reads the ``*.sh3f`` libraries of the Debian package ``sweethome3d-furniture`` (zip files
with a ``PluginFurnitureCatalog.properties`` and one folder of OBJ + MTL + textures per
model), maps each entry onto our furniture categories, and turns a model into a
:class:`~pointnav_env.scenes.furniture_model.FurnitureModel`:

1. the OBJ is read straight from the zip (textures too), all parts concatenated;
2. albedo per vertex: a textured part samples its texture at the vertex UVs (from a
   box-filtered copy of at most ``TEXTURE_SAMPLE_SIZE`` px, so a vertex gets the local mean
   colour rather than one texel), not multiplied by the diffuse colour, as Sweet Home 3D
   draws it; an untextured part takes its diffuse colour (Kd). Alpha is always 255 (glass
   is drawn opaque);
3. more than ``MAX_FACES`` triangles are decimated when the optional ``fast_simplification``
   is installed (coincident vertices welded first, colours taken from the nearest original
   vertex); without it the model keeps all its triangles (60 of the 260 usable models have
   more, up to 168k, mostly plants);
4. the entry's ``modelRotation`` (a row-major 3 x 3 matrix applied to the Y-up OBJ
   coordinates, as Sweet Home 3D does) and then ``up_axis_rotation("y")``. Sweet Home 3D
   models face +Z in their OBJ frame, which this maps to -Y: the front faces -Y, the back
   (headboard, backrest) is at +Y, as :mod:`~pointnav_env.scenes.furniture_model` requires;
5. a non-uniform scale to the catalog's width (X), depth (Y) and height (Z), the footprint
   box centred on the origin and the lowest point at z = 0 (metres);
6. shading: models of at most ``FLAT_SHADING_MAX_FACES`` triangles get unmerged vertices
   (three per triangle), so that vertex normals are face normals and baked lighting is flat
   and exact on these mostly boxy models (187 of the 260 OBJ files carry no normals, and
   their shared vertices would round every box corner). Larger ones (only without a
   decimator) keep the OBJ's shared vertices and thus smooth normals, which suits their
   dense organic shapes (plants, cushions) and costs a third of the memory.

Processed meshes are cached as ``.npz`` files (see :class:`SweetHomeCatalog`), so a warm
load takes about a millisecond.

Licences: every model gets a :class:`LicenseRecord` naming its creator and its library's
licence (``CC0`` for Blend Swap CC-0, ``CC-BY 3.0`` / ``CC-BY 3.0 US`` for the others).

Command line: ``python -m pointnav_env.scenes.sweethome --list`` prints the entries per
category and library and the excluded ones per reason; ``--prebuild`` loads every model
once into the cache and reports failures.

Modules: :mod:`.entries` (the entry types and the load error), :mod:`.library` (reading a
``.sh3f`` library's properties), :mod:`.categories` (mapping entries onto our categories),
:mod:`.obj_reader` (an OBJ with its materials and textures out of the zip),
:mod:`.processing` (steps 3 to 6: the model-frame mesh), :mod:`.cache` (the ``.npz`` disk
cache), :mod:`.catalog` (:class:`SweetHomeCatalog`, :func:`prebuild_cache`) and :mod:`.cli`.
Every name is importable from this package, as before the split.
"""

# ruff: noqa: F401 - re-exports: every name stays importable from the package

from __future__ import annotations

import logging
import zipfile  # part of the package namespace, as before (the tests open zips through it)

from pointnav_env.scenes.sweethome.cache import (
                                                 CACHE_ENV_VAR,
                                                 _build_into_cache,
                                                 _cache_key,
                                                 _cache_path,
                                                 _read_cache,
                                                 _write_cache,
                                                 default_cache_dir,
)
from pointnav_env.scenes.sweethome.catalog import (
                                                 DEFAULT_CATALOG_DIR,
                                                 EXCLUDED_LIBRARIES,
                                                 SweetHomeCatalog,
                                                 prebuild_cache,
)
from pointnav_env.scenes.sweethome.categories import (
                                                 _CENTER_MISC,
                                                 _CUPBOARD,
                                                 _EXCLUDED_SH3D,
                                                 _EXTRA_ROOMS,
                                                 _FLOOR_LAMP_NO,
                                                 _KITCHEN_UNIT,
                                                 _MIN_CATEGORY_HEIGHT,
                                                 _NAME_RULES,
                                                 _NOT_FURNITURE,
                                                 _OUTDOOR_TAGS,
                                                 _PLACEMENT,
                                                 _SH3D_ROOMS,
                                                 _SMALL_THING_TAGS,
                                                 _TAG_RULES,
                                                 BOOKCASE_MIN_HEIGHT,
                                                 MAX_ELEVATION,
                                                 MAX_HEIGHT,
                                                 MIN_FOOTPRINT,
                                                 MIN_HEIGHT,
                                                 ROOM_TYPES,
                                                 _blocks_view,
                                                 _category_by_name,
                                                 _misc,
                                                 _placement,
                                                 _room_types,
                                                 _rx,
                                                 classify,
)
from pointnav_env.scenes.sweethome.cli import _print_counts, main
from pointnav_env.scenes.sweethome.entries import CatalogEntry, ModelLoadError, RawEntry
from pointnav_env.scenes.sweethome.library import (
                                                 _float,
                                                 _license_name,
                                                 _raw_entries,
                                                 _read_library,
                                                 _unescape,
                                                 parse_properties,
)
from pointnav_env.scenes.sweethome.obj_reader import (
                                                 TEXTURE_SAMPLE_SIZE,
                                                 _part_colors,
                                                 _read_obj,
                                                 _sample_texture,
                                                 _ZipFolderResolver,
)
from pointnav_env.scenes.sweethome.processing import (
                                                 FLAT_SHADING_MAX_FACES,
                                                 MAX_FACES,
                                                 PROCESSING_VERSION,
                                                 _clean,
                                                 _decimate,
                                                 _decimator,
                                                 _decimator_name,
                                                 _finish,
                                                 _model,
                                                 _model_rotation,
                                                 _proportion_error,
                                                 _to_model_frame,
                                                 process_model,
)

log = logging.getLogger(__name__)
