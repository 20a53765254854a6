"""World statistics: the narrowest passage measured on a known corridor, and the script end
to end on two houses of each world."""

from __future__ import annotations

import json
from types import SimpleNamespace

import numpy as np
import pytest
from PIL import Image

from experiments.world_stats import clearance_field, narrowest_passage
from pointnav_env.conventions import GridSpec


def _corridor_bundle(width_m: float, pinch_m: float | None = None):
    """A 6 m x 2 m free floor with walls leaving a corridor of ``width_m`` along y = 1,
    optionally pinched to ``pinch_m`` for 0.4 m around x = 3; 2.5 cm cells."""
    grid = GridSpec(x_min=0.0, y_max=2.0, resolution=0.025, shape=(80, 240))
    xy = grid.cell_to_world(np.indices(grid.shape).reshape(2, -1).T).reshape(*grid.shape, 2)
    half = np.full(grid.shape, width_m / 2)
    if pinch_m is not None:
        half[np.abs(xy[..., 0] - 3.0) < 0.2] = pinch_m / 2
    free = np.abs(xy[..., 1] - 1.0) < half
    return SimpleNamespace(fine=SimpleNamespace(free=free, grid=grid))


@pytest.mark.parametrize("width, pinch, expected", [(0.8, None, 0.8), (1.2, 0.5, 0.5)])
def test_narrowest_passage_of_a_corridor(width, pinch, expected):
    clearance, grid = clearance_field(_corridor_bundle(width, pinch))
    a, b = np.array([0.5, 1.0]), np.array([5.5, 1.0])
    assert narrowest_passage(a, b, clearance, grid) == pytest.approx(expected, abs=0.06)
    shut, grid = clearance_field(_corridor_bundle(width, 0.0))
    assert np.isnan(narrowest_passage(a, b, shut, grid))


def test_world_stats_end_to_end(tmp_path):
    from experiments.world_stats import main

    main(["--houses", "2", "--per-difficulty", "1", "--frames", "1", "--catalog", "none",
          "--out", str(tmp_path)])
    doc = json.loads((tmp_path / "stats.json").read_text())
    v1, v2 = doc["summary"]["v1"], doc["summary"]["v2"]
    assert v1["houses"] == v2["houses"] == 2 and v1["episodes"] == v2["episodes"] == 3
    for s in (v1, v2):
        assert 0 < s["occupied_share"] < 0.6 and 1.0 <= s["geodesic_ratio_median"] < 5
    assert v2["obstacles_per_10m2"] > v1["obstacles_per_10m2"]  # clutter, leaves, corners
    ids = {r["scene_id"] for r in doc["rows"]["v2"]["houses"]}
    assert ids == {"house_v2/0", "house_v2/1"}
    colours = Image.open(tmp_path / "worlds.png").convert("RGB").getcolors(1 << 20)
    assert colours is None or len(colours) >= 32  # a drawn figure, not a blank
    assert "code_version" in doc["provenance"]


def test_transfer_probe_scores_the_oracle_as_perfect(tmp_path):
    """The oracle mapper returns the truth one-hot: IoU 1 and calibration error 0."""
    from experiments.transfer_probe import main

    main(["--worlds", "v2", "--houses", "1", "--frames", "3", "--mapper", "oracle",
          "--out", str(tmp_path)])
    row = json.loads((tmp_path / "probe.json").read_text())["rows"]["v2"]["oracle"]
    assert row["iou_mean"] == pytest.approx(1.0) and row["ece_mean"] == pytest.approx(0.0, abs=1e-9)
    assert (tmp_path / "probe.png").exists()
