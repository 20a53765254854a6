"""PointNav episodes: Habitat's generator rules, the Habitat frame and file schema, errors."""

from __future__ import annotations

import gzip
import json
import math
import subprocess
import sys

import numpy as np
import pytest
import trimesh
from scipy.spatial.transform import Rotation

import pointnav_env.episodes as E
from pointnav_env.conventions import difficulty_of, habitat_to_world
from pointnav_env.episodes import (
    DIFFICULTIES,
    DIFFICULTY_BANDS,
    EpisodeFileError,
    EpisodeGenerationError,
    EpisodeRules,
    PointNavEpisode,
    generate_episodes,
    generate_split_episodes,
    habitat_quaternion_to_yaw,
    load_episodes,
    load_metadata,
    sample_episode,
    save_episodes,
    split_quotas,
    validate_on_navmap,
    yaw_to_habitat_quaternion,
)
from pointnav_env.navmap import NavMap
from pointnav_env.scenes.geometry import box_mesh

HOUSE_ID = "house/1000000"  # the first val house


def _floor(*boxes, size=(10.0, 10.0), resolution=0.05):
    floor = box_mesh([0, 0, -0.05], [size[0], size[1], 0.0], (200, 200, 200))
    mesh = trimesh.util.concatenate([floor, *[box_mesh(lo, hi, (90, 90, 90)) for lo, hi in boxes]])
    return NavMap.from_mesh(mesh, resolution=resolution, floor_z=0.0)


@pytest.fixture(scope="module")
def house_nav():
    """The navmap of ``house/1000000`` as ``build_bundle(..., catalog="none")`` computes it."""
    from pointnav_env.scenes.house import generate_house

    scene = generate_house(int(HOUSE_ID.split("/")[1]))
    return NavMap.from_mesh(scene.combined_mesh(), floor_z=scene.floor_z)


@pytest.fixture(scope="module")
def house_episodes(house_nav):
    return generate_episodes(house_nav, HOUSE_ID, np.random.default_rng(0), 12, balanced=True)


@pytest.fixture(scope="module")
def small_floor():
    return _floor(size=(4.0, 4.0))


@pytest.fixture(scope="module")
def walls_floor():
    """10 m x 10 m at 10 cm with two staggered walls: about half of the pairs detour."""
    return _floor(([3.25, 0, 0], [3.35, 7, 2.5]), ([6.65, 3, 0], [6.75, 10, 2.5]),
                  resolution=0.1)


@pytest.fixture(scope="module")
def split_floor():
    """Two 5 m halves split by a full-height wall: two islands."""
    return _floor(([4.95, -1, 0], [5.05, 11, 2.5]), resolution=0.1)


def _episode(eid="e1", geo=3.0, **kw):
    base = dict(episode_id=eid, scene_id="house/1", start_position=(1.0, 2.0, 0.0),
                start_yaw=0.5, goal_position=(3.0, 2.0, 0.0), geodesic_distance=geo,
                difficulty=difficulty_of(geo))
    return PointNavEpisode(**{**base, **kw})


def _assert_same(a: list[PointNavEpisode], b: list[PointNavEpisode]) -> None:
    assert len(a) == len(b)
    for x, y in zip(a, b, strict=False):
        assert x == PointNavEpisode(**{**y.to_dict(), "start_yaw": x.start_yaw})
        assert math.cos(x.start_yaw - y.start_yaw) == pytest.approx(1.0, abs=1e-12)


# --- the episode ----------------------------------------------------------------------------
def test_difficulty_bands_agree_with_difficulty_of():
    for d, (lo, hi) in DIFFICULTY_BANDS.items():
        assert difficulty_of(lo) == d
        assert difficulty_of(min(hi, 1e3) - 1e-9) == d
    assert tuple(DIFFICULTY_BANDS) == DIFFICULTIES


@pytest.mark.parametrize("field, value", [
    ("start_position", (1.0, float("nan"), 0.0)), ("goal_position", (1.0, 2.0)),
    ("start_yaw", float("inf")), ("geodesic_distance", -1.0), ("difficulty", "extreme"),
    ("difficulty", "hard"), ("scene_id", ""), ("goal_radius", 0.0)])
