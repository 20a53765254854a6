"""Habitat datasets: split files with content/, {split} templates, scene-id resolution,
CONTENT_SCENES, missing scenes; storeys; winding repair; scene files' own colours."""

from __future__ import annotations

import gzip
import json
import math

import numpy as np
import pytest
import trimesh

from pointnav_env.episode_types import EpisodeFileError
from pointnav_env.episodes import load_episodes
from pointnav_env.habitat_dataset import (
    MissingScenesError,
    load_dataset,
    resolve_data_path,
    resolve_scene_id,
    scene_name,
)


def _habitat_episode(eid, scene_id, start=(1.0, 0.0, -1.0), goal=(4.0, 0.0, -1.0), geo=3.0):
    return {"episode_id": eid, "scene_id": scene_id, "start_position": list(start),
            "start_rotation": [0.0, 0.0, 0.0, 1.0], "goals": [{"position": list(goal),
                                                               "radius": None}],
            "info": {"geodesic_distance": geo}}


def _write(path, doc):
    path.parent.mkdir(parents=True, exist_ok=True)
    path.write_bytes(gzip.compress(json.dumps(doc).encode()))


@pytest.fixture()
def habitat_tree(tmp_path):
    """data/scene_datasets/gibson/{A,B}.glb (empty placeholder files) and a val split whose
    episodes are in content/A.json.gz and content/B.json.gz, ids repeating across scenes."""
    scenes = tmp_path / "data" / "scene_datasets"
    for name in ("A", "B"):
        (scenes / "gibson").mkdir(parents=True, exist_ok=True)
        (scenes / "gibson" / f"{name}.glb").write_bytes(b"glb")
    split = tmp_path / "data" / "datasets" / "pointnav" / "gibson" / "v1" / "val"
    _write(split / "val.json.gz", {"episodes": []})
    for name, n in (("A", 2), ("B", 3)):
        _write(split / "content" / f"{name}.json.gz", {"episodes": [
            _habitat_episode(str(k), f"data/scene_datasets/gibson/{name}.glb",
                             geo=3.0 + k * 4) for k in range(n)]})
    return tmp_path, scenes, split


def test_content_files_are_read_as_habitat_does(habitat_tree):
    root, scenes, split = habitat_tree
    template = str(root / "data/datasets/pointnav/gibson/v1/{split}/{split}.json.gz")
    data = load_dataset(template, scenes, split="val")
    assert data.path == split / "val.json.gz"
    assert [f.name for f in data.content_files] == ["A.json.gz", "B.json.gz"]
    assert [e.episode_id for e in data.episodes] == ["A/0", "A/1", "B/0", "B/1", "B/2"]
    assert {e.scene_id for e in data.episodes} == {str(scenes / "gibson" / "A.glb"),
                                                   str(scenes / "gibson" / "B.glb")}
    assert data.scene_frame == "habitat"
    # Habitat's Y-up start (1, 0, -1) is our (1, 1, 0); the identity rotation faces our +Y
    e = data.episodes[0]
    assert e.start_position == (1.0, 1.0, 0.0) and math.isclose(e.start_yaw, math.pi / 2)
    assert [e.difficulty for e in data.episodes] == ["easy", "medium", "easy", "medium", "hard"]


def test_content_scenes_select_and_unknown_names_fail(habitat_tree):
    _, scenes, split = habitat_tree
    data = load_dataset(split / "val.json.gz", scenes, content_scenes=["B"])
    assert [e.episode_id for e in data.episodes] == ["B/0", "B/1", "B/2"]
    with pytest.raises(EpisodeFileError, match=r"\['C'\] are not in .*A, B"):
        load_dataset(split / "val.json.gz", scenes, content_scenes=["C"])


def test_missing_scenes_are_all_listed_before_anything_runs(habitat_tree):
    _, scenes, split = habitat_tree
    (scenes / "gibson" / "A.glb").unlink()
    with pytest.raises(MissingScenesError, match="1 of 2 scene files") as e:
        load_dataset(split / "val.json.gz", scenes)
    assert e.value.missing == [str(scenes / "gibson" / "A.glb")]
    assert str(scenes.resolve()) in str(e.value)
    with pytest.raises(MissingScenesError, match="give the folder with --scenes-dir"):
        load_dataset(split / "val.json.gz", None)


def test_corrupt_and_empty_files_are_named(habitat_tree):
    _, scenes, split = habitat_tree
    with pytest.raises(EpisodeFileError, match="no episodes.*content"):
        load_episodes(split / "val.json.gz")  # the index alone: not a silent empty list
    (split / "content" / "B.json.gz").write_bytes(b"\x1f\x8bnot gzip")
    with pytest.raises(EpisodeFileError, match="B.json.gz: not a valid"):
        load_dataset(split / "val.json.gz", scenes)
    lone = split.parent / "lone" / "lone.json.gz"
    _write(lone, {"episodes": []})
    with pytest.raises(EpisodeFileError, match="needs them in .*content"):
        load_dataset(lone, scenes)
    with pytest.raises(ValueError, match="give the split"):
        resolve_data_path("x/{split}/{split}.json.gz", None)


