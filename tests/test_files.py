"""Scene files: the real habitat-sim test scene, up axes, and bad input."""

from __future__ import annotations

import warnings

import numpy as np
import pytest
import trimesh

from pointnav_env.navmap import NavMap
from pointnav_env.render import Renderer
from pointnav_env.scenes.files import SceneFileError, guess_up_axis, load_scene_file


def test_simple_room_loads_z_up_with_floor_at_zero(simple_room_path):
    scene = load_scene_file(simple_room_path)  # auto-detects the Z-up storage
    assert scene.metadata.params["up"] == "z"
    explicit = load_scene_file(simple_room_path, up="z")
    np.testing.assert_allclose(scene.bounds, explicit.bounds)
    (x0, y0, z0), (x1, y1, z1) = scene.bounds
    assert 10.0 < x1 - x0 < 11.0 and 10.0 < y1 - y0 < 11.5  # about 10.5 m x 10.8 m
    assert 1.5 < z1 < 2.5  # the tallest object stands on the floor at z = 0
    nav = NavMap.from_mesh(scene.combined_mesh(), floor_z=0.0)
    assert nav.topdown.floor_z == 0.0
    assert 80.0 < nav.navigable_area < 115.0  # the floor minus its objects and the margin
    assert nav.island_list[0].area > 0.95 * nav.navigable_area


def test_simple_room_table_occupies_the_floor_beneath_it(simple_room_path):
    scene = load_scene_file(simple_room_path)
    nav = NavMap.from_mesh(scene.combined_mesh(), floor_z=0.0, resolution=0.025)
    layout = nav.topdown.layout_classes()
    # the table top spans x, y in [-0.45, 0.95] with legs at the corners of [-0.08, 0.58]
    r, c = nav.grid.world_to_cell(np.array([0.25, 0.25]))
    assert layout[r, c] == 1  # between the legs, under the top: the body band is blocked
    r, c = nav.grid.world_to_cell(np.array([0.5, 0.5]))
    assert layout[r, c] == 1  # a leg
    r, c = nav.grid.world_to_cell(np.array([0.25, 1.2]))
    assert layout[r, c] == 2  # beside the top, 0.25 m beyond its edge: free floor


def test_simple_room_renders(simple_room_path):
    scene = load_scene_file(simple_room_path)
    rgb, depth = Renderer(64, 64, scene=scene).render(-3.0, -3.0, 0.8)
    assert rgb.std() > 3 and (depth > 0).any()


def test_yup_file_is_rotated_into_z_up(tmp_path):
    room = trimesh.creation.box(extents=[6.0, 0.1, 5.0])  # floor slab in a Y-up file
    table = trimesh.creation.box(extents=[1.0, 0.8, 1.0])
    table.apply_translation([1.0, 0.45, 0.5])
    path = tmp_path / "yup.glb"
    trimesh.Scene([room, table]).export(path)
    scene = load_scene_file(path)
    assert scene.metadata.params["up"] == "y"
    assert scene.bounds[1, 2] == pytest.approx(0.8, abs=0.01)  # table top above the floor
    assert load_scene_file(path, up="y").bounds.tolist() == scene.bounds.tolist()


def test_guess_up_axis_on_rotated_room():
    slab = trimesh.creation.box(extents=[8.0, 6.0, 0.1])
    box = trimesh.creation.box(extents=[1.0, 1.0, 1.0])
    box.apply_translation([0, 0, 0.55])
    mesh = trimesh.util.concatenate([slab, box])
    assert guess_up_axis(mesh) == "z"
    flipped = mesh.copy()
    flipped.apply_transform(trimesh.transformations.rotation_matrix(np.pi, [1, 0, 0]))
    assert guess_up_axis(flipped) == "-z"


def test_missing_file(tmp_path):
    with pytest.raises(SceneFileError, match="does not exist"):
        load_scene_file(tmp_path / "nope.glb")


def test_unsupported_suffix(tmp_path):
    p = tmp_path / "scene.fbx"
    p.write_text("x")
    with pytest.raises(SceneFileError, match="supported: .glb"):
        load_scene_file(p)


