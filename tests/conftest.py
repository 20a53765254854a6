"""Shared fixtures: a few procedural houses built once per session (they are deterministic)."""

from __future__ import annotations

import os
from pathlib import Path

import pytest

os.environ.setdefault("PYOPENGL_PLATFORM", "egl")

SHARED = Path(__file__).resolve().parents[1].parent / "shared"
SIMPLE_ROOM = SHARED / "assets" / "simple_room.glb"


@pytest.fixture(scope="session")
def simple_room_path() -> Path:
    if not SIMPLE_ROOM.exists():
        pytest.fail(f"test asset missing: {SIMPLE_ROOM} (the shared/ folder beside the repo)")
    return SIMPLE_ROOM


@pytest.fixture(scope="session")
def walled_room_path(tmp_path_factory) -> Path:
    """A 10 m x 10 m room (walls all round) split by a wall from (6, 0) to (6, 7), as .glb."""
    import trimesh

    parts = [trimesh.creation.box(extents=[10, 10, 0.1])]
    parts[0].apply_translation([5, 5, -0.05])
    for ext, at in (([0.2, 7.0, 2.5], [6, 3.5, 1.25]), ([10, 0.2, 2.5], [5, -0.1, 1.25]),
                    ([10, 0.2, 2.5], [5, 10.1, 1.25]), ([0.2, 10, 2.5], [-0.1, 5, 1.25]),
                    ([0.2, 10, 2.5], [10.1, 5, 1.25])):
        b = trimesh.creation.box(extents=ext)
        b.apply_translation(at)
        parts.append(b)
    path = tmp_path_factory.mktemp("scenes") / "walled_room.glb"
    trimesh.Scene(parts).export(path)
    return path


@pytest.fixture(scope="session")
def house3():
    from pointnav_env.scenes.house import generate_house

    return generate_house(3)


@pytest.fixture(scope="session")
def house3_navmap(house3):
    from pointnav_env.navmap import NavMap

    return NavMap.from_mesh(house3.combined_mesh(), floor_z=0.0)


TOY_SPLITS = ("main/train", "main/val", "small/val", "large/val", "shifted/val", "nav/val")


def write_toy_layout_dataset(root: Path, frames: int = 8, houses: int = 2, size: int = 128) -> Path:
    """A learnable toy dataset in the on-disk ``indoscene-v1`` format, for training and table
    smoke tests (not the generator): frame ``k`` shows a bright floor band whose height sets
    how far the free area reaches; the amodal label is free up to that row with an occupied
    strip on the left, the visible label loses the far third of it."""
    import hashlib
    import json

    import numpy as np

    from indolayout.data import format as fmt

    def sha(p: Path) -> str:
        return hashlib.sha256(p.read_bytes()).hexdigest()

    for split in TOY_SPLITS:
        folder = root / split
        manifest_houses = {}
        for h in range(houses):
            seed = 100 * TOY_SPLITS.index(split) + h
            d = folder / fmt.house_dirname(seed)
            rows = []
            for k in range(frames):
                reach = 40 + 8 * ((k + h) % 8)          # rows of free space ahead
                rgb = np.full((size, size, 3), 60, np.uint8)
                rgb[size - size * reach // 128:, :] = (200, 190, 170)
                rgb[:, : size // 8] = (30, 30, 90)
                layout = np.zeros((128, 128), np.uint8)
                layout[128 - reach:] = 2
                layout[128 - reach:, :16] = 1
                visible = layout.copy()
                visible[128 - reach: 128 - reach + reach // 3] = 0
                fmt.write_frame(d, k, {"rgb": rgb, "depth": np.full((size, size), 1.5),
                                       "local_map": layout, "visible_map": visible})
                rows.append({"frame": k, "x": 0.1 * k, "y": 0.0, "yaw": 0.0, "step": k})
            fmt.write_poses(d, rows)
            fmt.write_house_json(d, {"scene_id": d.name, "seed": seed, "split": split,
                                     "num_frames": frames, "filter": {}, "coverage": 1.0,
                                     "licenses": []})
            manifest_houses[d.name] = {"num_frames": frames,
                                       "sha256_house_json": sha(d / "house.json")}
        (folder / "manifest.json").write_text(json.dumps({
            "format": fmt.FORMAT, "split": split, "config": {"toy": True}, "provenance": {},
            "houses": manifest_houses, "totals": {"houses": houses, "frames": houses * frames}}))
    return root


@pytest.fixture(scope="session")
def toy_layout_root(tmp_path_factory) -> Path:
    return write_toy_layout_dataset(tmp_path_factory.mktemp("toy_layout"))
