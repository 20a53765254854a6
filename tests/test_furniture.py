"""Tests of the procedural furniture library (pointnav_env.scenes.furniture)."""

from __future__ import annotations

import random

import numpy as np
import pytest
import trimesh

from pointnav_env.scenes import furniture as F
from pointnav_env.scenes.furniture import (
    FURNITURE_BUILDERS,
    PALETTES,
    SIZE_RANGES,
    make_furniture,
)
from pointnav_env.scenes.furniture_model import FurnitureModel
from pointnav_env.scenes.scene import FURNITURE_CATEGORIES

REQUIRED = ("table", "desk", "chair", "bed", "nightstand", "sofa", "armchair", "coffee_table",
            "wardrobe", "bookcase", "kitchen_counter", "fridge", "toilet", "bathtub", "sink",
            "plant", "tv_stand", "dresser")
CATEGORIES = sorted(FURNITURE_BUILDERS)
SEEDS = range(8)
MM = 1e-3


def _build(category: str, seed: int, **kwargs) -> FurnitureModel:
    return make_furniture(category, np.random.default_rng(seed), **kwargs)


def _vertical_hits(mesh: trimesh.Trimesh, x: float, y: float) -> tuple[np.ndarray, np.ndarray]:
    """Heights (sorted) where the vertical line through (x, y) crosses the mesh, and whether
    each crossing enters a part going upward (its face points down)."""
    tri = mesh.triangles
    a, b, c = tri[:, 0], tri[:, 1], tri[:, 2]
    e1, e2 = b[:, :2] - a[:, :2], c[:, :2] - a[:, :2]
    p = np.array([x, y]) - a[:, :2]
    den = e1[:, 0] * e2[:, 1] - e2[:, 0] * e1[:, 1]
    ok = np.abs(den) > 1e-12
    den = np.where(ok, den, 1.0)
    u = (p[:, 0] * e2[:, 1] - e2[:, 0] * p[:, 1]) / den
    v = (e1[:, 0] * p[:, 1] - p[:, 0] * e1[:, 1]) / den
    hit = ok & (u >= 0) & (v >= 0) & (u + v <= 1)
    z = (a[:, 2] + u * (b[:, 2] - a[:, 2]) + v * (c[:, 2] - a[:, 2]))[hit]
    entering = mesh.face_normals[hit, 2] < 0
    order = np.argsort(z)
    return z[order], entering[order]


def _covered(mesh: trimesh.Trimesh, x: float, y: float, zs: np.ndarray) -> np.ndarray:
    """Whether the points (x, y, z) for each z lie inside some (closed, convex) part."""
    z, entering = _vertical_hits(mesh, x, y)
    step = np.where(entering, 1, -1)
    return np.array([step[z < q].sum() > 0 for q in zs])


# --- registry and API ------------------------------------------------------------------------
def test_required_categories_are_registered():
    assert set(REQUIRED) <= set(FURNITURE_BUILDERS)
    assert set(FURNITURE_BUILDERS) <= set(FURNITURE_CATEGORIES)
    assert set(SIZE_RANGES) == set(FURNITURE_BUILDERS)


def test_unknown_category_lists_the_valid_names():
    with pytest.raises(ValueError) as err:
        make_furniture("spaceship", np.random.default_rng(0))
    for name in CATEGORIES:
        assert name in str(err.value)


def test_unknown_palette_lists_the_valid_names():
    with pytest.raises(ValueError) as err:
        make_furniture("table", np.random.default_rng(0), palette="neon_pink")
    assert "wood_light" in str(err.value) and "ceramic_white" in str(err.value)


def test_rng_must_be_a_generator():
    with pytest.raises(TypeError):
        make_furniture("table", 0)  # type: ignore[arg-type]


def test_builders_take_just_a_generator():
    model = FURNITURE_BUILDERS["chair"](np.random.default_rng(3))
    assert isinstance(model, FurnitureModel) and model.category == "chair"


# --- frame, sizes, mesh format ---------------------------------------------------------------
@pytest.mark.parametrize("category", CATEGORIES)
@pytest.mark.parametrize("seed", SEEDS)
def test_model_frame(category: str, seed: int):
    model = _build(category, seed)
    assert isinstance(model, FurnitureModel)
    assert model.category == category and model.source == "procedural"
    lo, hi = model.mesh.bounds
    assert abs(lo[0] + hi[0]) / 2 < MM and abs(lo[1] + hi[1]) / 2 < MM
    assert abs(lo[2]) < MM


