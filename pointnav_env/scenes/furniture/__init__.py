"""Procedural furniture: low-poly, flat-shaded meshes built from boxes, cylinders and spheres.

Every builder returns a :class:`~pointnav_env.scenes.furniture_model.FurnitureModel` in the
model frame: metres, Z up, the footprint's bounding box centred on the origin in X and Y, the
lowest point at ``z = 0``; the front (seat, doors, drawers, screen) faces **-Y** and the back is
at ``y = +depth / 2``. Width is the X extent, depth the Y extent, height the Z extent.

Categories (overall sizes in :data:`SIZE_RANGES`): table, desk, chair, bed, nightstand, sofa,
armchair, coffee_table, wardrobe, bookcase, kitchen_counter, fridge, toilet, bathtub, sink,
plant, tv_stand, dresser, and the extras shelf, lamp and rug.

Geometry: each part is its own closed, outward-facing primitive whose triangles own their three
vertices (no vertex is shared), so vertex normals equal face normals and per-vertex baked
lighting shades every face flat. Parts are concatenated into one ``trimesh.Trimesh`` built with
``process=False``; the albedo is in ``mesh.visual.vertex_colors`` as (N, 4) uint8 RGBA. Legged
items (tables, desks, chairs, coffee tables, legged nightstands and dressers) have real legs
with empty space between them: the floor under a table top is free, only the legs block it.

Randomness: every draw comes from the ``numpy.random.Generator`` passed in; nothing touches
the global generators. The same generator state gives bit-identical meshes.

Example::

    rng = np.random.default_rng(0)
    model = make_furniture("table", rng, palette="wood_dark")
    world_mesh = model.placed(x=2.0, y=1.5, yaw=np.pi / 2)

Modules: :mod:`.specs` (sizes, palettes, per-category settings), :mod:`.primitives` (the
closed primitives and their assembly into a model), :mod:`.draws` (random sizes, choices and
colours), :mod:`.assemblies` (legs, seams, handles, drawers, doors, hollow boxes), the
builders by kind (:mod:`.tables_seats_beds`, :mod:`.storage`, :mod:`.bathroom`,
:mod:`.decor`) and :mod:`.registry` (:data:`FURNITURE_BUILDERS`, :func:`make_furniture`).
Every name is importable from this package, as before the split.
"""

# ruff: noqa: F401 - re-exports: every name stays importable from the package

from __future__ import annotations

from pointnav_env.scenes.furniture.assemblies import (
                                                      _apron,
                                                      _corners,
                                                      _doors,
                                                      _drawers,
                                                      _handle,
                                                      _hollow,
                                                      _hseam,
                                                      _legs,
                                                      _vseam,
)
from pointnav_env.scenes.furniture.bathroom import _build_bathtub, _build_sink, _build_toilet
from pointnav_env.scenes.furniture.decor import (
                                                      _build_lamp,
                                                      _build_plant,
                                                      _build_rug,
                                                      _foliage_blobs,
                                                      _spiky_leaves,
)
from pointnav_env.scenes.furniture.draws import (
                                                      _T,
                                                      _chance,
                                                      _draw_size,
                                                      _jitter,
                                                      _jitter_many,
                                                      _main_color,
                                                      _metal,
                                                      _palette_rgb,
                                                      _pick,
                                                      _rgba,
                                                      _shade,
                                                      _u,
)
from pointnav_env.scenes.furniture.primitives import (
                                                      _BOX_TRIS,
                                                      _SPHERE_TRIS,
                                                      _aabb,
                                                      _assemble,
                                                      _box,
                                                      _cylinder,
                                                      _ellipsoid,
                                                      _finish,
                                                      _frustum,
                                                      _Part,
                                                      _tilted,
)
from pointnav_env.scenes.furniture.registry import (
                                                      FURNITURE_BUILDERS,
                                                      FurnitureBuilder,
                                                      make_furniture,
)
from pointnav_env.scenes.furniture.specs import (
                                                      _BAR,
                                                      _BLOCKS_VIEW,
                                                      _BOOKS,
                                                      _CASE,
                                                      _FABRICS,
                                                      _FOLIAGE,
                                                      _LINEN,
                                                      _MAIN_PALETTES,
                                                      _PLACEMENT,
                                                      _PROUD,
                                                      _SCREEN,
                                                      _SEAM,
                                                      _SOIL,
                                                      _WOODS,
                                                      PALETTES,
                                                      RGB,
                                                      SIZE_RANGES,
                                                      Range,
                                                      SizeRange,
)
from pointnav_env.scenes.furniture.storage import (
                                                      _books,
                                                      _build_bookcase,
                                                      _build_cabinet,
                                                      _build_dresser,
                                                      _build_fridge,
                                                      _build_kitchen_counter,
                                                      _build_nightstand,
                                                      _build_shelf,
                                                      _build_shelving,
                                                      _build_tv_stand,
                                                      _build_wardrobe,
)
from pointnav_env.scenes.furniture.tables_seats_beds import (
                                                      _build_armchair,
                                                      _build_bed,
                                                      _build_chair,
                                                      _build_coffee_table,
                                                      _build_desk,
                                                      _build_seating,
                                                      _build_sofa,
                                                      _build_table,
)