def test_scene_ids_resolve_as_habitat_resolves_them(tmp_path):
    assert resolve_scene_id("data/scene_datasets/gibson/X.glb", "/s") == "/s/gibson/X.glb"
    assert resolve_scene_id("mp3d/Y/Y.glb", "/s") == "/s/mp3d/Y/Y.glb"
    assert resolve_scene_id("house/3", "/s") == "house/3"
    assert resolve_scene_id("a/b.glb", None) == "a/b.glb"
    assert scene_name("data/scene_datasets/mp3d/17DRP5sb8fy/17DRP5sb8fy.glb") == "17DRP5sb8fy"
    assert resolve_data_path("a/{split}/{split}.json.gz", "val").as_posix() == "a/val/val.json.gz"


# --- storeys --------------------------------------------------------------------------------
def _two_storey_mesh(ceiling_below: bool = True) -> trimesh.Trimesh:
    """Z up: a 6 m x 6 m ground floor (a slab, top at 0) walled to 2.5 m; optionally a
    ceiling slab over it (top at 2.6, 0.3 m under the next floor); the upper floor a single
    upward-facing plane at 2.9 m (a scan's surface, no underside)."""
    parts = [trimesh.creation.box((6, 6, 0.1), trimesh.transformations.translation_matrix(
        (3, 3, -0.05)))]
    for ext, at in (((6, 0.1, 2.5), (3, -0.05, 1.25)), ((6, 0.1, 2.5), (3, 6.05, 1.25)),
                    ((0.1, 6, 2.5), (-0.05, 3, 1.25)), ((0.1, 6, 2.5), (6.05, 3, 1.25))):
        parts.append(trimesh.creation.box(ext, trimesh.transformations.translation_matrix(at)))
    if ceiling_below:
        parts.append(trimesh.creation.box((6, 6, 0.1), trimesh.transformations.
                                          translation_matrix((3, 3, 2.55))))
    v = np.array([[0, 0, 2.9], [6, 0, 2.9], [6, 6, 2.9], [0, 6, 2.9]], float)
    parts.append(trimesh.Trimesh(v, [[0, 1, 2], [0, 2, 3]], process=False))
    return trimesh.util.concatenate(parts)


def test_storeys_are_found_and_slab_tops_are_not_storeys():
    from pointnav_env.storeys import StoreyError, ceiling_of, find_storeys, storey_index

    storeys = find_storeys(_two_storey_mesh(), 0.0)
    assert storeys[0] == 0.0 and len(storeys) == 2
    assert storeys[1] == pytest.approx(2.9, abs=0.01)  # not the ceiling slab's top at 2.6
    assert storey_index(storeys, 0.05) == 0 and storey_index(storeys, 2.95) == 1
    assert (ceiling_of(storeys, 0) == pytest.approx(2.85, abs=0.01)
            and ceiling_of(storeys, 1) is None)
    with pytest.raises(StoreyError, match="no floor found at the start height z = 1.50"):
        storey_index(storeys, 1.5)


def test_each_storey_gets_its_own_maps():
    """Without a ceiling, the lower storey's columns meet the upper floor's single surface
    first; the ceiling cut keeps them from reading as one solid down to the ground floor."""
    from pointnav_env.conventions import GLOBAL_MAP_RESOLUTION, GridSpec
    from pointnav_env.navmap import NavMap
    from pointnav_env.topdown import compute_topdown

    mesh = _two_storey_mesh(ceiling_below=False)
    grid = GridSpec.covering(mesh.bounds[0, :2], mesh.bounds[1, :2], GLOBAL_MAP_RESOLUTION, 0.5)
    ground = NavMap(compute_topdown(mesh, grid, 0.0, ceiling_z=2.85))
    uncut = NavMap(compute_topdown(mesh, grid, 0.0))
    upper = NavMap(compute_topdown(mesh, grid, 2.9))
    inner = (6 - 2 * 0.1) ** 2  # the floor inside the walls, less the agent's radius
    assert ground.navigable_area == pytest.approx(inner, rel=0.08)
    assert uncut.navigable_area < 0.05 * inner
    assert upper.navigable_area == pytest.approx(inner + 4 * 6 * 0.1, rel=0.12)  # no walls up there


# --- winding repair -------------------------------------------------------------------------
def _grid_plane(n: int = 10) -> trimesh.Trimesh:
    xs, ys = np.meshgrid(np.arange(n + 1), np.arange(n + 1), indexing="xy")
    v = np.column_stack([xs.ravel(), ys.ravel(), np.zeros(xs.size)]).astype(float)
    faces = []
    for j in range(n):
        for i in range(n):
            a = j * (n + 1) + i
            faces += [[a, a + 1, a + n + 2], [a, a + n + 2, a + n + 1]]
    return trimesh.Trimesh(v, np.array(faces), process=False)


