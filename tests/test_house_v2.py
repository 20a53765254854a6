"""World v2 houses: v1 kept bit for bit, v2 reproducible, its features where they should be,
every room reachable, and the pieces (reachability check, leaves, corners) on their own."""

from __future__ import annotations

import hashlib
import math

import cv2
import numpy as np
import pytest
import trimesh

from pointnav_env.navmap import NavMap
from pointnav_env.scenes.house import generate_house
from pointnav_env.scenes.scene import Room, SceneObject


def _fingerprint(scene) -> str:
    h = hashlib.sha256()
    for o in scene.objects:
        h.update(o.name.encode())
        h.update(np.ascontiguousarray(o.mesh.vertices, np.float64).tobytes())
        h.update(np.ascontiguousarray(o.mesh.faces, np.int64).tobytes())
        h.update(np.ascontiguousarray(o.mesh.visual.vertex_colors).tobytes())
        if o.texture is not None:
            h.update(o.texture.image.tobytes())
    for light in scene.lights:
        h.update(repr((light.position, light.intensity, light.color, light.room)).encode())
    h.update(repr(scene.ambient).encode())
    return h.hexdigest()[:16]


# computed with the generator as it was before world v2 existed (commit dc86708)
V1_FINGERPRINTS = {0: "4e60fdd8b723a85a", 1000001: "0a5fc2fe76a9a862"}


@pytest.mark.parametrize("seed", sorted(V1_FINGERPRINTS))
def test_v1_houses_are_unchanged(seed):
    assert _fingerprint(generate_house(seed)) == V1_FINGERPRINTS[seed]


@pytest.fixture(scope="module")
def v2_houses():
    return {seed: generate_house(seed, world="v2") for seed in (1, 3, 6)}


def test_v2_is_reproducible_and_differs_from_v1(v2_houses):
    again = generate_house(1, world="v2")
    assert _fingerprint(again) == _fingerprint(v2_houses[1])
    assert _fingerprint(again) != _fingerprint(generate_house(1))
    assert v2_houses[1].metadata.params["world"] == "v2"
    with pytest.raises(ValueError, match="unknown world 'v3'"):
        generate_house(1, world="v3")


def test_v2_has_what_v1_lacks(v2_houses):
    cats = [o.category for s in v2_houses.values() for o in s.objects]
    assert cats.count("door") >= 6 and cats.count("clutter") >= 30
    for s in v2_houses.values():
        for o in s.by_category("clutter"):
            assert 0.2 - 1e-6 <= o.mesh.bounds[1, 2] <= 0.6 + 1e-6
        for o in s.by_category("door"):
            assert 1.9 <= o.mesh.bounds[1, 2] <= 2.1 and o.mesh.bounds[0, 2] < 0.02
    params = [s.metadata.params for s in v2_houses.values()]
    assert sum(p["cut_corners"] for p in params) >= 2
    assert sum(p["openings"] for p in params) >= 1
    assert len({m for p in params for m in p["moods"].values()}) >= 3
    # chairs at headings that are not multiples of 90 deg (turned from their table)
    yaws = []
    for s in v2_houses.values():
        for o in s.by_category("chair"):
            (_, _), (_, _), angle = cv2.minAreaRect(o.mesh.vertices[:, :2].astype(np.float32))
            yaws.append(math.radians(angle))
    assert any(abs(math.remainder(y, math.pi / 2)) > 0.05 for y in yaws)


def test_v2_uses_the_photographs_with_their_licences(v2_houses):
    from pointnav_env.scenes.sweethome.textures import find_jar

    if find_jar() is None:
        pytest.skip("no Sweet Home 3D jar (scripts/install.sh extracts it)")
    names = {o.texture.name for s in v2_houses.values() for o in s.objects if o.texture}
    photos = {n for n in names if n.startswith("sh3d:")}
    assert len(photos) >= 3
    licensed = {r.asset for s in v2_houses.values() for r in s.metadata.licenses}
    assert {f"sh3d-texture:eTeks#{n[5:]}" for n in photos} <= licensed


def test_v2_falls_back_to_procedural_textures_without_the_jar(monkeypatch):
    from pointnav_env.scenes.sweethome import textures

    monkeypatch.setattr(textures, "open_textures", lambda jar=None: None)
    scene = generate_house(1, world="v2")
    assert scene.metadata.params["textures"] == "procedural"
    assert not any(o.texture and o.texture.name.startswith("sh3d:") for o in scene.objects)