def test_episode_validation_names_id_and_field(field, value):
    with pytest.raises(ValueError, match=rf"'ep7'.*{field}|{field}.*'ep7'"):
        _episode("ep7", **{field: value})
    with pytest.raises(ValueError, match="episode_id"):
        _episode("")


def test_episode_dict_round_trip_and_normalisation():
    ep = _episode(start_position=np.array([1, 2, 0]), geo=np.float32(12.5), goal_radius=0.2)
    assert ep.start_position == (1.0, 2.0, 0.0) and type(ep.geodesic_distance) is float
    assert ep.difficulty == "hard" and ep.euclidean_distance == pytest.approx(2.0)
    d = ep.to_dict()
    assert json.loads(json.dumps(d)) == d
    assert PointNavEpisode.from_dict(d) == ep
    with pytest.raises(ValueError, match="unknown fields.*'colour'"):
        PointNavEpisode.from_dict({**d, "colour": 1})


def test_rules_are_habitats_and_validated():
    r = EpisodeRules()
    assert (r.min_island_radius, r.min_geodesic, r.max_geodesic) == (1.5, 1.0, 30.0)
    assert (r.ratio_threshold, r.ratio_keep_coef, r.ratio_keep_offset) == (1.1, 20.0, 0.98)
    assert r.keep_probability(1.0) == pytest.approx(20 * 0.02 ** 2)
    assert r.keep_probability(1.09) == pytest.approx(20 * 0.11 ** 2)
    assert r.keep_probability(1.1) == 1.0 and r.keep_probability(0.9) == 0.0
    assert r.window("hard") == (10.0, 30.0) and r.window("easy") == (1.0, 5.0)
    with pytest.raises(ValueError, match="min_geodesic"):
        EpisodeRules(min_geodesic=5.0, max_geodesic=2.0)
    with pytest.raises(ValueError, match="unknown difficulty"):
        r.window("extreme")


# --- generation -----------------------------------------------------------------------------
def test_generated_episodes_satisfy_every_rule(house_nav, house_episodes):
    rules = EpisodeRules()
    islands = {i.label: i for i in house_nav.island_list}
    for ep in house_episodes:
        s, g = ep.start_position, ep.goal_position
        assert house_nav.is_navigable(s[:2]) and house_nav.is_navigable(g[:2])
        label = house_nav.island_of(s[:2])
        assert house_nav.island_of(g[:2]) == label
        assert islands[label].radius >= rules.min_island_radius
        assert rules.min_geodesic <= ep.geodesic_distance <= rules.max_geodesic
        assert ep.geodesic_distance == house_nav.geodesic_distance(s[:2], g[:2])
        assert ep.geodesic_distance >= ep.euclidean_distance - 0.05
        assert ep.difficulty == difficulty_of(ep.geodesic_distance)
        assert -math.pi <= ep.start_yaw < math.pi and s[2] == g[2] == 0.0
    assert [e.episode_id for e in house_episodes] == [str(k) for k in range(12)]
    assert validate_on_navmap(house_episodes, house_nav) == {}


def test_same_seed_same_episodes_other_seed_differs(house_nav):
    def run(seed):
        return generate_episodes(house_nav, HOUSE_ID, np.random.default_rng(seed), 4)

    assert run(7) == run(7)
    assert run(7) != run(8)
    first = [sample_episode(house_nav, HOUSE_ID, np.random.default_rng(3), difficulty=d)
             for d in DIFFICULTIES]
    assert [e.difficulty for e in first] == list(DIFFICULTIES)


def test_ratio_rule_rejects_straight_episodes(walls_floor):
    rng = np.random.default_rng(0)
    episodes = generate_episodes(walls_floor, "walls", rng, 200)
    ratios = np.array([e.geodesic_distance / e.euclidean_distance for e in episodes])
    pairs = []
    while len(pairs) < 300:  # what unfiltered random pairs look like
        a, b = walls_floor.sample_navigable_point(rng), walls_floor.sample_navigable_point(rng)
        g = walls_floor.geodesic_distance(a, b)
        if 1.0 <= g <= 30.0:
            pairs.append(g / np.linalg.norm(a - b))
    assert np.mean(np.array(pairs) < 1.1) > 0.35
    assert np.mean(ratios < 1.1) < 0.12


