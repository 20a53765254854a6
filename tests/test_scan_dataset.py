"""The scan-like Habitat-layout dataset end to end: gym.make and experiments.pointnav on it,
both storeys, the file's geodesics, the map cache, and bad input (slow: builds two scans)."""

from __future__ import annotations

import gzip
import json
import math

import numpy as np
import pytest

pytestmark = pytest.mark.slow


@pytest.fixture(scope="module")
def scan_root(tmp_path_factory):
    from pointnav_env.scan_dataset import write_dataset

    root = tmp_path_factory.mktemp("scan_dataset")
    summary = write_dataset(root, per_difficulty=1, splits=("val",), scenes=1)
    return root, summary


def _paths(root):
    return (str(root / "datasets/pointnav/scans/v1/{split}/{split}.json.gz"),
            str(root / "scene_datasets"))


def test_gym_make_plays_both_storeys_with_the_files_geodesics(scan_root, monkeypatch,
                                                              tmp_path):
    import gymnasium as gym

    import pointnav_env  # noqa: F401
    from pointnav_env.follower import ShortestPathFollower

    monkeypatch.setenv("INDOPOINTNAV_CACHE", str(tmp_path / "cache"))
    root, summary = scan_root
    episodes, scenes = _paths(root)
    env = gym.make("IndoPointNav-v0", split="val", episodes=episodes, scenes_dir=scenes,
                   sensors=("rgb", "depth", "pointgoal_with_gps_compass", "local_map"))
    u = env.unwrapped
    n = sum(sum(c.values()) for s in summary["splits"]["val"].values()
            for c in s["episodes"].values())
    floors, successes = set(), []
    for k in range(n):
        obs, info = env.reset(seed=k) if k == 0 else env.reset()
        ep = u.episode
        floors.add(round(u.sim.bundle.floor_z, 1))
        assert u.sim.bundle.floor_z == pytest.approx(ep.start_position[2], abs=0.05)
        assert obs["depth"].max() > 0.5 and (obs["local_map"] == 2).any()  # sees its storey
        follower = ShortestPathFollower(u)
        done = False
        while not done:
            obs, _, done, truncated, info = env.step(follower.act())
            done = done or truncated
        successes.append(info["success"])
        # SPL uses the file's geodesic (the clean house's), not ours
        path = info["path_length"]
        expected = info["success"] * ep.geodesic_distance / max(ep.geodesic_distance, path)
        assert info["spl"] == pytest.approx(expected)
    assert floors == {-0.9, 2.4}  # Habitat y of the ground floor, and 3.3 m above it
    assert np.mean(successes) >= 0.95
    env.close()
    assert list((tmp_path / "cache" / "topdown").glob("*.npz"))  # the maps were cached


def test_pointnav_cli_on_the_dataset_and_its_bad_inputs(scan_root, tmp_path, capsys):
    from experiments.pointnav import main

    root, _ = scan_root
    episodes, scenes = _paths(root)
    out = tmp_path / "run"
    rc = main(["--mapper", "oracle", "--split", "val", "--episodes", episodes,
               "--scenes-dir", scenes, "--out", str(out)])
    assert rc == 0
    for agent in ("follower", "oracle"):
        recs = [json.loads(line) for line in (out / f"episodes_{agent}.jsonl").open()]
        assert recs and all(r["error"] is None for r in recs)
        assert {r["storey"] for r in recs} == {0, 1}
        assert all(math.isfinite(r["geodesic_recomputed"]) for r in recs)
    assert "our geodesic vs the file's" in (out / "pointnav.md").read_text()
    # a missing scene: one clear error before any episode runs
    rc = main(["--mapper", "oracle", "--split", "val", "--episodes", episodes,
               "--scenes-dir", str(tmp_path / "nowhere"), "--out", str(tmp_path / "r2")])
    assert rc == 2 and "scene files named by the episodes are missing" in capsys.readouterr().err
    # a corrupt episode file
    bad = tmp_path / "bad.json.gz"
    bad.write_bytes(b"\x1f\x8b garbage")
    rc = main(["--mapper", "oracle", "--episodes", str(bad), "--out", str(tmp_path / "r3")])
    assert rc == 2 and "not a valid (gzip) JSON episode file" in capsys.readouterr().err
    # a start off the navigable floor: that episode is an error row, the others run
    content = next((root / "datasets/pointnav/scans/v1/val/content").glob("*.json.gz"))
    doc = json.loads(gzip.decompress(content.read_bytes()))
    doc["episodes"][0]["start_position"][1] += 1.2  # 1.2 m above its floor: no storey there
    doc["episodes"][1]["start_position"][0] += 100.0  # far outside the building
    split = tmp_path / "edited" / "val"
    (split / "content").mkdir(parents=True)
    (split / "val.json.gz").write_bytes(gzip.compress(b'{"episodes": []}'))
    (split / "content" / content.name).write_bytes(gzip.compress(json.dumps(doc).encode()))
    out4 = tmp_path / "r4"
    rc = main(["--mapper", "oracle", "--no-follower", "--episodes", str(split / "val.json.gz"),
               "--scenes-dir", scenes, "--out", str(out4)])
    assert rc == 0
    recs = {r["episode_id"]: r for r in map(json.loads, (out4 / "episodes_oracle.jsonl").open())}
    ids = [f"{content.name[:-8]}/{e['episode_id']}" for e in doc["episodes"]]
    assert "no floor found at the start height" in recs[ids[0]]["error"]
    assert "is not navigable" in recs[ids[1]]["error"]
    assert all(recs[i]["error"] is None for i in ids[2:]) and len(recs) == len(ids)