def test_every_v2_room_is_on_the_main_island(v2_houses):
    for seed, s in v2_houses.items():
        nav = NavMap.from_mesh(s.combined_mesh(), floor_z=0.0)
        for r in s.rooms:
            xs, ys = np.meshgrid(np.arange(r.x0 + 0.05, r.x1, 0.1),
                                 np.arange(r.y0 + 0.05, r.y1, 0.1))
            assert any(nav.island_of((x, y)) == 1
                       for x, y in zip(xs.ravel(), ys.ravel(), strict=False)), \
                f"house_v2/{seed}: {r.name} is cut off"


def test_leaves_and_corners_are_obstacles(v2_houses):
    s = v2_houses[1]
    nav = NavMap.from_mesh(s.combined_mesh(), floor_z=0.0)
    for o in s.by_category("door"):
        mid = o.mesh.vertices.mean(0)[:2]
        assert not nav.is_navigable(mid)
    corner = next(o for o in s.objects if o.name.endswith("/cut_corner"))
    inside = corner.mesh.vertices[:, :2].mean(0)  # the triangle's centroid
    assert not nav.is_navigable(inside)


def test_a_bridge_leaf_leaves_the_passage():
    """On doors the plan cannot do without, the leaf's tip stays ``min_passage`` from the
    far jamb (measured here from the leaf's geometry, not from the angle formula)."""
    from pointnav_env.scenes.floorplan import FloorPlanParams, generate_floor_plan
    from pointnav_env.scenes.v2_features import V2Params, bridges, door_leaves

    v = V2Params(door_leaf_prob=1.0, door_angle_deg=(20.0, 20.0))
    rng = np.random.default_rng(5)
    checked = 0
    for _ in range(6):
        plan = generate_floor_plan(rng, FloorPlanParams(extra_door_prob=0.6))
        must = bridges(plan)
        for leaf in door_leaves(rng, plan, [], 0.12, v):
            door = plan.doors[leaf.door]
            far = np.asarray(leaf.hinge) + door.width * np.array(
                [math.cos(leaf.closed_yaw), math.sin(leaf.closed_yaw)])
            tip = np.asarray(leaf.footprint(0.0)[1])
            gap = float(np.linalg.norm(tip - far))
            if leaf.door in must:
                assert gap >= v.min_passage - 1e-6
                checked += 1
            else:
                assert leaf.angle_deg == pytest.approx(20.0)
    assert checked >= 3


def test_bridges_are_the_doors_that_disconnect():
    from pointnav_env.scenes.floorplan import FloorPlan, PlanDoor, PlanRoom, Rect
    from pointnav_env.scenes.v2_features import bridges

    rooms = [PlanRoom(n, "bedroom", Rect(i * 3.0, 0, i * 3.0 + 3, 3)) for i, n in enumerate("abc")]
    doors = [PlanDoor("a", "b", (3, 1), 0.9, "y"), PlanDoor("b", "c", (6, 1), 0.9, "y"),
             PlanDoor("a", None, (0, 1), 0.9, "y")]
    assert bridges(FloorPlan(Rect(0, 0, 9, 3), rooms, doors)) == {0, 1}
    loop = doors + [PlanDoor("a", "c", (4.5, 3), 0.9, "x")]  # (a made-up loop)
    assert bridges(FloorPlan(Rect(0, 0, 9, 3), rooms, loop)) == set()


def _box(lo, hi, category="wall", name="w"):
    m = trimesh.creation.box(np.subtract(hi, lo))
    m.apply_translation(np.add(lo, hi) / 2)
    return SceneObject(name, category, m)


def test_reachability_finds_a_room_cut_off_by_a_box():
    """Two 3 m rooms with a 0.8 m doorway in the wall at x = 3: reachable; a box in the
    doorway cuts the second room off; a low rug there does not."""
    from pointnav_env.scenes.reachability import unreachable_rooms

    rooms = [Room("a", "bedroom", 0, 0, 2.95, 3), Room("b", "bedroom", 3.05, 0, 6, 3)]
    walls = [_box((2.95, 0, 0), (3.05, 1.1, 2.5), name="w0"),
             _box((2.95, 1.9, 0), (3.05, 3, 2.5), name="w1")]
    assert unreachable_rooms(walls, rooms, 0.1, 0.05) == []
    blocker = _box((2.8, 1.0, 0), (3.2, 2.0, 0.5), "clutter", "c")
    assert unreachable_rooms(walls + [blocker], rooms, 0.1, 0.05) == ["b"]
    rug = _box((2.8, 1.0, 0), (3.2, 2.0, 0.01), "rug", "r")
    assert unreachable_rooms(walls + [rug], rooms, 0.1, 0.05) == []