def test_open_floor_keeps_straight_candidates_at_habitats_rate(monkeypatch):
    """Every pair on an open floor has ratio ~1: kept with probability ~20 * 0.02^2."""
    calls = {"tried": 0, "kept": 0}
    from pointnav_env import episode_sampling

    real = episode_sampling._try_goal

    def counting(*args, **kwargs):
        out = real(*args, **kwargs)
        calls["tried"] += 1
        calls["kept"] += out is not None
        return out

    monkeypatch.setattr(episode_sampling, "_try_goal", counting)
    open_floor = _floor(resolution=0.1)
    episodes = generate_episodes(open_floor, "open", np.random.default_rng(1), 15)
    assert len(episodes) == 15
    assert 0.004 < calls["kept"] / calls["tried"] < 0.02, calls


def test_balanced_generation_is_balanced(house_episodes):
    counts = {d: sum(e.difficulty == d for e in house_episodes) for d in DIFFICULTIES}
    assert counts == {"easy": 4, "medium": 4, "hard": 4}
    assert [e.difficulty for e in house_episodes[:3]] == list(DIFFICULTIES)


def test_small_floor_cannot_provide_hard(small_floor):
    rng = np.random.default_rng(0)
    with pytest.raises(EpisodeGenerationError, match=r"'small'.*hard"):
        sample_episode(small_floor, "small", rng, difficulty="hard")
    with pytest.raises(EpisodeGenerationError, match=r"'hard'.*easy 2/2.*hard 0/2"):
        generate_episodes(small_floor, "small", rng, 6, balanced=True)
    with pytest.warns(UserWarning, match=r"skipped.*2 'hard'"):
        eps = generate_episodes(small_floor, "small", rng, 6, balanced=True,
                                skip_unavailable=True)
    assert sum(e.difficulty == "easy" for e in eps) == 2
    assert not any(e.difficulty == "hard" for e in eps)
    assert isinstance(EpisodeGenerationError("x"), ValueError)


def test_tiny_islands_and_bounded_tries(split_floor):
    rng = np.random.default_rng(0)
    with pytest.raises(EpisodeGenerationError, match="radius >= 9"):
        sample_episode(split_floor, "split", rng, EpisodeRules(min_island_radius=9.0))
    # a 5 m x 10 m half has hard pairs (~10.5 m diagonals) but too rare for 20 tries
    with pytest.raises(EpisodeGenerationError, match="max_tries=20"):
        sample_episode(split_floor, "split", rng, EpisodeRules(max_tries=20), "hard")


def test_split_quotas_spread_round_robin():
    q = split_quotas(4, 5)
    assert [sum(s[d] for s in q) for d in DIFFICULTIES] == [5, 5, 5]
    assert max(sum(s.values()) for s in q) - min(sum(s.values()) for s in q) <= 1


def test_split_generation_skips_scenes_but_not_the_split(house_nav, small_floor):
    navmaps = {"house/1000000": small_floor, "house/1000001": house_nav}
    with pytest.warns(UserWarning, match=r"hard: house/1000000"):
        eps = generate_split_episodes("val", 3, num_scenes=2, progress=False,
                                      navmap_fn=navmaps.__getitem__)
    assert {d: sum(e.difficulty == d for e in eps) for d in DIFFICULTIES} == {
        "easy": 3, "medium": 3, "hard": 3}
    assert {e.scene_id for e in eps if e.difficulty == "hard"} == {"house/1000001"}
    assert [e.episode_id for e in eps] == [str(k) for k in range(9)]
    with pytest.raises(EpisodeGenerationError, match=r"split 'val'.*'hard'"):
        generate_split_episodes("val", 1, num_scenes=2, progress=False,
                                navmap_fn=lambda _: small_floor)


