"""The top-down map of each scene (and storey) a PointNav run visited, saved once per run
folder so that :mod:`experiments.report_html` can draw trajectories over it.

``maps/<key>.png``: the navigability picture of :func:`pointnav_env.env_render.topdown_image`
scaled down to at most :data:`MAX_SIDE` pixels; ``maps/<key>.json``: the scene id, storey and
the 2 x 3 affine ``world_to_image`` from world [x, y, 1] (m) to image coordinates [u, v] in
pixels of the saved picture (pixel edges at integers: its top-left corner is (0, 0)).
"""

from __future__ import annotations

import hashlib
import json
from pathlib import Path
from typing import Any

import cv2
import numpy as np

from pointnav_env.provenance import write_atomic, write_json

MAX_SIDE = 320  # px


def map_key(scene_id: str, storey: int | None = 0) -> str:
    """File stem of a scene's map: readable and safe (``house-1000000-s0-<hash>``)."""
    digest = hashlib.sha256(f"{scene_id}#{storey or 0}".encode()).hexdigest()[:8]
    safe = "".join(c if c.isalnum() else "-" for c in scene_id)[-40:]
    return f"{safe}-s{storey or 0}-{digest}"


def save_scene_map(env: Any, scene_id: str, folder: Path) -> Path:
    """Save the map of the scene the env holds now (once: an existing file is kept)."""
    sim = env.unwrapped.sim
    storey = int(getattr(sim.bundle, "storey", 0) or 0)
    stem = folder / map_key(scene_id, storey)
    if stem.with_suffix(".json").exists():
        return stem.with_suffix(".json")
    from pointnav_env.env_render import topdown_image

    navmap = sim.bundle.navmap
    img = topdown_image(navmap)
    scale = min(1.0, MAX_SIDE / max(img.shape[:2]))
    size = (max(1, round(img.shape[1] * scale)), max(1, round(img.shape[0] * scale)))
    small = cv2.resize(img, size, interpolation=cv2.INTER_AREA)
    ok, png = cv2.imencode(".png", cv2.cvtColor(small, cv2.COLOR_RGB2BGR))
    if not ok:
        raise RuntimeError(f"could not encode the map of {scene_id} as PNG")
    sx, sy = size[0] / img.shape[1], size[1] / img.shape[0]
    a = navmap.grid.world_to_pixel_matrix()  # cell-centre pixels of the full grid
    world_to_image = np.array([[sx, 0.0], [0.0, sy]]) @ (a + np.array([[0, 0, 0.5], [0, 0, 0.5]]))
    write_atomic(stem.with_suffix(".png"), png.tobytes())
    return write_json(stem.with_suffix(".json"), {
        "scene_id": scene_id, "storey": storey, "width": size[0], "height": size[1],
        "world_to_image": world_to_image.tolist()})


def load_scene_maps(folder: Path) -> dict[str, dict[str, Any]]:
    """{map key: its JSON plus ``png`` (the picture's bytes)} of a run's ``maps/``."""
    maps = {}
    for meta in sorted(folder.glob("*.json")):
        info = json.loads(meta.read_text())
        png = meta.with_suffix(".png")
        if png.exists():
            maps[meta.stem] = {**info, "png": png.read_bytes()}
    return maps