def test_repair_turns_back_a_flipped_patch_and_keeps_the_majority():
    from pointnav_env.scenes.repair import consistent_flips

    plane = _grid_plane()
    assert (plane.face_normals[:, 2] > 0).all()
    patch = np.linalg.norm(plane.triangles_center[:, :2] - 5.0, axis=1) < 2.0
    faces = plane.faces.copy()
    faces[patch] = faces[patch][:, ::-1]
    flips = consistent_flips(plane.vertices, faces)
    np.testing.assert_array_equal(flips, patch)
    # a surface flipped as a whole is left as it is; so is a consistent closed box
    assert not consistent_flips(plane.vertices, plane.faces[:, ::-1]).any()
    box = trimesh.creation.box()
    assert not consistent_flips(box.vertices, box.faces).any()


# --- colours as the file has them -----------------------------------------------------------
def test_scene_files_render_their_own_colours(tmp_path):
    """A PLY room in vertex colour (200, 30, 30), and a Y-up OBJ exported by trimesh with
    coloured walls and floor and a textured box (MTL): pixels at the files' own values."""
    from PIL import Image

    from pointnav_env.render import Renderer
    from pointnav_env.scenes.files import load_scene_file

    room = trimesh.creation.box((6, 6, 2.5))
    room.apply_translation((0, 0, 1.25))
    room.invert()
    room.visual.vertex_colors = np.tile([200, 30, 30, 255], (len(room.vertices), 1))
    room.export(tmp_path / "room.ply")
    rgb, _ = Renderer(64, 64, scene=load_scene_file(tmp_path / "room.ply", up="z")).render(0, 0, 0)
    np.testing.assert_allclose(rgb[60, 32], (200, 30, 30), atol=2)   # floor
    np.testing.assert_allclose(rgb[32, 32], (200, 30, 30), atol=2)   # wall
    floor = trimesh.creation.box((8, 0.1, 8))
    floor.apply_translation((0, -0.05, 0))
    floor.visual.vertex_colors = np.tile([60, 160, 60, 255], (len(floor.vertices), 1))
    wall = trimesh.creation.box((8, 2.5, 0.1))
    wall.apply_translation((0, 1.25, -3))
    wall.visual.vertex_colors = np.tile([30, 30, 200, 255], (len(wall.vertices), 1))
    box = trimesh.creation.box((1, 1, 1))
    box.apply_translation((0, 0.5, -1.5))
    box.visual = trimesh.visual.TextureVisuals(
        uv=np.random.default_rng(0).uniform(0, 1, (len(box.vertices), 2)),
        image=Image.fromarray(np.full((8, 8, 3), (250, 200, 20), np.uint8)))
    trimesh.Scene({"floor": floor, "wall": wall, "box": box}).export(tmp_path / "apt.obj")
    r = Renderer(64, 64, scene=load_scene_file(tmp_path / "apt.obj", up="y"))
    rgb, _ = r.render(0, -1.0, math.pi / 2)   # facing the wall (glTF -Z is our +Y)
    np.testing.assert_allclose(rgb[60, 32], (60, 160, 60), atol=2)
    np.testing.assert_allclose(rgb[32, 32], (30, 30, 200), atol=2)
    rgb, _ = r.render(0, 2.5, -math.pi / 2)   # facing the box
    np.testing.assert_allclose(rgb[60, 32], (250, 200, 20), atol=2)


def test_decimation_changes_the_drawing_not_the_task(tmp_path):
    """A subdivided room with a pillar, read with ``max_triangles``: the renderer draws the
    decimated mesh (few triangles, depth still on the flat walls), while navigability is
    the full mesh's, cell for cell."""
    from pointnav_env.render import Renderer
    from pointnav_env.scene_sets import bundle_from_scene
    from pointnav_env.scenes.files import load_scene_file

    room = trimesh.creation.box((6, 6, 2.5))
    room.apply_translation((0, 0, 1.25))
    room.invert()
    pillar = trimesh.creation.box((0.4, 0.4, 2.5))
    pillar.apply_translation((1.5, 0, 1.25))
    mesh = trimesh.util.concatenate([room, pillar]).subdivide().subdivide().subdivide()
    mesh.export(tmp_path / "room.ply")
    full = load_scene_file(tmp_path / "room.ply", up="z")
    light = load_scene_file(tmp_path / "room.ply", up="z", max_triangles=200)
    assert light.num_triangles == full.num_triangles == len(mesh.faces) == 24 * 64
    assert light.drawn().num_triangles <= 300 and full.drawn() is full
    nav_full = bundle_from_scene("full", full).navmap
    nav_light = bundle_from_scene("light", light).navmap
    np.testing.assert_array_equal(nav_full.navigable, nav_light.navigable)
    _, d_full = Renderer(64, 64, scene=full).render(0, 0, 0)
    _, d_light = Renderer(64, 64, scene=light).render(0, 0, 0)
    assert d_full[32, 32] == pytest.approx(1.3, abs=0.02)   # the pillar's face 1.3 m ahead
    assert np.median(np.abs(d_light - d_full)) < 0.02
