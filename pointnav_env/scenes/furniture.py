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
"""

from __future__ import annotations

from collections.abc import Sequence
from typing import NamedTuple, Protocol, TypeVar

import numpy as np
import trimesh

from pointnav_env.scenes.furniture_model import FurnitureModel, Placement

Range = tuple[float, float]
_T = TypeVar("_T")
RGB = tuple[int, int, int]


class SizeRange(NamedTuple):
    """Overall bounding-box extents of a category, each ``(min, max)`` in metres."""

    width: Range  # X, left-right
    depth: Range  # Y, front-back
    height: Range  # Z


SIZE_RANGES: dict[str, SizeRange] = {
    "table": SizeRange((1.2, 2.0), (0.75, 1.0), (0.72, 0.78)),
    "desk": SizeRange((1.0, 1.6), (0.55, 0.8), (0.72, 0.77)),
    "chair": SizeRange((0.4, 0.5), (0.42, 0.55), (0.8, 1.0)),
    "bed": SizeRange((0.94, 1.9), (1.95, 2.15), (0.8, 1.2)),
    "nightstand": SizeRange((0.4, 0.55), (0.35, 0.45), (0.45, 0.65)),
    "sofa": SizeRange((1.6, 2.4), (0.8, 1.0), (0.75, 0.95)),
    "armchair": SizeRange((0.7, 0.95), (0.75, 0.95), (0.75, 1.0)),
    "coffee_table": SizeRange((0.8, 1.3), (0.45, 0.8), (0.38, 0.5)),
    "wardrobe": SizeRange((0.8, 2.0), (0.55, 0.65), (1.8, 2.2)),
    "bookcase": SizeRange((0.6, 1.2), (0.28, 0.4), (1.6, 2.2)),
    "kitchen_counter": SizeRange((1.2, 3.0), (0.6, 0.65), (0.87, 0.93)),
    "fridge": SizeRange((0.55, 0.75), (0.6, 0.75), (1.7, 2.0)),
    "toilet": SizeRange((0.36, 0.44), (0.62, 0.75), (0.72, 0.85)),
    "bathtub": SizeRange((1.5, 1.8), (0.7, 0.8), (0.52, 0.6)),
    "sink": SizeRange((0.5, 1.0), (0.42, 0.55), (0.8, 1.06)),
    "plant": SizeRange((0.2, 0.9), (0.2, 0.9), (0.5, 1.8)),
    "tv_stand": SizeRange((1.0, 2.0), (0.35, 0.5), (1.1, 1.3)),
    "dresser": SizeRange((0.8, 1.6), (0.4, 0.55), (0.8, 1.2)),
    "shelf": SizeRange((0.6, 1.2), (0.28, 0.4), (0.7, 1.2)),
    "lamp": SizeRange((0.3, 0.5), (0.3, 0.5), (1.4, 1.8)),
    "rug": SizeRange((1.2, 3.0), (0.8, 2.0), (0.006, 0.02)),
}
"""Overall extents per category (what ``FurnitureModel.width/depth/height`` fall into)."""

PALETTES: dict[str, RGB] = {
    "wood_light": (200, 165, 118),
    "wood_medium": (150, 104, 64),
    "wood_dark": (92, 62, 42),
    "painted_white": (232, 230, 224),
    "painted_grey": (146, 148, 150),
    "painted_black": (50, 50, 52),
    "painted_sage": (150, 164, 140),
    "fabric_grey": (118, 118, 122),
    "fabric_beige": (190, 174, 148),
    "fabric_blue": (72, 90, 118),
    "fabric_green": (92, 112, 84),
    "fabric_red": (138, 66, 60),
    "leather_brown": (112, 72, 46),
    "metal_steel": (172, 174, 176),
    "metal_dark": (68, 68, 72),
    "ceramic_white": (240, 240, 236),
    "stone_light": (214, 208, 198),
    "stone_dark": (64, 64, 66),
    "terracotta": (170, 98, 70),
}
"""Named base albedos (sRGB). A builder jitters the chosen one a little per item."""

_WOODS = ("wood_light", "wood_medium", "wood_dark")
_CASE = _WOODS + ("painted_white", "painted_grey")
_FABRICS = ("fabric_grey", "fabric_beige", "fabric_blue", "fabric_green", "fabric_red")
_MAIN_PALETTES: dict[str, tuple[str, ...]] = {
    "table": _CASE, "desk": _CASE + ("painted_black",), "chair": _CASE + ("painted_black",),
    "bed": _WOODS + ("painted_white",) + _FABRICS[:3], "nightstand": _CASE, "dresser": _CASE,
    "sofa": _FABRICS + ("leather_brown",), "armchair": _FABRICS + ("leather_brown",),
    "coffee_table": _CASE + ("painted_black",), "wardrobe": _CASE, "bookcase": _CASE,
    "shelf": _CASE + ("painted_black",), "tv_stand": _CASE + ("painted_black",),
    "kitchen_counter": ("painted_white", "painted_grey", "painted_sage", "wood_light",
                        "wood_medium"),
    "fridge": ("painted_white", "metal_steel", "painted_black"), "toilet": ("ceramic_white",),
    "bathtub": ("ceramic_white",), "sink": _CASE, "lamp": ("metal_steel", "metal_dark",
                                                          "painted_white", "painted_black"),
    "plant": ("ceramic_white", "terracotta", "painted_grey", "painted_black", "stone_dark"),
    "rug": _FABRICS + ("stone_light",),
}
_FOLIAGE: tuple[RGB, ...] = ((64, 100, 48), (88, 118, 62), (52, 86, 46), (96, 112, 58))
_BOOKS: tuple[RGB, ...] = ((125, 52, 45), (44, 62, 92), (52, 82, 58), (182, 162, 122),
                           (92, 70, 50), (204, 194, 174), (62, 62, 66), (142, 112, 62))
_LINEN: RGB = (236, 234, 228)
_SOIL: RGB = (70, 52, 38)
_SCREEN: RGB = (22, 22, 25)

_PLACEMENT: dict[str, Placement] = {
    **{c: "wall" for c in ("bed", "sofa", "wardrobe", "bookcase", "kitchen_counter", "fridge",
                           "toilet", "tv_stand", "dresser", "desk", "nightstand", "sink",
                           "shelf")},
    **{c: "corner" for c in ("bathtub", "plant", "lamp")},
    **{c: "center" for c in ("table", "coffee_table", "chair", "armchair", "rug")},
}
_BLOCKS_VIEW = frozenset({"wardrobe", "bookcase", "fridge"})

_SEAM = 0.004  # width of a door/drawer seam, m
_PROUD = 0.003  # how far seams stand in front of a cabinet face, m
_BAR = 0.014  # cross-section of a bar handle, m


# --- primitives -----------------------------------------------------------------------------
class _Part(NamedTuple):
    """Closed primitive(s): (T, 3, 3) triangle corners in metres and a (4,) uint8 RGBA
    colour, or a (T, 4) colour per triangle."""

    tris: np.ndarray
    color: np.ndarray


_BOX_TRIS = trimesh.creation.box(extents=(1.0, 1.0, 1.0)).triangles.copy()  # (12, 3, 3)
_SPHERE_TRIS = trimesh.creation.icosphere(subdivisions=1).triangles.copy()  # (80, 3, 3)


def _aabb(lo: Sequence[float], hi: Sequence[float], color: np.ndarray) -> _Part:
    """Axis-aligned box between corners ``lo`` and ``hi`` (m), 12 outward triangles."""
    lo_, hi_ = np.asarray(lo, dtype=float), np.asarray(hi, dtype=float)
    return _Part(_BOX_TRIS * (hi_ - lo_) + (lo_ + hi_) / 2.0, color)


def _box(size: Sequence[float], center: Sequence[float], color: np.ndarray) -> _Part:
    """Axis-aligned box of ``size`` (m) centred at ``center`` (m)."""
    return _Part(_BOX_TRIS * np.asarray(size, dtype=float) + np.asarray(center, dtype=float),
                 color)


def _frustum(xy: Sequence[float], z0: float, z1: float, r0: Sequence[float],
             r1: Sequence[float], color: np.ndarray, sections: int = 12) -> _Part:
    """Vertical (elliptic) frustum on axis ``xy`` from ``z0`` to ``z1`` with (rx, ry) radii
    ``r0`` at the bottom and ``r1`` at the top (m); a zero top radius makes a cone."""
    a = np.linspace(0.0, 2.0 * np.pi, sections, endpoint=False)
    ring = np.stack([np.cos(a), np.sin(a)], axis=1)
    nxt = np.roll(ring, -1, axis=0)
    cx, cy = float(xy[0]), float(xy[1])

    def pts(r: Sequence[float], z: float, u: np.ndarray) -> np.ndarray:
        return np.column_stack([cx + r[0] * u[:, 0], cy + r[1] * u[:, 1], np.full(len(u), z)])

    b, bn = pts(r0, z0, ring), pts(r0, z0, nxt)
    t, tn = pts(r1, z1, ring), pts(r1, z1, nxt)
    cb = np.broadcast_to([cx, cy, z0], b.shape)
    ct = np.broadcast_to([cx, cy, z1], b.shape)
    if max(r1) <= 0.0:
        tris = [np.stack([b, bn, ct], 1), np.stack([cb, bn, b], 1)]
    else:
        tris = [np.stack([b, bn, tn], 1), np.stack([b, tn, t], 1),
                np.stack([cb, bn, b], 1), np.stack([ct, t, tn], 1)]
    return _Part(np.concatenate(tris), color)


def _cylinder(xy: Sequence[float], z0: float, z1: float, radius: float,
              color: np.ndarray) -> _Part:
    """Vertical cylinder of ``radius`` (m) on axis ``xy`` from ``z0`` to ``z1``, 12 sides."""
    return _frustum(xy, z0, z1, (radius, radius), (radius, radius), color)


def _ellipsoid(center: Sequence[float], radii: Sequence[float], color: np.ndarray) -> _Part:
    """Icosphere (subdivisions=1, 80 triangles) scaled to ``radii`` (m) at ``center``."""
    return _Part(_SPHERE_TRIS * np.asarray(radii, dtype=float) + np.asarray(center, dtype=float),
                 color)


def _tilted(part: _Part, pivot: Sequence[float], tilt: float, azimuth: float) -> _Part:
    """``part`` rotated about ``pivot`` so that its +Z leans by ``tilt`` rad toward the
    horizontal direction ``azimuth`` (rad, CCW from +X)."""
    k = np.array([-np.sin(azimuth), np.cos(azimuth), 0.0])
    kx = np.array([[0.0, -k[2], k[1]], [k[2], 0.0, -k[0]], [-k[1], k[0], 0.0]])
    rot = np.eye(3) + np.sin(tilt) * kx + (1.0 - np.cos(tilt)) * (kx @ kx)
    p = np.asarray(pivot, dtype=float)
    return _Part((part.tris - p) @ rot.T + p, part.color)


def _assemble(parts: Sequence[_Part]) -> trimesh.Trimesh:
    """Concatenate parts into one unmerged mesh and move it into the model frame (footprint
    bbox centred on the origin in X and Y, lowest point at z = 0)."""
    tris = np.concatenate([p.tris for p in parts])
    colors = np.concatenate([np.repeat(p.color, 3, axis=0) if p.color.ndim == 2
                             else np.broadcast_to(p.color, (3 * len(p.tris), 4))
                             for p in parts])
    verts = tris.reshape(-1, 3)
    lo, hi = verts.min(axis=0), verts.max(axis=0)
    verts = verts - np.array([(lo[0] + hi[0]) / 2.0, (lo[1] + hi[1]) / 2.0, lo[2]])
    faces = np.arange(len(verts), dtype=np.int64).reshape(-1, 3)
    return trimesh.Trimesh(vertices=verts, faces=faces, vertex_colors=colors, process=False)


def _finish(category: str, parts: Sequence[_Part]) -> FurnitureModel:
    return FurnitureModel(category=category, mesh=_assemble(parts),
                          blocks_view=category in _BLOCKS_VIEW, placement=_PLACEMENT[category])


# --- colours and draws ------------------------------------------------------------------------
def _u(rng: np.random.Generator, lo: float, hi: float) -> float:
    return float(rng.uniform(lo, hi))


def _chance(rng: np.random.Generator, p: float) -> bool:
    return bool(rng.random() < p)


def _pick(rng: np.random.Generator, options: Sequence[_T]) -> _T:
    return options[int(rng.integers(len(options)))]


def _rgba(rgb: np.ndarray) -> np.ndarray:
    """(..., 3) float sRGB in [0, 255] -> (..., 4) uint8 RGBA, opaque."""
    out = np.full(rgb.shape[:-1] + (4,), 255, dtype=np.uint8)
    out[..., :3] = np.clip(np.round(rgb), 0.0, 255.0)
    return out


def _jitter_many(rng: np.random.Generator, rgb: np.ndarray, amount: float) -> np.ndarray:
    """(n, 4) uint8 RGBA: each row of ``rgb`` (n, 3) with a random brightness change of up
    to +-``amount`` and a third of that per channel."""
    n = len(rgb)
    f = (1.0 + rng.uniform(-amount, amount, (n, 1))) * (
        1.0 + rng.uniform(-amount, amount, (n, 3)) / 3.0)
    return _rgba(rgb * f)


def _jitter(rng: np.random.Generator, rgb: Sequence[int], amount: float = 0.06) -> np.ndarray:
    """(4,) uint8 RGBA: ``rgb`` with a random brightness change of up to +-``amount`` and a
    third of that per channel."""
    return _jitter_many(rng, np.asarray(rgb, dtype=float)[None], amount)[0]


def _shade(color: np.ndarray, factor: float) -> np.ndarray:
    """``color`` made darker (factor < 1) or lighter, alpha kept."""
    return _rgba(color[:3].astype(float) * factor)


def _palette_rgb(name: str) -> RGB:
    if name not in PALETTES:
        raise ValueError(f"unknown palette {name!r}; choose one of {sorted(PALETTES)}")
    return PALETTES[name]


def _main_color(rng: np.random.Generator, category: str, palette: str | None) -> np.ndarray:
    """The item's main material: ``palette`` if given, else one of the category's palettes."""
    name = palette if palette is not None else _pick(rng, _MAIN_PALETTES[category])
    return _jitter(rng, _palette_rgb(name))


def _draw_size(rng: np.random.Generator, category: str) -> tuple[float, float, float]:
    r = SIZE_RANGES[category]
    return _u(rng, *r.width), _u(rng, *r.depth), _u(rng, *r.height)


# --- reusable assemblies -------------------------------------------------------------------
def _corners(x_half: float, y0: float, y1: float, inset: float,
             size: float) -> list[tuple[float, float]]:
    """Centres of four legs of ``size`` (m) inset from the rectangle [-x_half, x_half] x
    [y0, y1]."""
    a = x_half - inset - size / 2.0
    return [(sx * a, y) for sx in (-1.0, 1.0)
            for y in (y0 + inset + size / 2.0, y1 - inset - size / 2.0)]


def _legs(centres: Sequence[tuple[float, float]], z0: float, z1: float, size: float,
          round_: bool, color: np.ndarray) -> list[_Part]:
    """Vertical legs of cross-section ``size`` (m; diameter if ``round_``) from z0 to z1."""
    if round_:
        return [_cylinder(c, z0, z1, size / 2.0, color) for c in centres]
    return [_aabb((x - size / 2, y - size / 2, z0), (x + size / 2, y + size / 2, z1), color)
            for x, y in centres]


def _apron(centres: Sequence[tuple[float, float]], z0: float, z1: float, size: float,
           color: np.ndarray, thick: float = 0.02) -> list[_Part]:
    """Rails between four corner legs (as from :func:`_corners`) just under a top."""
    xs = sorted({c[0] for c in centres})
    ys = sorted({c[1] for c in centres})
    h = size / 2.0
    parts = [_aabb((xs[0] + h, y - thick / 2, z0), (xs[1] - h, y + thick / 2, z1), color)
             for y in ys]
    parts += [_aabb((x - thick / 2, ys[0] + h, z0), (x + thick / 2, ys[1] - h, z1), color)
              for x in xs]
    return parts


def _vseam(x: float, z0: float, z1: float, y: float, color: np.ndarray) -> _Part:
    """A vertical seam line standing just in front of the face at ``y``."""
    return _aabb((x - _SEAM / 2, y - _PROUD, z0), (x + _SEAM / 2, y, z1), color)


def _hseam(z: float, x0: float, x1: float, y: float, color: np.ndarray) -> _Part:
    """A horizontal seam line standing just in front of the face at ``y``."""
    return _aabb((x0, y - _PROUD, z - _SEAM / 2), (x1, y, z + _SEAM / 2), color)


def _handle(x: float, z: float, length: float, vertical: bool, y: float, proud: float,
            color: np.ndarray) -> _Part:
    """A bar handle centred at (x, z), ``proud`` m in front of the face at ``y``."""
    sx, sz = (_BAR, length) if vertical else (length, _BAR)
    return _aabb((x - sx / 2, y - proud, z - sz / 2), (x + sx / 2, y, z + sz / 2), color)


def _drawers(x0: float, x1: float, zs: Sequence[float], cols: int, y: float, proud: float,
             seam: np.ndarray, metal: np.ndarray) -> list[_Part]:
    """Drawer fronts on the face at ``y``: rows between consecutive heights ``zs`` (m),
    ``cols`` columns, seams between them and a bar handle on each."""
    xb = np.linspace(x0, x1, cols + 1)
    parts = [_hseam(z, x0, x1, y, seam) for z in zs[1:-1]]
    parts += [_vseam(x, zs[0], zs[-1], y, seam) for x in xb[1:-1]]
    bar = min(0.22, 0.4 * (xb[1] - xb[0]))
    for za, zb in zip(zs[:-1], zs[1:]):
        zc = zb - min(0.06, 0.4 * (zb - za))
        parts += [_handle((xa + xc) / 2, zc, bar, False, y, proud, metal)
                  for xa, xc in zip(xb[:-1], xb[1:])]
    return parts


def _doors(x0: float, x1: float, z0: float, z1: float, n: int, y: float, proud: float,
           handle_z: float, seam: np.ndarray, metal: np.ndarray) -> list[_Part]:
    """``n`` doors side by side on the face at ``y`` with vertical handles near the meeting
    edges of door pairs, centred at ``handle_z`` (m)."""
    xb = np.linspace(x0, x1, n + 1)
    parts = [_vseam(x, z0, z1, y, seam) for x in xb[1:-1]]
    length = min(0.3, 0.35 * (z1 - z0))
    inset = min(0.04, 0.2 * (xb[1] - xb[0]))
    for i in range(n):
        right = i % 2 == 0 and (i + 1 < n or n == 1)
        x = xb[i + 1] - inset if right else xb[i] + inset
        parts.append(_handle(x, handle_z, length, True, y, proud, metal))
    return parts


def _hollow(x0: float, x1: float, y0: float, y1: float, z0: float, z1: float, wall: float,
            bottom: float, color: np.ndarray) -> list[_Part]:
    """An open-topped box (tub, basin): a bottom slab and four walls of thickness ``wall``."""
    zb = z0 + bottom
    return [_aabb((x0, y0, z0), (x1, y1, zb), color),
            _aabb((x0, y0, zb), (x1, y0 + wall, z1), color),
            _aabb((x0, y1 - wall, zb), (x1, y1, z1), color),
            _aabb((x0, y0 + wall, zb), (x0 + wall, y1 - wall, z1), color),
            _aabb((x1 - wall, y0 + wall, zb), (x1, y1 - wall, z1), color)]


def _metal(rng: np.random.Generator) -> np.ndarray:
    return _jitter(rng, PALETTES[_pick(rng, ("metal_steel", "metal_dark"))], 0.04)


# --- builders -------------------------------------------------------------------------------
def _build_table(rng: np.random.Generator, palette: str | None = None) -> FurnitureModel:
    """Dining table: four legs (0.04-0.06 m) and a 0.025-0.045 m top, maybe an apron whose
    bottom stays above 0.6 m."""
    w, d, h = _draw_size(rng, "table")
    wood = _main_color(rng, "table", palette)
    top_t, leg, inset = _u(rng, 0.025, 0.045), _u(rng, 0.04, 0.06), _u(rng, 0.03, 0.1)
    leg_c = wood if _chance(rng, 0.75) else _jitter(rng, PALETTES["metal_dark"])
    zu = h - top_t
    centres = _corners(w / 2, -d / 2, d / 2, inset, leg)
    parts = [_aabb((-w / 2, -d / 2, zu), (w / 2, d / 2, h), wood)]
    parts += _legs(centres, 0.0, zu, leg, _chance(rng, 0.35), leg_c)
    if _chance(rng, 0.6):
        parts += _apron(centres, zu - _u(rng, 0.05, 0.07), zu, leg, _shade(wood, 0.92))
    return _finish("table", parts)


def _build_desk(rng: np.random.Generator, palette: str | None = None) -> FurnitureModel:
    """Desk: a top on four legs, or on two legs and a drawer pedestal at one side."""
    w, d, h = _draw_size(rng, "desk")
    c = _main_color(rng, "desk", palette)
    top_t, leg, inset = _u(rng, 0.025, 0.04), _u(rng, 0.035, 0.06), _u(rng, 0.02, 0.06)
    zu, round_ = h - top_t, _chance(rng, 0.3)
    parts = [_aabb((-w / 2, -d / 2, zu), (w / 2, d / 2, h), c)]
    centres = _corners(w / 2, -d / 2, d / 2, inset, leg)
    if _chance(rng, 0.5):
        side = 1.0 if _chance(rng, 0.5) else -1.0
        pw = _u(rng, 0.33, 0.4 * w)
        xa, xb = sorted((side * (w / 2 - inset), side * (w / 2 - inset - pw)))
        yf = -d / 2 + 0.03
        parts.append(_aabb((xa, yf, 0.0), (xb, d / 2 - 0.02, zu), c))
        zs = [0.02, 0.45 * zu, 0.72 * zu, zu - 0.005]
        parts += _drawers(xa, xb, zs, 1, yf, 0.015, _shade(c, 0.6), _metal(rng))
        centres = [p for p in centres if p[0] * side < 0]
    parts += _legs(centres, 0.0, zu, leg, round_, c)
    return _finish("desk", parts)


def _build_chair(rng: np.random.Generator, palette: str | None = None) -> FurnitureModel:
    """Chair: four legs (0.03-0.045 m), seat top at 0.43-0.48 m, posts and a panel or slat
    backrest at the back (+Y)."""
    w, d, h = _draw_size(rng, "chair")
    c = _main_color(rng, "chair", palette)
    seat_c = _jitter(rng, PALETTES[_pick(rng, _FABRICS)]) if _chance(rng, 0.4) else c
    st, seat_t = _u(rng, 0.43, 0.48), _u(rng, 0.03, 0.05)
    leg, inset = _u(rng, 0.03, 0.045), _u(rng, 0.005, 0.02)
    centres = _corners(w / 2, -d / 2, d / 2, inset, leg)
    parts = [_aabb((-w / 2, -d / 2, st - seat_t), (w / 2, d / 2, st), seat_c)]
    parts += _legs(centres, 0.0, st - seat_t, leg, _chance(rng, 0.3), c)
    back = [p for p in centres if p[1] > 0]
    parts += _legs(back, st, h, leg, False, c)
    xi, yb = w / 2 - inset - leg, back[0][1]
    if _chance(rng, 0.5):
        z0 = max(st + 0.12, h - _u(rng, 0.15, 0.35))
        parts.append(_aabb((-xi, yb - 0.011, z0), (xi, yb + 0.011, h), c))
    else:
        for z in np.linspace(st + 0.15, h - 0.04, int(rng.integers(2, 4))):
            parts.append(_aabb((-xi, yb - 0.008, z - 0.03), (xi, yb + 0.008, z + 0.03), c))
    return _finish("chair", parts)


def _build_bed(rng: np.random.Generator, palette: str | None = None) -> FurnitureModel:
    """Bed, single (0.9-1.0 m mattress) or double (1.4-1.8 m): base box to 0.3-0.42 m,
    mattress, pillows, a duvet and a headboard at the back (+Y)."""
    double = _chance(rng, 0.5)
    mw = _u(rng, 1.4, 1.8) if double else _u(rng, 0.9, 1.0)
    ml, fm, ht = _u(rng, 1.9, 2.0), _u(rng, 0.02, 0.05), _u(rng, 0.04, 0.08)
    w, d, h = mw + 2 * fm, ml + fm + ht, _u(rng, *SIZE_RANGES["bed"].height)
    c = _main_color(rng, "bed", palette)
    bh, mt = _u(rng, 0.3, 0.42), _u(rng, 0.15, 0.22)
    yb, top = d / 2 - ht, bh + mt
    linen = _jitter(rng, _LINEN, 0.03)
    parts = [_aabb((-w / 2, -d / 2, 0.0), (w / 2, yb, bh), c),
             _aabb((-w / 2, yb, 0.0), (w / 2, d / 2, h), _shade(c, 0.95)),
             _aabb((-mw / 2, -d / 2 + fm, bh), (mw / 2, yb, top), linen)]
    n = 2 if double else 1
    pw, pd, pt = min(_u(rng, 0.5, 0.7), (mw - 0.1) / n), _u(rng, 0.35, 0.45), _u(rng, 0.1, 0.14)
    py1 = yb - 0.04
    for x in np.linspace(-(mw / 2) + mw / (2 * n), mw / 2 - mw / (2 * n), n):
        parts.append(_aabb((x - pw / 2, py1 - pd, top), (x + pw / 2, py1, top + pt), linen))
    drape = 0.8 * fm
    duvet = _jitter(rng, PALETTES[_pick(rng, _FABRICS + ("painted_white",))])
    parts.append(_aabb((-mw / 2 - drape, -d / 2 + fm - drape, top - min(0.12, mt - 0.02)),
                       (mw / 2 + drape, py1 - pd - _u(rng, 0.03, 0.15), top + 0.03), duvet))
    return _finish("bed", parts)


def _build_cabinet(rng: np.random.Generator, category: str, palette: str | None,
                   rows: tuple[int, int], legs_p: float) -> FurnitureModel:
    """Nightstand / dresser: a chest of 1-5 drawer rows, on the floor or on short legs."""
    w, d, h = _draw_size(rng, category)
    c = _main_color(rng, category, palette)
    hp = _u(rng, 0.012, 0.022)
    yf, parts = -d / 2 + hp, []
    z0 = 0.0
    if _chance(rng, legs_p):
        z0, leg = _u(rng, 0.1, 0.18), _u(rng, 0.03, 0.045)
        cs = _corners(w / 2, yf, d / 2, _u(rng, 0.0, 0.03), leg)
        parts += _legs(cs, 0.0, z0, leg, _chance(rng, 0.4), _shade(c, 0.9))
    parts.append(_aabb((-w / 2, yf, z0), (w / 2, d / 2, h), c))
    n = int(rng.integers(rows[0], rows[1] + 1))
    cols = 2 if w >= 1.1 else 1
    plinth = 0.0 if z0 > 0 else _u(rng, 0.04, 0.08)
    zs = list(np.linspace(z0 + plinth, h - 0.02, n + 1))
    if plinth:
        parts.append(_aabb((-w / 2, yf - _PROUD, 0.0), (w / 2, yf, plinth), _shade(c, 0.7)))
    parts += _drawers(-w / 2, w / 2, zs, cols, yf, hp, _shade(c, 0.6), _metal(rng))
    return _finish(category, parts)


def _build_nightstand(rng: np.random.Generator, palette: str | None = None) -> FurnitureModel:
    """Nightstand: 1-2 drawers, standing on the floor or on four 0.1-0.18 m legs."""
    return _build_cabinet(rng, "nightstand", palette, (1, 2), 0.45)


def _build_dresser(rng: np.random.Generator, palette: str | None = None) -> FurnitureModel:
    """Dresser (chest of drawers, 0.8-1.2 m): 3-5 rows, two columns when wide."""
    return _build_cabinet(rng, "dresser", palette, (3, 5), 0.35)


def _build_seating(rng: np.random.Generator, category: str, palette: str | None,
                   seats: int) -> FurnitureModel:
    """Sofa / armchair: solid base, ``seats`` seat cushions at 0.40-0.48 m, back, arms."""
    w, d, h = _draw_size(rng, category)
    fab = _main_color(rng, category, palette)
    cush = _shade(fab, _u(rng, 0.92, 1.06))
    aw = _u(rng, 0.1, 0.22 if seats > 1 else 0.16)
    ah, bt = _u(rng, 0.55, min(0.7, h - 0.08)), _u(rng, 0.15, 0.25)
    st, ct = _u(rng, 0.4, 0.48), _u(rng, 0.1, 0.16)
    bz, parts = 0.0, []
    if _chance(rng, 0.5):
        bz, foot = _u(rng, 0.05, 0.12), _u(rng, 0.04, 0.06)
        feet_c = _jitter(rng, PALETTES[_pick(rng, ("wood_dark", "metal_dark", "wood_medium"))])
        parts += _legs(_corners(w / 2, -d / 2, d / 2, 0.03, foot), 0.0, bz, foot,
                       _chance(rng, 0.5), feet_c)
    xi = w / 2 - aw
    parts += [_aabb((-w / 2, -d / 2, bz), (-xi, d / 2, ah), fab),
              _aabb((xi, -d / 2, bz), (w / 2, d / 2, ah), fab),
              _aabb((-xi, -d / 2, bz), (xi, d / 2 - bt, st - ct), fab),
              _aabb((-xi, d / 2 - bt, bz), (xi, d / 2, h), fab)]
    gap, yb = 0.012, d / 2 - bt
    xs = np.linspace(-xi, xi, seats + 1)
    parts += [_aabb((xa + gap / 2, -d / 2, st - ct), (xb - gap / 2, yb - 0.005, st), cush)
              for xa, xb in zip(xs[:-1], xs[1:])]
    if _chance(rng, 0.7):
        t, ztop = _u(rng, 0.1, 0.15), h - _u(rng, 0.04, 0.1)
        parts += [_aabb((xa + gap / 2, yb - t, st), (xb - gap / 2, yb, ztop), cush)
                  for xa, xb in zip(xs[:-1], xs[1:])]
    return _finish(category, parts)


def _build_sofa(rng: np.random.Generator, palette: str | None = None) -> FurnitureModel:
    """Sofa with 2-3 seats."""
    return _build_seating(rng, "sofa", palette, int(rng.integers(2, 4)))


def _build_armchair(rng: np.random.Generator, palette: str | None = None) -> FurnitureModel:
    """Armchair: a one-seat sofa."""
    return _build_seating(rng, "armchair", palette, 1)


def _build_coffee_table(rng: np.random.Generator, palette: str | None = None) -> FurnitureModel:
    """Coffee table: four legs (0.035-0.06 m) and a 0.02-0.05 m top at 0.38-0.5 m."""
    w, d, h = _draw_size(rng, "coffee_table")
    c = _main_color(rng, "coffee_table", palette)
    top_t, leg, inset = _u(rng, 0.02, 0.05), _u(rng, 0.035, 0.06), _u(rng, 0.02, 0.08)
    leg_c = c if _chance(rng, 0.7) else _jitter(rng, PALETTES["metal_dark"])
    parts = [_aabb((-w / 2, -d / 2, h - top_t), (w / 2, d / 2, h), c)]
    parts += _legs(_corners(w / 2, -d / 2, d / 2, inset, leg), 0.0, h - top_t, leg,
                   _chance(rng, 0.4), leg_c)
    return _finish("coffee_table", parts)


def _build_wardrobe(rng: np.random.Generator, palette: str | None = None) -> FurnitureModel:
    """Wardrobe (1.8-2.2 m): carcass, plinth, 2-4 doors with seams and bar handles, maybe a
    row of top cupboards."""
    w, d, h = _draw_size(rng, "wardrobe")
    c = _main_color(rng, "wardrobe", palette)
    hp, plinth = _u(rng, 0.015, 0.03), _u(rng, 0.05, 0.1)
    yf, seam, metal = -d / 2 + hp, _shade(c, 0.6), _metal(rng)
    n = max(2, int(round(w / 0.5)))
    parts = [_aabb((-w / 2, yf, 0.0), (w / 2, d / 2, h), c),
             _aabb((-w / 2, yf - _PROUD, 0.0), (w / 2, yf, plinth), _shade(c, 0.7))]
    z1 = h - 0.01
    if _chance(rng, 0.5):
        z1 = h - _u(rng, 0.35, 0.45)
        parts.append(_hseam(z1, -w / 2, w / 2, yf, seam))
        xs = np.linspace(-w / 2, w / 2, n + 1)[1:-1]
        parts += [_vseam(x, z1, h - 0.01, yf, seam) for x in xs]
    parts += _doors(-w / 2, w / 2, plinth, z1, n, yf, hp, _u(rng, 1.0, 1.1), seam, metal)
    return _finish("wardrobe", parts)


def _books(rng: np.random.Generator, x0: float, x1: float, z0: float, gap: float,
           y_back: float, max_depth: float, max_books: int = 14) -> list[_Part]:
    """Up to ``max_books`` upright book boxes (0.018-0.05 m thick, 60-90 % of the ``gap``
    above the board at ``z0``, m), standing against ``y_back`` in runs with a few gaps;
    a fifth of the shelves stay empty. Drawn in one batch: a single multi-coloured part."""
    if _chance(rng, 0.2):
        return []
    n = max_books
    widths = rng.uniform(0.018, 0.05, n)
    skips = np.where(rng.random(n) < 0.12, rng.uniform(0.04, 0.2, n), 0.0)
    left = x0 + _u(rng, 0.0, 0.15) * (x1 - x0) + np.cumsum(
        skips + np.concatenate([[0.0], widths[:-1] + rng.uniform(0.0, 0.003, n - 1)]))
    heights, depths = gap * rng.uniform(0.6, 0.9, n), rng.uniform(0.14, max_depth, n)
    rgb = np.asarray(_BOOKS, dtype=float)[rng.integers(len(_BOOKS), size=n)]
    colors = _jitter_many(rng, rgb, 0.1)
    keep = left + widths <= x1 - 0.004
    if not keep.any():
        return []
    lo = np.column_stack([left, y_back - depths, np.full(n, z0)])[keep]
    hi = np.column_stack([left + widths, np.full(n, y_back), z0 + heights])[keep]
    tris = _BOX_TRIS[None] * (hi - lo)[:, None, None, :] + ((lo + hi) / 2)[:, None, None, :]
    return [_Part(tris.reshape(-1, 3, 3), np.repeat(colors[keep], 12, axis=0))]


def _build_shelving(rng: np.random.Generator, category: str,
                    palette: str | None) -> FurnitureModel:
    """Bookcase / shelf: sides, top, plinth, back panel, 0.3-0.4 m compartments with books."""
    w, d, h = _draw_size(rng, category)
    c = _main_color(rng, category, palette)
    pt, plinth, bk = _u(rng, 0.016, 0.025), _u(rng, 0.04, 0.09), 0.008
    xi = w / 2 - pt
    parts = [_aabb((-w / 2, -d / 2, 0.0), (-xi, d / 2, h), c),
             _aabb((xi, -d / 2, 0.0), (w / 2, d / 2, h), c),
             _aabb((-xi, -d / 2, h - pt), (xi, d / 2, h), c),
             _aabb((-xi, -d / 2, 0.0), (xi, d / 2, plinth), _shade(c, 0.9)),
             _aabb((-xi, d / 2 - bk, plinth), (xi, d / 2, h - pt), _shade(c, 0.85))]
    inner = h - pt - plinth
    n = max(2, int(round(inner / _u(rng, 0.3, 0.4))))
    bounds = plinth + inner * np.arange(1, n) / n
    parts += [_aabb((-xi, -d / 2, z - pt / 2), (xi, d / 2 - bk, z + pt / 2), c) for z in bounds]
    floors = [plinth] + [z + pt / 2 for z in bounds]
    ceilings = [z - pt / 2 for z in bounds] + [h - pt]
    for z0, z1 in zip(floors, ceilings):
        parts += _books(rng, -xi, xi, z0, z1 - z0, d / 2 - bk, min(0.26, d - bk - 0.02))
    return _finish(category, parts)


def _build_bookcase(rng: np.random.Generator, palette: str | None = None) -> FurnitureModel:
    """Tall bookcase (1.6-2.2 m), open shelves with books; blocks the view."""
    return _build_shelving(rng, "bookcase", palette)


def _build_shelf(rng: np.random.Generator, palette: str | None = None) -> FurnitureModel:
    """Low open shelf unit (0.7-1.2 m) with books."""
    return _build_shelving(rng, "shelf", palette)


def _build_kitchen_counter(rng: np.random.Generator,
                           palette: str | None = None) -> FurnitureModel:
    """Kitchen base units (0.9 m high, 0.6 m deep), solid to the floor: a worktop
    overhanging 0.02-0.03 m at the front, drawer and door seams, handles, maybe a hob."""
    w, d, _ = _draw_size(rng, "kitchen_counter")
    c = _main_color(rng, "kitchen_counter", palette)
    top_c = _jitter(rng, PALETTES[_pick(rng, ("stone_light", "stone_dark", "wood_medium",
                                              "wood_light"))])
    h_top, wt, ov = _u(rng, 0.875, 0.915), _u(rng, 0.03, 0.04), _u(rng, 0.02, 0.03)
    hc, dz, plinth = h_top - wt, _u(rng, 0.14, 0.18), _u(rng, 0.08, 0.12)
    yf, seam, metal = -d / 2 + ov, _shade(c, 0.6), _metal(rng)
    n = max(2, int(round(w / 0.6)))
    xs = np.linspace(-w / 2, w / 2, n + 1)
    parts = [_aabb((-w / 2, -d / 2, hc), (w / 2, d / 2, h_top), top_c),
             _aabb((-w / 2, yf, 0.0), (w / 2, d / 2, hc), c),
             _aabb((-w / 2, yf - _PROUD, 0.0), (w / 2, yf, plinth), _shade(c, 0.55)),
             _hseam(hc - dz, -w / 2, w / 2, yf, seam)]
    parts += [_vseam(x, plinth, hc, yf, seam) for x in xs[1:-1]]
    bar, proud = min(0.3, 0.5 * (xs[1] - xs[0])), 0.8 * ov
    for xa, xb in zip(xs[:-1], xs[1:]):
        parts.append(_handle((xa + xb) / 2, hc - dz / 2, bar, False, yf, proud, metal))
        parts.append(_handle((xa + xb) / 2, hc - dz - 0.06, bar, False, yf, proud, metal))
    if _chance(rng, 0.4):
        i = int(rng.integers(n))
        xc, hw = (xs[i] + xs[i + 1]) / 2, min(0.29, (xs[1] - xs[0]) / 2 - 0.02)
        parts.append(_aabb((xc - hw, -0.25, h_top), (xc + hw, 0.25, h_top + 0.006),
                           _jitter(rng, _SCREEN, 0.05)))
    return _finish("kitchen_counter", parts)


def _build_fridge(rng: np.random.Generator, palette: str | None = None) -> FurnitureModel:
    """Fridge-freezer (1.7-2.0 m): body, door split (freezer at the top or bottom), long
    vertical handles on one side; blocks the view."""
    w, d, h = _draw_size(rng, "fridge")
    c = _main_color(rng, "fridge", palette)
    hp = _u(rng, 0.03, 0.05)
    yf, seam = -d / 2 + hp, _shade(c, 0.55)
    handle_c = _metal(rng) if _chance(rng, 0.6) else _shade(c, 0.85)
    split = _u(rng, 0.6, 0.8) if _chance(rng, 0.5) else h - _u(rng, 0.45, 0.55)
    side = 1.0 if _chance(rng, 0.5) else -1.0
    x = side * (w / 2 - 0.05)
    lo, up = min(0.5, 0.5 * split), min(0.5, 0.5 * (h - split))
    parts = [_aabb((-w / 2, yf, 0.0), (w / 2, d / 2, h), c),
             _hseam(split, -w / 2, w / 2, yf, seam),
             _aabb((-w / 2 + 0.03, yf - _PROUD, 0.0), (w / 2 - 0.03, yf, 0.06), seam),
             _handle(x, split - 0.06 - lo / 2, lo, True, yf, hp, handle_c),
             _handle(x, split + 0.06 + up / 2, up, True, yf, hp, handle_c)]
    return _finish("fridge", parts)


def _build_toilet(rng: np.random.Generator, palette: str | None = None) -> FurnitureModel:
    """Toilet: pedestal, elliptic bowl and seat at 0.38-0.43 m, cistern at the back (+Y)."""
    w, d, h = _draw_size(rng, "toilet")
    c = _main_color(rng, "toilet", palette)
    seat_c = c if _chance(rng, 0.8) else _jitter(rng, PALETTES["wood_light"])
    td, bz = _u(rng, 0.15, 0.2), _u(rng, 0.35, 0.39)
    back = d / 2 - td + 0.05
    ry, yc, rx = (back + d / 2) / 2, (back - d / 2) / 2, w / 2 * _u(rng, 0.85, 0.95)
    pz = _u(rng, 0.18, 0.24)
    parts = [_frustum((0.0, yc + 0.05), 0.0, pz, (0.55 * rx, 0.6 * ry), (0.6 * rx, 0.7 * ry), c),
             _frustum((0.0, yc), pz, bz, (0.75 * rx, 0.8 * ry), (rx, ry), c),
             _frustum((0.0, yc), bz, bz + 0.03, (rx, ry), (rx, ry), seat_c),
             _aabb((-0.1, d / 2 - td, 0.0), (0.1, d / 2, bz), c),
             _aabb((-w / 2, d / 2 - td, bz + 0.01), (w / 2, d / 2, h), c)]
    return _finish("toilet", parts)


def _build_bathtub(rng: np.random.Generator, palette: str | None = None) -> FurnitureModel:
    """Bathtub (1.5-1.8 x 0.7-0.8 m, ~0.55 m high): hollow top, 0.06-0.1 m rim, a drain."""
    w, d, h = _draw_size(rng, "bathtub")
    c = _main_color(rng, "bathtub", palette)
    wall, bottom = _u(rng, 0.06, 0.1), _u(rng, 0.1, 0.15)
    parts = _hollow(-w / 2, w / 2, -d / 2, d / 2, 0.0, h, wall, bottom, c)
    side = 1.0 if _chance(rng, 0.5) else -1.0
    parts.append(_cylinder((side * (w / 2 - wall - 0.12), 0.0), bottom, bottom + 0.004, 0.03,
                           _metal(rng)))
    return _finish("bathtub", parts)


def _build_sink(rng: np.random.Generator, palette: str | None = None) -> FurnitureModel:
    """Bathroom sink: vanity cabinet with 1-2 doors, countertop, vessel basin, tap."""
    w, d, _ = _draw_size(rng, "sink")
    c = _main_color(rng, "sink", palette)
    ceramic = _jitter(rng, PALETTES["ceramic_white"], 0.03)
    top_c = _jitter(rng, PALETTES[_pick(rng, ("stone_light", "stone_dark", "ceramic_white"))])
    cab_h, ct = _u(rng, 0.66, 0.76), _u(rng, 0.02, 0.035)
    zt, yf, metal = cab_h + ct, -d / 2 + 0.025, _metal(rng)
    bw, bd = _u(rng, 0.35, min(0.5, w - 0.1)), _u(rng, 0.3, min(0.4, d - 0.1))
    bh = _u(rng, 0.12, 0.16)
    by0 = -d / 2 + 0.04
    parts = [_aabb((-w / 2 + 0.01, yf, 0.0), (w / 2 - 0.01, d / 2, cab_h), c),
             _aabb((-w / 2, -d / 2, cab_h), (w / 2, d / 2, zt), top_c)]
    parts += _doors(-w / 2 + 0.01, w / 2 - 0.01, 0.05, cab_h - 0.02, 1 if w < 0.7 else 2, yf,
                    0.015, cab_h - 0.16, _shade(c, 0.6), metal)
    parts += _hollow(-bw / 2, bw / 2, by0, by0 + bd, zt, zt + bh, 0.015, 0.02, ceramic)
    ty, tz = by0 + bd + 0.03, zt + bh + _u(rng, 0.04, 0.1)
    parts += [_cylinder((0.0, ty), zt, tz, 0.014, metal),
              _aabb((-0.01, ty - _u(rng, 0.08, 0.12), tz - 0.02), (0.01, ty, tz), metal)]
    return _finish("sink", parts)


def _spiky_leaves(rng: np.random.Generator, pr: float, ph: float, h: float,
                  green: np.ndarray) -> list[_Part]:
    """5-9 thin cones rising from the soil at ``ph`` (m), the tallest upright to ``h``, the
    others leaning outward so that their tips stay within 0.25 m of the base."""
    parts = []
    for i in range(int(rng.integers(5, 10))):
        length = (h - ph + 0.02) if i == 0 else _u(rng, 0.5, 1.0) * (h - ph)
        a, r = _u(rng, 0.0, 2 * np.pi), _u(rng, 0.0, 0.6 * pr)
        base = (r * np.cos(a), r * np.sin(a), ph - 0.02)
        lean = float(np.arcsin(min(1.0, 0.25 / length)))
        tilt = 0.0 if i == 0 else min(_u(rng, 0.1, 0.35), lean)
        leaf = _frustum(base[:2], base[2], base[2] + length, (0.04, 0.025), (0.0, 0.0),
                        _shade(green, _u(rng, 0.9, 1.1)))
        parts.append(_tilted(leaf, base, tilt, _u(rng, 0.0, 2 * np.pi)))
    return parts


def _foliage_blobs(rng: np.random.Generator, bush: bool, ph: float, h: float,
                   green: np.ndarray) -> list[_Part]:
    """Icosphere blobs: a bush sitting on the pot (top of the pot at ``ph``, m) or a tree
    crown; the first blob touches ``h``."""
    n = int(rng.integers(3, 7)) if bush else int(rng.integers(2, 5))
    rmax, off = (0.2, 0.15) if bush else (0.28, 0.12)
    parts = []
    for i in range(n):
        rxy = _u(rng, 0.12, rmax)
        rz = min(rxy * _u(rng, 0.8, 1.2), (h - ph) / 1.6)
        if i == 0:
            zc = h - rz
        elif bush:
            zc = _u(rng, ph + 0.6 * rz, h - rz)
        else:
            zc = h - rz - _u(rng, 0.0, 0.25) * h
        a, r = _u(rng, 0.0, 2 * np.pi), 0.0 if i == 0 else _u(rng, 0.0, off)
        radii = (rxy, rxy * _u(rng, 0.85, 1.0), rz)
        parts.append(_ellipsoid((r * np.cos(a), r * np.sin(a), zc), radii,
                                _shade(green, _u(rng, 0.88, 1.1))))
    return parts


def _build_plant(rng: np.random.Generator, palette: str | None = None) -> FurnitureModel:
    """Potted plant (0.5-1.8 m): a pot with soil and foliage of icospheres (bush 0.5-1 m,
    small tree 1-1.8 m) or tilted cones (spiky leaves, 0.5-1.3 m)."""
    pot_c = _main_color(rng, "plant", palette)
    green = _jitter(rng, _pick(rng, _FOLIAGE), 0.08)
    kind = _pick(rng, ("bush", "tree", "spiky"))
    h = _u(rng, *{"bush": (0.5, 1.0), "tree": (1.0, 1.8), "spiky": (0.5, 1.3)}[kind])
    pr, ph = _u(rng, 0.1, 0.2), min(0.4, _u(rng, 0.22, 0.35) * h)
    parts = [_frustum((0.0, 0.0), 0.0, ph, (0.78 * pr, 0.78 * pr), (pr, pr), pot_c),
             _cylinder((0.0, 0.0), ph - 0.01, ph + 0.004, 0.9 * pr, _jitter(rng, _SOIL))]
    if kind == "spiky":
        parts += _spiky_leaves(rng, pr, ph, h, green)
    else:
        if kind == "tree":
            parts.append(_cylinder((0.0, 0.0), ph, 0.75 * h, _u(rng, 0.012, 0.025),
                                   _jitter(rng, PALETTES["wood_dark"])))
        parts += _foliage_blobs(rng, kind == "bush", ph, h, green)
    return _finish("plant", parts)


def _build_tv_stand(rng: np.random.Generator, palette: str | None = None) -> FurnitureModel:
    """TV stand: low cabinet (0.4-0.55 m) with doors, and a flat TV on a foot whose top is
    at 1.1-1.3 m; the screen faces -Y."""
    tv_top, cab_h, foot = _u(rng, 1.1, 1.3), _u(rng, 0.4, 0.55), _u(rng, 0.05, 0.12)
    panel_h = tv_top - cab_h - foot
    panel_w = (panel_h - 0.03) / 0.5625
    w = _u(rng, max(1.0, panel_w + 0.1), 2.0)
    d = _u(rng, *SIZE_RANGES["tv_stand"].depth)
    c = _main_color(rng, "tv_stand", palette)
    hp = 0.015
    yf = -d / 2 + hp
    parts, z0 = [], 0.0
    if _chance(rng, 0.3):
        z0, leg = _u(rng, 0.08, 0.15), _u(rng, 0.03, 0.045)
        parts += _legs(_corners(w / 2, yf, d / 2, 0.02, leg), 0.0, z0, leg, True, _shade(c, 0.9))
    parts.append(_aabb((-w / 2, yf, z0), (w / 2, d / 2, cab_h), c))
    n = max(2, int(round(w / 0.5)))
    parts += _doors(-w / 2, w / 2, z0 + 0.02, cab_h - 0.02, n, yf, hp, (z0 + cab_h) / 2,
                    _shade(c, 0.6), _metal(rng))
    body, pt = _jitter(rng, (38, 38, 41), 0.05), _u(rng, 0.03, 0.06)
    bez, z1 = _u(rng, 0.01, 0.02), cab_h + foot
    parts += [_box((0.34, 0.2, 0.012), (0.0, 0.0, cab_h + 0.006), body),
              _aabb((-0.04, pt / 2, cab_h + 0.012), (0.04, pt / 2 + 0.03, z1 + 0.15), body),
              _aabb((-panel_w / 2, -pt / 2, z1), (panel_w / 2, pt / 2, tv_top), body),
              _aabb((-panel_w / 2 + bez, -pt / 2 - 0.002, z1 + 1.5 * bez),
                    (panel_w / 2 - bez, -pt / 2, tv_top - bez), _jitter(rng, _SCREEN, 0.03))]
    return _finish("tv_stand", parts)


def _build_lamp(rng: np.random.Generator, palette: str | None = None) -> FurnitureModel:
    """Floor lamp (1.4-1.8 m): base disc, thin pole, fabric shade."""
    c = _main_color(rng, "lamp", palette)
    shade_c = _jitter(rng, PALETTES[_pick(rng, ("fabric_beige", "painted_white", "stone_light"))])
    h, br, bh = _u(rng, 1.4, 1.8), _u(rng, 0.15, 0.2), _u(rng, 0.02, 0.03)
    sh, r0 = _u(rng, 0.2, 0.3), _u(rng, 0.15, 0.25)
    parts = [_cylinder((0.0, 0.0), 0.0, bh, br, c),
             _cylinder((0.0, 0.0), bh, h - 0.4 * sh, _u(rng, 0.01, 0.015), c),
             _frustum((0.0, 0.0), h - sh, h, (r0, r0), (r0 * _u(rng, 0.6, 0.85),) * 2, shade_c)]
    return _finish("lamp", parts)


def _build_rug(rng: np.random.Generator, palette: str | None = None) -> FurnitureModel:
    """Rug: a 6-15 mm thick rectangle with a contrasting field inset from the border."""
    w = _u(rng, *SIZE_RANGES["rug"].width)
    d = _u(rng, 0.8, min(2.0, 0.8 * w))
    c = _main_color(rng, "rug", palette)
    t, b = _u(rng, 0.006, 0.015), _u(rng, 0.05, 0.15)
    field = _shade(c, _u(rng, 0.75, 0.9)) if _chance(rng, 0.5) else _jitter(
        rng, PALETTES[_pick(rng, _FABRICS)])
    parts = [_aabb((-w / 2, -d / 2, 0.0), (w / 2, d / 2, t), c),
             _aabb((-w / 2 + b, -d / 2 + b, t), (w / 2 - b, d / 2 - b, t + 0.0015), field)]
    return _finish("rug", parts)


# --- public API ----------------------------------------------------------------------------
class FurnitureBuilder(Protocol):
    """``builder(rng)`` or ``builder(rng, palette="wood_dark")`` -> a new model."""

    def __call__(self, rng: np.random.Generator,
                 palette: str | None = None) -> FurnitureModel: ...


FURNITURE_BUILDERS: dict[str, FurnitureBuilder] = {
    "table": _build_table, "desk": _build_desk, "chair": _build_chair, "bed": _build_bed,
    "nightstand": _build_nightstand, "sofa": _build_sofa, "armchair": _build_armchair,
    "coffee_table": _build_coffee_table, "wardrobe": _build_wardrobe,
    "bookcase": _build_bookcase, "kitchen_counter": _build_kitchen_counter,
    "fridge": _build_fridge, "toilet": _build_toilet, "bathtub": _build_bathtub,
    "sink": _build_sink, "plant": _build_plant, "tv_stand": _build_tv_stand,
    "dresser": _build_dresser, "shelf": _build_shelf, "lamp": _build_lamp, "rug": _build_rug,
}
"""Category name -> builder. Each builder takes the generator (and optionally a palette)."""


def make_furniture(category: str, rng: np.random.Generator, *,
                   palette: str | None = None) -> FurnitureModel:
    """Build one random piece of furniture of ``category`` in the model frame.

    Args:
        category: one of :data:`FURNITURE_BUILDERS` (e.g. ``"table"``, ``"wardrobe"``).
        rng: the generator every size, variant and colour is drawn from.
        palette: name of the main material in :data:`PALETTES` (e.g. ``"wood_light"``);
            ``None`` picks one that suits the category. Secondary materials (legs, handles,
            linen, books, foliage) are chosen by the builder.

    Returns:
        A :class:`FurnitureModel`; sizes in metres within ``SIZE_RANGES[category]``.

    Raises:
        ValueError: unknown category or palette (the message lists the valid names).
        TypeError: ``rng`` is not a ``numpy.random.Generator``.
    """
    if category not in FURNITURE_BUILDERS:
        raise ValueError(f"unknown furniture category {category!r}; choose one of "
                         f"{sorted(FURNITURE_BUILDERS)}")
    if not isinstance(rng, np.random.Generator):
        raise TypeError(f"rng must be a numpy.random.Generator (np.random.default_rng(seed)), "
                        f"got {type(rng).__name__}")
    if palette is not None:
        _palette_rgb(palette)
    return FURNITURE_BUILDERS[category](rng, palette=palette)