@pytest.mark.parametrize("category", CATEGORIES)
def test_sizes_within_ranges(category: str):
    r = SIZE_RANGES[category]
    for seed in range(24):
        m = _build(category, seed)
        for value, (lo, hi), name in zip((m.width, m.depth, m.height), r, r._fields, strict=False):
            assert lo - 1e-6 <= value <= hi + 1e-6, (category, seed, name, value, (lo, hi))


@pytest.mark.parametrize("category", CATEGORIES)
def test_mesh_is_unmerged_flat_and_coloured(category: str):
    for seed in range(3):
        mesh = _build(category, seed).mesh
        n_faces = len(mesh.faces)
        assert 0 < n_faces < 3000
        vc = mesh.visual.vertex_colors
        assert vc.dtype == np.uint8 and vc.shape == (len(mesh.vertices), 4)
        assert len(mesh.vertices) == 3 * n_faces
        assert np.array_equal(mesh.faces.ravel(), np.arange(3 * n_faces))
        assert (mesh.area_faces > 1e-9).all()
        assert np.allclose(mesh.vertex_normals, np.repeat(mesh.face_normals, 3, axis=0),
                           atol=1e-6)
        assert (vc[:, 3] == 255).all()
        rgb = vc[:, :3].astype(float)
        saturation = (rgb.max(1) - rgb.min(1)) / np.maximum(rgb.max(1), 1.0)
        assert saturation.max() <= 0.75  # muted, realistic colours
        assert trimesh.triangles.mass_properties(mesh.triangles).volume > 0


@pytest.mark.parametrize("category", CATEGORIES)
def test_same_seed_same_mesh_and_no_global_rng(category: str):
    np_state, py_state = np.random.get_state(), random.getstate()
    a, b = _build(category, 7), _build(category, 7)
    assert np.array_equal(a.mesh.vertices, b.mesh.vertices)
    assert np.array_equal(a.mesh.visual.vertex_colors, b.mesh.visual.vertex_colors)
    after = np.random.get_state()
    assert after[0] == np_state[0] and np.array_equal(after[1], np_state[1])
    assert random.getstate() == py_state


@pytest.mark.parametrize("category", CATEGORIES)
def test_different_seeds_different_sizes(category: str):
    extents = [tuple(_build(category, s).mesh.extents.round(6)) for s in range(4)]
    assert len(set(extents)) == 4


# --- semantics ----------------------------------------------------------------------------
def test_blocks_view_and_placement():
    wall = {"bed", "sofa", "wardrobe", "bookcase", "kitchen_counter", "fridge", "toilet",
            "tv_stand", "dresser", "desk", "nightstand", "sink"}
    corner = {"bathtub", "plant"}
    center = {"table", "coffee_table", "chair", "armchair"}
    for category in CATEGORIES:
        m = _build(category, 0)
        assert m.blocks_view == (category in {"wardrobe", "bookcase", "fridge"}), category
        if category in wall:
            assert m.placement == "wall", category
        elif category in corner:
            assert m.placement == "corner", category
        elif category in center:
            assert m.placement == "center", category


@pytest.mark.parametrize("category", ["wardrobe", "bookcase", "fridge"])
def test_view_blockers_are_tall(category: str):
    assert all(_build(category, s).height >= 1.6 for s in SEEDS)


# (category, top of the band that must be free under the top's centre)
LEGGED = [("table", 0.6), ("desk", 0.6), ("coffee_table", 0.3), ("chair", 0.37)]


