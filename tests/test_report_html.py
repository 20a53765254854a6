"""The PointNav run's HTML report: recorded paths and maps against the env's own measures,
the page's data against hand computation, and (slow) the page in headless Chromium: the
numbers shown equal pointnav.json and clicking an episode draws its trajectories."""

from __future__ import annotations

import json
import os
from pathlib import Path

import cv2
import numpy as np
import pytest

from experiments import pointnav
from experiments.report_html import REPORT, build, read_run, to_image
from experiments.report_maps import map_key
from pointnav_env.env_render import COLORS

ARTIFACTS = Path(os.environ.get("TEST_ARTIFACTS", "test-artifacts"))


@pytest.fixture(scope="module")
def run_dir(tmp_path_factory) -> Path:
    out = tmp_path_factory.mktemp("report") / "pn"
    assert pointnav.main(["--mapper", "oracle", "--episodes-per-difficulty", "1",
                          "--num-scenes", "1", "--max-steps", "40", "--out", str(out)]) == 0
    return out


def _records(run: Path, agent: str) -> list[dict]:
    return [json.loads(x) for x in (run / f"episodes_{agent}.jsonl").read_text().splitlines()]


def test_recorded_paths_follow_the_env_and_lie_on_the_saved_map(run_dir):
    maps = {p.stem: json.loads(p.read_text()) for p in (run_dir / "maps").glob("*.json")}
    for rec in _records(run_dir, "oracle") + _records(run_dir, "follower"):
        path = np.asarray(rec["path"])
        assert len(path) == rec["steps"] + 1
        seg = np.linalg.norm(np.diff(path, axis=0), axis=1)
        assert seg.max() <= 0.25 + 0.015                      # one forward step at most
        assert abs(seg.sum() - rec["path_length"]) <= 0.015 * rec["steps"] + 1e-9
        assert all(0 < i <= rec["steps"] for i in rec["collided_steps"])
        key = map_key(rec["scene_id"], rec["storey"])
        meta = maps[key]
        img = cv2.cvtColor(cv2.imread(str(run_dir / "maps" / f"{key}.png")), cv2.COLOR_BGR2RGB)
        assert img.shape[:2] == (meta["height"], meta["width"])
        u, v = np.floor(to_image(path[:1].tolist(), meta)[0]).astype(int)
        pixel = img[v, u].astype(float)
        near = np.abs(pixel - COLORS["navigable"]).max()
        assert near < np.abs(pixel - COLORS["obstacle"]).max() and near < 40


def test_the_run_writes_its_report_with_every_episode(run_dir):
    page = (run_dir / REPORT).read_text()
    blob = page.split("<script id='data' type='application/json'>", 1)[1].split("</script>")[0]
    data = json.loads(blob.replace("<\\/", "</"))
    assert [a["key"] for a in data["agents"]] == ["follower", "oracle"]
    assert len(data["episodes"]) == 3 and all(e["map"] in data["maps"] for e in data["episodes"])
    for ep in data["episodes"]:
        rec = next(r for r in _records(run_dir, "oracle") if r["episode_id"] == ep["id"])
        assert ep["agents"]["oracle"]["spl"] == rec["spl"]
        assert len(ep["agents"]["oracle"]["path"]) == rec["steps"] + 1
    assert "http://" not in page.replace("http://www.w3.org/2000/svg", "")  # nothing fetched


