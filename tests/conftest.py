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
def house3():
    from pointnav_env.scenes.house import generate_house

    return generate_house(3)


@pytest.fixture(scope="session")
def house3_navmap(house3):
    from pointnav_env.navmap import NavMap

    return NavMap.from_mesh(house3.combined_mesh(), floor_z=0.0)