def test_house_ids_name_their_world():
    from pointnav_env.scene_sets import house_id, is_house_id, parse_house_id, split_scene_ids

    assert parse_house_id("house_v2/7") == ("v2", 7) and parse_house_id("house/7") == ("v1", 7)
    assert parse_house_id("scenes/a.glb") is None and is_house_id(house_id(3, "v2"))
    assert split_scene_ids("val", 2, world="v2") == ["house_v2/1000000", "house_v2/1000001"]
    with pytest.raises(ValueError, match="expected 'house_v2/<seed>'"):
        parse_house_id("house_v2/x")
    with pytest.raises(ValueError, match="unknown world"):
        house_id(1, "v9")


def test_gym_make_plays_a_v2_split():
    import gymnasium as gym

    import pointnav_env  # noqa: F401

    env = gym.make("IndoPointNav-v0", split="val", num_scenes=1, world="v2", image_size=32,
                   sensors=("rgb",), disable_env_checker=True)
    _, info = env.reset(seed=0)
    assert env.unwrapped.episode.scene_id == "house_v2/1000000"
    _, _, _, _, info = env.step(1)
    env.close()


def test_the_heldout_look_shares_nothing_with_standard_v2(v2_houses):
    """Photographs, Sweet Home 3D library and light moods of ``v2_heldout`` never appear in a
    standard v2 house, and the reverse."""
    from pointnav_env.scenes.catalog_choice import HELD_OUT_LIBRARY, open_catalog_or_none
    from pointnav_env.scenes.sweethome.textures import KINDS
    from pointnav_env.scenes.v2_features import V2Params

    catalog = open_catalog_or_none("auto")
    held = generate_house(1000001, world="v2_heldout", catalog=catalog)
    standard = dict(v2_houses, furnished=generate_house(1000001, world="v2", catalog=catalog))
    assert held.metadata.params["world"] == "v2"  # the generator; the look is in its params
    std_moods = {m for m, _ in V2Params().moods}
    assert not set(held.metadata.params["moods"].values()) & std_moods

    def looks(scene):
        return {KINDS[o.texture.name[5:]][1] for o in scene.objects
                if o.texture and o.texture.name.startswith("sh3d:")}

    def libraries(scene):
        return {r.source for r in scene.metadata.licenses if not r.asset.startswith("sh3d")}

    for s in standard.values():
        assert looks(s) <= {"standard"}
        assert not any(HELD_OUT_LIBRARY in src for src in libraries(s))
        assert set(s.metadata.params["moods"].values()) <= std_moods
    assert looks(held) <= {"heldout"}
    if catalog is not None:
        assert libraries(held) and all(HELD_OUT_LIBRARY in src for src in libraries(held))
        assert libraries(standard["furnished"])


def test_records_of_changed_v2_houses_are_not_resumed():
    """A run's agent fingerprint carries the first v2 house's fingerprint, so records made
    on other v2 houses (an older generator) are rerun; v1 runs keep their fingerprints."""
    from experiments.pointnav import houses_fingerprint
    from experiments.pointnav_runner import RunSpec, agent_fingerprint
    from pointnav_env.episodes import PointNavEpisode

    def episode(scene_id):
        return PointNavEpisode("0", scene_id, (1.0, 1.0, 0.0), 0.0, (2.0, 2.0, 0.0), 1.5, "easy")

    assert houses_fingerprint([episode("house/3")]) == ""
    v2 = houses_fingerprint([episode("house_v2/5"), episode("house/3")])
    from pointnav_env.scene_sets import load_scene

    assert v2 == load_scene("house_v2/5").fingerprint()
    spec = RunSpec({"split": "val"}, {}, 0, 500)
    plain = agent_fingerprint("follower", spec)
    assert agent_fingerprint("follower", RunSpec({"split": "val"}, {}, 0, 500, scenes=v2)) != plain
    assert agent_fingerprint("follower", RunSpec({"split": "val"}, {}, 0, 500, scenes="")) == plain


def test_weights_v2_points_learned_mappers_at_their_v2_weights():
    from experiments.pointnav import parse

    cfg = parse(["--world", "v2", "--weights", "v2", "--mapper", "indolayout", "--mapper",
                 "oracle", "--mapper", "ans", "--checkpoint", "ans=runs/x/best.pt"])
    assert cfg.checkpoints == {"indolayout": "indolayout_v2", "ans": "runs/x/best.pt"}
    assert cfg.out == "results/pointnav/world_v2/indolayout+oracle+ans_weightsv2"
    plain = parse(["--world", "v2", "--mapper", "indolayout"])
    assert plain.checkpoints == {} and plain.out == "results/pointnav/world_v2/indolayout"