def test_image_coordinates_and_entries_by_hand(tmp_path):
    m = {"world_to_image": [[10.0, 0.0, 5.0], [0.0, -10.0, 50.0]], "width": 60, "height": 60}
    assert to_image([[1.0, 2.0], [0.5, 0.0]], m) == [[15.0, 30.0], [10.0, 50.0]]
    run = tmp_path / "hand"
    (run / "maps").mkdir(parents=True)
    key = map_key("house/7", 0)
    ok, png = cv2.imencode(".png", np.zeros((60, 60, 3), np.uint8))
    (run / "maps" / f"{key}.png").write_bytes(png.tobytes())
    (run / "maps" / f"{key}.json").write_text(json.dumps({"scene_id": "house/7", "storey": 0,
                                                          **m}))
    rec = {"agent": "oracle", "episode_id": "3", "scene_id": "house/7", "storey": 0,
           "difficulty": "easy", "geodesic_distance": 1.0, "success": 1.0, "spl": 0.5,
           "steps": 2, "collisions": 1, "path": [[0, 0], [0.25, 0], [0.25, 0]],
           "collided_steps": [2], "goal": [1.0, 1.0]}
    (run / "episodes_oracle.jsonl").write_text(json.dumps(rec) + "\n")
    (run / "pointnav.json").write_text(json.dumps({"rows": [], "paired": []}))
    page = build([run])
    data = json.loads(page.split("type='application/json'>", 1)[1].split("</script>")[0])
    ep = data["episodes"][0]
    assert ep["start"] == [5.0, 50.0] and ep["goal"] == [15.0, 40.0]
    assert ep["agents"]["oracle"]["path"] == [[5.0, 50.0], [7.5, 50.0], [7.5, 50.0]]
    assert ep["agents"]["oracle"]["hits"] == [[7.5, 50.0]]
    with pytest.raises(FileNotFoundError, match="pointnav.json"):
        read_run(tmp_path / "nothing")


@pytest.mark.slow
def test_the_report_in_headless_chromium(run_dir):
    from chromium_pipe import Browser, find_chromium, install_chromium

    binary = find_chromium() or install_chromium()
    if binary is None:
        pytest.skip("no Chromium here and it cannot be installed (apt-get as root needed)")
    summary = json.loads((run_dir / "pointnav.json").read_text())
    browser = Browser(binary)
    try:
        browser.open((run_dir / REPORT).resolve().as_uri())
        shown = browser.evaluate("[...document.querySelectorAll('table.table63 tbody tr')]"
                                 ".map(r => [...r.children].map(c => c.textContent))")
        want = [[r["difficulty"], r["agent"], r["success_ci"], r["spl_ci"], str(r["episodes"])]
                for r in summary["rows"]]
        assert [[c[0], c[1], c[2], c[3], c[7]] for c in shown] == want
        bars = browser.evaluate("[...document.querySelectorAll('svg.chart rect')].map(b => "
                                "[b.closest('svg').dataset.metric, b.dataset.agent, "
                                "b.dataset.difficulty, +b.dataset.value])")
        by_row = {(r["key"], r["difficulty"]): r for r in summary["rows"]}
        assert len(bars) == 2 * len(by_row)
        for metric, agent, diff, value in bars:
            assert value == pytest.approx(by_row[(agent, diff)][metric], abs=1e-4)
        assert browser.evaluate("document.querySelectorAll('#episodes tbody tr').length") == 3
        browser.evaluate("document.querySelector('#episodes tbody tr').scrollIntoView()")
        row = browser.evaluate("(() => {const r = document.querySelector('#episodes tbody tr');"
                               " const b = r.getBoundingClientRect();"
                               " return [r.dataset.ep, b.x + 20, b.y + b.height / 2];})()")
        browser.click(row[1], row[2])
        assert browser.evaluate("document.getElementById('trajectory').dataset.ep") == row[0]
        agents = browser.evaluate("[...document.querySelectorAll('#trajectory-svg polyline')]"
                                  ".map(p => p.dataset.agent)")
        assert sorted(agents) == ["follower", "oracle"]
        assert browser.evaluate("document.querySelector('#trajectory-svg image')"
                                ".href.baseVal.startsWith('data:image/png;base64,')")
        browser.evaluate("document.getElementById('browse').scrollIntoView()")
        browser.screenshot(ARTIFACTS / "report_episode.png")
        browser.evaluate("(() => {const f = document.getElementById('filter');"
                         " f.value = 'no such scene'; f.dispatchEvent(new Event('input'));})()")
        assert browser.evaluate("document.querySelectorAll('#episodes tbody tr').length") == 0
    finally:
        browser.close()
