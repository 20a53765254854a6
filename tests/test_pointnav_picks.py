"""`python -m experiments.pointnav_picks`: the pick rules, and replays that reproduce a
noisy run's records."""

from __future__ import annotations

import json

import pytest

from experiments import pointnav, pointnav_picks


def _rec(eid, geo, success, error=None):
    return {"episode_id": eid, "geodesic_distance": geo, "success": success, "error": error}


def test_pick_takes_the_hardest_success_and_the_easiest_failure():
    records = [_rec("a", 2.0, 1.0), _rec("b", 7.5, 1.0), _rec("c", 7.5, 0.0),
               _rec("d", 1.2, 0.0, error="RuntimeError: x"), _rec("e", 3.0, 0.0),
               _rec("f", 3.0, 0.0), _rec("g", 6.0, 1.0)]
    got = pointnav_picks.pick(records)
    assert got["success"]["episode_id"] == "b"
    assert got["failure"]["episode_id"] == "e"  # d is an error, not a failure; e < f by id
    assert pointnav_picks.pick([_rec("a", 2.0, 1.0)]).keys() == {"success"}


def test_picks_name_a_folder_that_is_not_a_run(tmp_path, capsys):
    assert pointnav_picks.main(["--results", str(tmp_path)]) == 2
    assert "experiments.pointnav" in capsys.readouterr().err


@pytest.mark.slow
def test_picked_replays_reproduce_a_noisy_run(tmp_path):
    out = tmp_path / "pn"
    assert pointnav.main(["--mapper", "oracle", "--episodes-per-difficulty", "1",
                          "--num-scenes", "2", "--max-steps", "40", "--noise", "1.0",
                          "--no-follower", "--out", str(out)]) == 0
    assert pointnav_picks.main(["--results", str(out)]) == 0
    picks = json.loads((out / "picked" / "picks.json").read_text())["picks"]
    assert picks and all(p["reproduced"] for p in picks)
    for p in picks:
        assert (out / "picked" / f"oracle_{p['kind']}" / "episode.gif").stat().st_size > 1000
    # --agent replays that agent again and keeps the other agents' picks
    path = out / "picked" / "picks.json"
    blob = json.loads(path.read_text())
    path.write_text(json.dumps({**blob, "picks": [*blob["picks"], {"agent": "other"}]}))
    assert pointnav_picks.main(["--results", str(out), "--agent", "oracle"]) == 0
    again = json.loads(path.read_text())["picks"]
    assert [p["agent"] for p in again].count("other") == 1 and len(again) == len(picks) + 1


def test_gifs_keep_every_frame_with_a_small_palette(tmp_path):
    import numpy as np
    from PIL import Image, ImageSequence

    from experiments.pointnav_video import save_gif

    rng = np.random.default_rng(0)
    frames = [rng.integers(0, 256, (24, 36, 3), dtype=np.uint8) for _ in range(4)]
    im = Image.open(save_gif(tmp_path / "a.gif", frames, colours=16))
    got = [f.convert("RGB") for f in ImageSequence.Iterator(im)]
    assert len(got) == 4 and got[0].size == (36, 24)
    assert all(len(f.getcolors(256) or []) <= 16 for f in got)