@pytest.mark.parametrize(("category", "band_top"), LEGGED)
@pytest.mark.parametrize("seed", SEEDS)
def test_legs_leave_the_floor_free(category: str, band_top: float, seed: int):
    mesh = _build(category, seed).mesh
    w, d, h = mesh.extents
    band = np.linspace(0.2, band_top, 9)
    # At (just off) the footprint centre nothing lies in the band; above it only the top.
    x0, y0 = 0.00317, -0.00211
    z, _ = _vertical_hits(mesh, x0, y0)
    assert not ((z >= 0.2) & (z <= band_top)).any()
    assert not _covered(mesh, x0, y0, band).any()
    if category == "table":
        above = z[z > 0.3]
        assert len(above) == 2 and (above >= h - 0.05).all()  # underside and top face
    # Near each corner a leg (or a desk pedestal) fills the whole band.
    for sx in (-1.0, 1.0):
        for sy in (-1.0, 1.0):
            found = False
            for ox in np.arange(0.00313, 0.2, 0.01):
                for oy in np.arange(0.00271, 0.2, 0.01):
                    x, y = sx * (w / 2 - ox), sy * (d / 2 - oy)
                    if _covered(mesh, x, y, band).all():
                        found = True
                        break
                if found:
                    break
            assert found, (category, seed, sx, sy)


@pytest.mark.parametrize("seed", SEEDS)
def test_bathtub_is_hollow(seed: int):
    mesh = _build("bathtub", seed).mesh
    z, _ = _vertical_hits(mesh, 0.00317, -0.00211)
    assert z.max() < 0.2  # only the tub's floor under the centre
    w, d, h = mesh.extents
    assert _covered(mesh, 0.0031, -d / 2 + 0.03, np.array([0.3, h - 0.01])).all()  # rim


def test_beds_come_single_and_double():
    widths = [_build("bed", s).width for s in range(24)]
    assert min(widths) < 1.15 and max(widths) > 1.4


@pytest.mark.parametrize("category", ["chair", "sofa", "armchair", "bed", "toilet"])
def test_backs_are_at_plus_y(category: str):
    for seed in range(4):
        mesh = _build(category, seed).mesh
        v = mesh.vertices
        high = v[v[:, 2] > 0.95 * mesh.extents[2]]
        assert high[:, 1].mean() > 0.0  # backrest / headboard / cistern behind the seat


@pytest.mark.parametrize("seed", SEEDS)
def test_tv_top_height(seed: int):
    assert 1.1 - 1e-6 <= _build("tv_stand", seed).height <= 1.3 + 1e-6


@pytest.mark.parametrize("category", ["table", "wardrobe"])
def test_palette_argument_sets_the_main_material(category: str):
    for name in ("wood_dark", "painted_white"):
        mesh = _build(category, 5, palette=name).mesh
        v, vc = mesh.vertices, mesh.visual.vertex_colors[:, :3].astype(float)
        top = vc[v[:, 2] > mesh.extents[2] - 1e-6]  # the top surface / carcass lid
        assert np.allclose(top.mean(0), PALETTES[name], rtol=0.12, atol=3)


# --- primitives ------------------------------------------------------------------------------
@pytest.mark.parametrize("part", [
    F._box((0.3, 0.2, 0.1), (1.0, -2.0, 0.5), np.zeros(4, np.uint8)),
    F._aabb((0.0, 0.0, 0.0), (1.0, 0.04, 0.7), np.zeros(4, np.uint8)),
    F._cylinder((0.2, 0.1), 0.0, 0.7, 0.025, np.zeros(4, np.uint8)),
    F._frustum((0.0, 0.0), 0.1, 0.4, (0.15, 0.1), (0.2, 0.12), np.zeros(4, np.uint8)),
    F._frustum((0.0, 0.0), 0.0, 0.5, (0.04, 0.025), (0.0, 0.0), np.zeros(4, np.uint8)),
    F._ellipsoid((0.1, 0.2, 0.9), (0.2, 0.15, 0.25), np.zeros(4, np.uint8)),
    F._tilted(F._frustum((0.0, 0.0), 0.0, 0.5, (0.04, 0.025), (0.0, 0.0),
                         np.zeros(4, np.uint8)), (0.0, 0.0, 0.0), 0.3, 1.0),
], ids=["box", "aabb", "cylinder", "frustum", "cone", "ellipsoid", "tilted_cone"])
def test_primitives_face_outward(part):
    tris = part.tris
    mesh = trimesh.Trimesh(tris.reshape(-1, 3), np.arange(tris.size // 3).reshape(-1, 3),
                           process=False)
    inside = tris.reshape(-1, 3).mean(0)  # convex primitives contain their vertex mean
    outward = np.einsum("ij,ij->i", mesh.face_normals, tris.mean(1) - inside)
    assert (outward > 0).all()
    assert trimesh.triangles.mass_properties(tris).volume > 0
