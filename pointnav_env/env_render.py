"""The env's ``rgb_array`` picture: the agent's RGB view beside a top-down map with the
agent and its heading, the goal, the shortest path and the trajectory so far."""

from __future__ import annotations

import math

import cv2
import numpy as np

from pointnav_env.navmap import NavMap

COLORS = {"navigable": (235, 238, 230), "free": (205, 205, 200), "obstacle": (90, 90, 95),
          "outside": (255, 255, 255), "path": (40, 170, 60), "trajectory": (40, 90, 230),
          "goal": (220, 40, 40), "agent": (250, 150, 0)}


def topdown_image(navmap: NavMap) -> np.ndarray:
    """(rows, cols, 3) uint8 picture of the navigability map."""
    td = navmap.topdown
    img = np.empty((*navmap.grid.shape, 3), np.uint8)
    img[:] = COLORS["outside"]
    img[td.floor] = COLORS["free"]
    img[navmap.navigable] = COLORS["navigable"]
    img[td.obstacle] = COLORS["obstacle"]
    return img


def _px(navmap: NavMap, xy: np.ndarray, scale: float) -> np.ndarray:
    A = navmap.grid.world_to_pixel_matrix()
    p = np.asarray(xy, float).reshape(-1, 2) @ A[:, :2].T + A[:, 2]
    return np.round((p + 0.5) * scale - 0.5).astype(np.int32)


def compose_frame(rgb: np.ndarray, navmap: NavMap, base: np.ndarray,
                  agent: tuple[float, float, float],
                  goal_xy, path: np.ndarray | None, trajectory: list, height: int = 256
                  ) -> np.ndarray:
    """RGB view (resized to ``height``) | top-down map of the same height, uint8."""
    scale = height / base.shape[0]
    top = cv2.resize(base, (max(1, int(round(base.shape[1] * scale))), height),
                     interpolation=cv2.INTER_NEAREST)
    if path is not None and len(path) > 1:
        cv2.polylines(top, [_px(navmap, path, scale)], False, COLORS["path"], 2, cv2.LINE_AA)
    if len(trajectory) > 1:
        cv2.polylines(top, [_px(navmap, np.array(trajectory), scale)], False,
                      COLORS["trajectory"], 2, cv2.LINE_AA)
    g = _px(navmap, np.asarray(goal_xy)[:2], scale)[0]
    cv2.circle(top, tuple(int(v) for v in g), max(3, int(0.2 / navmap.grid.resolution * scale)),
               COLORS["goal"], -1, cv2.LINE_AA)
    x, y, yaw = agent
    a = _px(navmap, np.array([x, y]), scale)[0]
    tip = _px(navmap, np.array([x + 0.5 * math.cos(yaw), y + 0.5 * math.sin(yaw)]), scale)[0]
    cv2.circle(top, tuple(int(v) for v in a), max(3, int(0.15 / navmap.grid.resolution * scale)),
               COLORS["agent"], -1, cv2.LINE_AA)
    cv2.line(top, tuple(int(v) for v in a), tuple(int(v) for v in tip), COLORS["agent"], 2,
             cv2.LINE_AA)
    view = cv2.resize(rgb, (int(round(rgb.shape[1] * height / rgb.shape[0])), height),
                      interpolation=cv2.INTER_LINEAR)
    return np.concatenate([view, top], axis=1)
