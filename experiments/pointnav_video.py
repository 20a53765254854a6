"""GIFs of PointNav episodes: RGB | predicted local map | global map with path and goal."""

from __future__ import annotations

from pathlib import Path
from typing import Any

import cv2
import numpy as np
from PIL import Image

from pointnav_env.episodes import PointNavEpisode

PANEL = 192
CROP_M = 12.0  # metres of global map shown around the agent
COLOURS = {"unknown": (200, 200, 200), "occupied": (60, 60, 60), "free": (245, 245, 240),
           "visited": (150, 200, 255), "path": (30, 90, 230), "agent": (220, 30, 30),
           "goal": (20, 170, 40), "collision": (230, 140, 0)}


def classes_image(probs: np.ndarray | None) -> np.ndarray:
    """(3, H, W) probabilities -> (PANEL, PANEL, 3) uint8 picture of the argmax classes."""
    out = np.full((128, 128, 3), COLOURS["unknown"], np.uint8)
    if probs is not None:
        c = probs.argmax(0)
        out[c == 1] = COLOURS["occupied"]
        out[c == 2] = COLOURS["free"]
    return cv2.resize(out, (PANEL, PANEL), interpolation=cv2.INTER_NEAREST)


def global_image(state: Any, grid: Any) -> np.ndarray:
    """The global map around the agent (CROP_M metres), with the visited cells, collision
    cells, the last path, the agent and the goal."""
    if state is None or state.pose is None:
        return np.full((PANEL, PANEL, 3), COLOURS["unknown"], np.uint8)
    half = int(CROP_M / 2 / grid.resolution)
    r, c = grid.world_to_cell(state.pose[:2])
    r0, c0 = r - half, c - half
    sl = (slice(max(r0, 0), r + half), slice(max(c0, 0), c + half))
    img = np.full((2 * half, 2 * half, 3), COLOURS["unknown"], np.uint8)
    occ, exp = state.global_map[0][sl], state.global_map[1][sl]
    view = img[sl[0].start - r0: sl[0].start - r0 + occ.shape[0],
               sl[1].start - c0: sl[1].start - c0 + occ.shape[1]]
    view[(exp > 0.6) & (occ <= 0.6)] = COLOURS["free"]
    view[state.visited[sl]] = COLOURS["visited"]
    view[(exp > 0.6) & (occ > 0.6)] = COLOURS["occupied"]
    view[state.collisions[sl]] = COLOURS["collision"]
    scale = PANEL / (2 * half)
    img = cv2.resize(img, (PANEL, PANEL), interpolation=cv2.INTER_NEAREST)

    def px(rc: np.ndarray) -> tuple[int, int]:
        return int((rc[1] - c0 + 0.5) * scale), int((rc[0] - r0 + 0.5) * scale)

    if state.path is not None and len(state.path) > 1:
        pts = np.array([px(p) for p in state.path], np.int32)
        cv2.polylines(img, [pts], False, COLOURS["path"], 1)
    if state.goal_xy is not None:
        cv2.circle(img, px(grid.world_to_cell(state.goal_xy)), 4, COLOURS["goal"], -1)
    cv2.circle(img, px(np.array([r, c])), 3, COLOURS["agent"], -1)
    yaw = float(state.pose[2])
    tip = np.array([r, c]) + np.array([-np.sin(yaw), np.cos(yaw)]) * 8 / scale
    cv2.line(img, px(np.array([r, c])), px(tip), COLOURS["agent"], 1)
    return img


class EpisodeRecorder:
    """Collects one frame per step; :meth:`save` writes the GIF."""

    def __init__(self, episode: PointNavEpisode, every: int = 1) -> None:
        self.episode, self.every, self.frames = episode, every, []

    def add(self, observation: dict[str, np.ndarray], agent: Any, env: Any) -> None:
        rgb = cv2.resize(np.asarray(observation["rgb"]), (PANEL, PANEL),
                         interpolation=cv2.INTER_AREA)
        state = getattr(agent, "state", None)
        local = classes_image(None if state is None else state.last_local_map)
        glob = global_image(state, getattr(agent, "grid", None))
        self.frames.append(np.concatenate([rgb, local, glob], 1))

    def save(self, path: Path) -> Path:
        path.parent.mkdir(parents=True, exist_ok=True)
        frames = self.frames[::self.every] or [np.zeros((PANEL, 3 * PANEL, 3), np.uint8)]
        save_gif(path, frames)
        return path


def save_gif(path: Path, frames: list[np.ndarray], seconds_per_frame: float = 0.12,
             colours: int = 64) -> Path:
    """Write RGB frames (H, W, 3) uint8 as a looping GIF, each frame reduced to ``colours``
    colours (median cut; the maps use a handful, the camera view the rest) and the file
    optimised by Pillow: about a third of a 256-colour GIF's size."""
    images = [Image.fromarray(np.ascontiguousarray(f)).quantize(
        colors=colours, method=Image.Quantize.MEDIANCUT) for f in frames]
    images[0].save(path, save_all=True, append_images=images[1:], optimize=True,
                   duration=int(round(1000 * seconds_per_frame)), loop=0)
    return path