# --- Habitat frame and files ----------------------------------------------------------------
def test_quaternion_yaw_convention():
    assert habitat_quaternion_to_yaw([0.0, 0.0, 0.0, 1.0]) == pytest.approx(math.pi / 2)
    assert yaw_to_habitat_quaternion(math.pi / 2) == pytest.approx([0, 0, 0, 1])
    for yaw in np.linspace(-math.pi, math.pi, 73, endpoint=False):
        q = yaw_to_habitat_quaternion(yaw)
        assert math.cos(habitat_quaternion_to_yaw(q) - yaw) == pytest.approx(1.0, abs=1e-12)
        forward_habitat = Rotation.from_quat(q).apply([0.0, 0.0, -1.0])  # scalar-last
        np.testing.assert_allclose(habitat_to_world(forward_habitat),
                                   [math.cos(yaw), math.sin(yaw), 0.0], atol=1e-12)
        scaled = [2.0 * c for c in q]  # not normalised: same rotation
        assert math.cos(habitat_quaternion_to_yaw(scaled) - yaw) == pytest.approx(1.0)
    with pytest.raises(ValueError, match="straight up"):
        habitat_quaternion_to_yaw(Rotation.from_euler("x", 90, degrees=True).as_quat())


@pytest.mark.parametrize("name", ["val.json.gz", "val.json"])
def test_file_round_trip(tmp_path, house_episodes, name):
    eps = [*house_episodes[:5], _episode("r", goal_radius=0.3)]
    path = save_episodes(tmp_path / "sub" / name, eps, metadata={"seed": 0})
    raw = path.read_bytes()
    assert (raw[:2] == b"\x1f\x8b") == name.endswith(".gz")
    doc = json.loads(gzip.decompress(raw) if name.endswith(".gz") else raw)
    first = doc["episodes"][0]
    assert set(first) == {"episode_id", "scene_id", "start_position", "start_rotation",
                          "goals", "info"}
    assert first["start_position"][1] == 0.0  # Habitat is Y-up: the floor is y = 0
    _assert_same(load_episodes(path), eps)
    meta = load_metadata(path)
    assert meta["provenance"]["config"] == {"seed": 0} and meta["num_episodes"] == 6
    assert "indopointnav" not in json.loads(
        save_episodes(tmp_path / "plain.json", eps).read_text())
    with pytest.raises(ValueError, match="duplicate episode ids"):
        save_episodes(tmp_path / "dup.json", [eps[0], eps[0]])
    with pytest.raises(ValueError, match=".json.gz or .json"):
        save_episodes(tmp_path / "x.txt", eps)


def _habitat_episode(eid, **kw):
    theta = -math.pi / 2  # habitat forward (+1, 0, 0): our +X, yaw 0
    ep = {"episode_id": eid, "scene_id": "data/scene_datasets/gibson/Foo.glb",
          "start_position": [1.0, 0.0, -2.0],
          "start_rotation": [0.0, math.sin(theta / 2), 0.0, math.cos(theta / 2)],
          "goals": [{"position": [4.0, 0.0, -6.0], "radius": None}],
          "info": {"geodesic_distance": 7.5}, "start_room": None, "shortest_paths": None}
    ep.update(kw)
    return ep


def test_habitat_written_episode_loads_into_our_frame(tmp_path):
    path = tmp_path / "habitat.json.gz"
    path.write_bytes(gzip.compress(json.dumps({"episodes": [
        _habitat_episode("0"),
        _habitat_episode(1, start_rotation=[0.0, 1.0, 0.0, 0.0])]}).encode()))
    a, b = load_episodes(path)
    assert a.start_position == (1.0, 2.0, 0.0) and a.goal_position == (4.0, 6.0, 0.0)
    assert a.start_yaw == pytest.approx(0.0, abs=1e-12)
    assert a.difficulty == "medium" and a.goal_radius is None  # derived from the geodesic
    assert b.episode_id == "1" and b.start_yaw == pytest.approx(-math.pi / 2)  # faces -Y


