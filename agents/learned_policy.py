"""The learned local policy: a PPO policy (Stable-Baselines3) trained on the render-free
``IndoWaypoint-v0`` (``python -m experiments.train_local_policy``), acting in the navigator
on the same observation built from the navigator's own planning map."""

from __future__ import annotations

import json
from pathlib import Path
from typing import Any

import numpy as np

from agents.local_policy import PolicyContext
from pointnav_env.actions import previous_action_one_hot
from pointnav_env.waypoint_env import CROP, TO_POINTNAV, blocked_crop, goal_features

WEIGHTS = Path(__file__).resolve().parent / "weights"
SHIPPED = WEIGHTS / "local_policy.zip"


def load_policy_model(path: str | Path | None = None):
    """The SB3 PPO model of a local policy (the shipped one by default)."""
    from stable_baselines3 import PPO

    p = Path(path) if path is not None else SHIPPED
    if not p.exists():
        raise FileNotFoundError(f"local policy {p} does not exist; train it with `python -m "
                                "experiments.train_local_policy --ship` or use "
                                "--local-policy heuristic")
    try:
        return PPO.load(p, device="cpu")
    except Exception as e:
        raise ValueError(f"{p} is not a Stable-Baselines3 PPO policy ({e}); retrain it") from e


def shipped_info() -> dict[str, Any]:
    meta = WEIGHTS / "local_policy.json"
    return json.loads(meta.read_text()) if meta.exists() else {}


class LearnedLocalPolicy:
    """``act(pose, local_goal, context)`` with a PPO policy; ``context`` is the navigator's
    :class:`agents.local_policy.PolicyContext` (its blocked cells around the agent and the
    last action), the same inputs the waypoint env trains on."""

    def __init__(self, path: str | Path | None = None, deterministic: bool = True) -> None:
        self.model = load_policy_model(path)
        self.deterministic = deterministic

    def observation(self, pose: np.ndarray, local_goal: np.ndarray, context: PolicyContext
                    ) -> dict[str, np.ndarray]:
        blocked, sub = context.blocked_window(pose[:2], CROP)
        prev = previous_action_one_hot(context.last_action)
        return {"map": blocked_crop(blocked, sub, tuple(float(v) for v in pose)),
                "goal": goal_features(tuple(float(v) for v in pose), local_goal),
                "prev_action": prev}

    def act(self, pose: np.ndarray, local_goal: np.ndarray, context: PolicyContext) -> int:
        action, _ = self.model.predict(self.observation(pose, local_goal, context),
                                       deterministic=self.deterministic)
        return TO_POINTNAV[int(action)]