def test_corrupt_file(tmp_path):
    p = tmp_path / "broken.glb"
    p.write_bytes(b"glTF\x02\x00\x00\x00garbage")
    with pytest.raises(SceneFileError, match="could not read|no triangles"):
        load_scene_file(p)


def test_file_without_floor(tmp_path):
    p = tmp_path / "wall.ply"
    wall = trimesh.Trimesh([[0, 0, 0], [3, 0, 0], [3, 0, 2.5], [0, 0, 2.5]], [[0, 1, 2], [0, 2, 3]])
    wall.export(p)
    with pytest.raises(SceneFileError, match="no upward-facing"):
        load_scene_file(p, up="z")


def _room_mesh(width: float = 4.0, depth: float = 3.0) -> trimesh.Trimesh:
    slab = trimesh.creation.box([width, depth, 0.1])
    slab.apply_translation([0, 0, -0.05])
    wall = trimesh.creation.box([width, 0.1, 2.5])
    wall.apply_translation([0, depth / 2, 1.25])
    return trimesh.util.concatenate([slab, wall])


@pytest.mark.parametrize("suffix", [".ply", ".glb"])
def test_triangles_with_a_nan_vertex_are_dropped(tmp_path, suffix):
    room = _room_mesh()
    v = np.array(room.vertices)
    v[-1] = np.nan  # one corner of the wall
    p = tmp_path / f"nan{suffix}"
    trimesh.Trimesh(v, room.faces, process=False).export(p)
    touching = int((room.faces == len(v) - 1).any(axis=1).sum())
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        scene = load_scene_file(p, up="z")
    assert sum(len(o.mesh.faces) for o in scene.objects) == len(room.faces) - touching
    assert all(np.isfinite(o.mesh.vertices).all() for o in scene.objects)
    if suffix == ".glb":  # trimesh keeps them in glTF: this loader drops them, and says so
        assert scene.metadata.params["dropped_nonfinite_triangles"] == touching
        assert any(f"dropped {touching} triangles with NaN" in str(w.message) for w in caught)


@pytest.mark.parametrize("suffix", [".ply", ".glb"])
def test_a_file_of_only_nan_vertices_is_refused(tmp_path, suffix):
    p = tmp_path / f"allnan{suffix}"
    trimesh.Trimesh(np.full((3, 3), np.nan), [[0, 1, 2]], process=False).export(p)
    with pytest.raises(SceneFileError, match="holds no triangles"):
        load_scene_file(p, up="z")


def test_a_scene_a_kilometre_wide_is_refused_with_the_units_hint(tmp_path):
    p = tmp_path / "site.ply"
    _room_mesh(width=1000.0).export(p)
    with pytest.raises(SceneFileError, match=r"spans 1000 m x 3 m.*scale=0.01"):
        load_scene_file(p, up="z")
    assert load_scene_file(p, up="z", scale=0.01).metadata.params["scale"] == 0.01


def test_zero_area_triangles_are_dropped_and_do_not_block_the_floor(tmp_path):
    room = _room_mesh(4.0, 3.0)
    # a collinear triangle and one with a repeated vertex, across the middle of the floor
    extra_v = np.array([[-1.5, 0.0, 0.5], [1.5, 0.0, 0.5], [0.0, 0.0, 0.5]])
    n = len(room.vertices)
    faces = np.concatenate([room.faces, [[n, n + 1, n + 2], [n, n, n + 1]]])
    p = tmp_path / "slivers.glb"
    trimesh.Trimesh(np.concatenate([room.vertices, extra_v]), faces, process=False).export(p)
    scene = load_scene_file(p, up="z")
    assert scene.metadata.params["dropped_zero_area_triangles"] == 2
    clean = tmp_path / "clean.glb"
    room.export(clean)
    a = NavMap.from_mesh(scene.combined_mesh()).navigable
    b = NavMap.from_mesh(load_scene_file(clean, up="z").combined_mesh()).navigable
    np.testing.assert_array_equal(a, b)