def test_malformed_files(tmp_path):
    bad_json = tmp_path / "bad.json"
    bad_json.write_text("{not json")
    with pytest.raises(EpisodeFileError, match=r"bad\.json.*not a valid"):
        load_episodes(bad_json)
    bad_gz = tmp_path / "bad.json.gz"
    bad_gz.write_bytes(gzip.compress(b"[]")[:-6])
    with pytest.raises(EpisodeFileError, match=r"bad\.json\.gz"):
        load_episodes(bad_gz)
    wrong = tmp_path / "wrong.json"
    wrong.write_text(json.dumps([1, 2]))
    with pytest.raises(EpisodeFileError, match=r"wrong\.json.*'episodes' list"):
        load_episodes(wrong)
    with pytest.raises(FileNotFoundError, match="nowhere.json.gz"):
        load_episodes(tmp_path / "nowhere.json.gz")


def test_mixed_file_lists_every_bad_episode(tmp_path):
    good = _habitat_episode("good")
    bad = [_habitat_episode("no-geo", info={}),
           _habitat_episode("nan", start_position=[1.0, float("nan"), 0.0]),
           _habitat_episode("no-rot", start_rotation=None),
           _habitat_episode("wrong-band", info={"geodesic_distance": 2.0, "difficulty": "hard"}),
           {"scene_id": "s"}, _habitat_episode("good")]
    path = tmp_path / "mixed.json"
    path.write_text(json.dumps({"episodes": [good, *bad]}))
    with pytest.raises(EpisodeFileError) as info:
        load_episodes(path)
    err = info.value
    assert set(err.problems) == {"no-geo", "nan", "no-rot", "wrong-band", "#5", "#6 (good)"}
    assert "geodesic_distance" in err.problems["no-geo"]
    assert "finite" in err.problems["nan"] and "repeated" in err.problems["#6 (good)"]
    assert "disagrees" in err.problems["wrong-band"]
    assert "missing episode_id" in err.problems["#5"]
    text = str(err)
    assert "mixed.json" in text and "6 of 7 episodes are bad" in text
    assert all(k in text for k in err.problems)


def test_validation_flags_bad_episodes(split_floor):
    z = 0.0
    ok = PointNavEpisode("ok", "s", (2.0, 5.0, z), 0.0, (2.0, 8.0, z), 3.0, "easy")
    far = PointNavEpisode("far", "s", (2.0, 5.0, z), 0.0, (8.0, 5.0, z), 7.0, "medium")
    off = PointNavEpisode("off", "s", (2.0, 5.0, z), 0.0, (2.0, 8.0, z), 4.0, "easy")
    wall = PointNavEpisode("wall", "s", (5.0, 5.0, z), 0.0, (20.0, 5.0, z), 3.0, "easy")
    problems = validate_on_navmap([ok, far, off, wall], split_floor)
    assert set(problems) == {"far", "off", "wall"}
    assert problems["far"] == "goal unreachable from start"
    assert "stored geodesic 4.000 m" in problems["off"]
    assert "start" in problems["wall"] and "goal" in problems["wall"]


# --- CLI ------------------------------------------------------------------------------------
def test_cli_generates_a_split_file(tmp_path, capsys):
    out = tmp_path / "val.json.gz"
    assert E.main(["--split", "val", "--per-difficulty", "1", "--num-scenes", "1",
                   "--catalog", "none", "--out", str(out), "--no-progress"]) == 0
    printed = capsys.readouterr().out
    assert "easy: 1" in printed and "hard: 1" in printed and str(out) in printed
    eps = load_episodes(out)
    assert sorted(e.difficulty for e in eps) == ["easy", "hard", "medium"]
    assert {e.scene_id for e in eps} == {HOUSE_ID}
    assert load_metadata(out)["provenance"]["config"]["rules"]["ratio_threshold"] == 1.1


def test_cli_help_runs_as_a_module():
    res = subprocess.run([sys.executable, "-m", "pointnav_env.episodes", "--help"],
                         capture_output=True, text=True, timeout=60, check=True)
    assert "--per-difficulty" in res.stdout
