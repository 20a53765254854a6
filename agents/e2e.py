"""The end-to-end PPO baseline as an agent: a Stable-Baselines3 policy on RGB +
``pointgoal_with_gps_compass`` (``python -m experiments.train_e2e``).

The policy chooses among the three motions (forward, left, right); STOP is called by the
navigator's rule instead, when the goal sensor reads less than ``stop_distance`` (0.15 m).
With STOP among its actions, PPO within a CPU budget collapses to stopping at once: an
untrained agent rarely reaches a goal, so ending the episode at the first step (reward
-0.01) beats wandering (measured: mean episode length 1.0 after 20 k steps). The rule is the
one every modular agent in the table uses, so the comparison stays fair; a policy trained with
all four actions (``--stop-action policy``) is still evaluated as it is."""

from __future__ import annotations

from pathlib import Path
from typing import Any

import cv2
import gymnasium as gym
import numpy as np
from gymnasium import spaces

from agents.learned_policy import WEIGHTS
from agents.navigator import NavigatorConfig
from pointnav_env.measures import STOP
from pointnav_env.waypoint_env import TO_POINTNAV

#: policy action (0 forward, 1 left, 2 right) -> PointNav action: the waypoint env's table
MOTIONS = TO_POINTNAV
STOP_DISTANCE = NavigatorConfig.stop_distance


def rule_action(pointgoal: np.ndarray, motion: int, stop_distance: float = STOP_DISTANCE) -> int:
    """STOP when the goal sensor's distance is below ``stop_distance`` (m), else the PointNav
    action of the policy's ``motion``."""
    return STOP if float(pointgoal[0]) < stop_distance else MOTIONS[int(motion)]


class AutoStop(gym.Wrapper):
    """``IndoPointNav-v0`` for a policy over the three motions: each step's STOP is decided by
    :func:`rule_action` from the observation the policy acted on."""

    def __init__(self, env: gym.Env, stop_distance: float = STOP_DISTANCE,
                 goal_key: str = "pointgoal_with_gps_compass") -> None:
        super().__init__(env)
        self.action_space = spaces.Discrete(len(MOTIONS))
        self.stop_distance = float(stop_distance)
        self.goal_key = goal_key  # an observation whose first entry is the goal distance (m)
        self._goal: np.ndarray | None = None

    def reset(self, **kwargs: Any):
        obs, info = self.env.reset(**kwargs)
        self._goal = obs[self.goal_key]
        return obs, info

    def step(self, action):
        if self._goal is None:
            raise RuntimeError("call reset() before step()")
        obs, reward, term, trunc, info = self.env.step(
            rule_action(self._goal, int(action), self.stop_distance))
        self._goal = obs[self.goal_key]
        return obs, reward, term, trunc, info

SHIPPED_E2E = WEIGHTS / "e2e_ppo.zip"
OBS_KEYS = ("rgb", "pointgoal_with_gps_compass")


class EndToEndAgent:
    """``act(observation)`` with the PPO policy. Actions are sampled from the policy's
    distribution with a generator seeded by ``seed`` (as habitat-baselines evaluates its PPO
    agents), or its most likely action with ``deterministic=True``. An RGB frame of another
    size than the policy was trained on is resized to it (area interpolation), so the
    policy can be evaluated beside mappers that see larger frames."""

    name = "ppo"

    def __init__(self, path: str | Path | None = None, deterministic: bool = False,
                 seed: int = 0) -> None:
        from stable_baselines3 import PPO

        p = Path(path) if path is not None else SHIPPED_E2E
        if not p.exists():
            raise FileNotFoundError(f"end-to-end policy {p} does not exist; train it with "
                                    "`python -m experiments.train_e2e --ship`")
        try:
            self.model = PPO.load(p, device="cpu")
        except Exception as e:
            raise ValueError(f"{p} is not a Stable-Baselines3 PPO policy ({e}); retrain it "
                             "with `python -m experiments.train_e2e --ship`") from e
        space = self.model.observation_space
        missing = [k for k in OBS_KEYS if k not in getattr(space, "spaces", {})]
        if missing:
            raise ValueError(f"{p} was not trained on {OBS_KEYS} (missing {missing}); it is "
                             "not an end-to-end PointNav policy")
        shape = space["rgb"].shape  # SB3 stores images channel-first: (3, H, W)
        self.rgb_hw = tuple(shape[1:]) if shape[0] == 3 else tuple(shape[:2])
        self.auto_stop = self.model.action_space.n == len(MOTIONS)
        self.deterministic = bool(deterministic)
        self.rng = np.random.default_rng(seed)

    def reset(self, seed: int | None = None) -> None:
        if seed is not None:  # the sampled actions of this episode
            self.rng = np.random.default_rng(seed)

    def action_probabilities(self, obs: dict[str, np.ndarray]) -> np.ndarray:
        """(n_actions,) the policy's action distribution for one observation."""
        import torch

        tensor, _ = self.model.policy.obs_to_tensor(obs)
        with torch.no_grad():
            dist = self.model.policy.get_distribution(tensor)
        return dist.distribution.probs[0].cpu().numpy().astype(np.float64)

    def act(self, observation: dict[str, np.ndarray]) -> int:
        obs = {k: observation[k] for k in OBS_KEYS}
        if obs["rgb"].shape[:2] != self.rgb_hw:
            h, w = self.rgb_hw
            obs["rgb"] = cv2.resize(obs["rgb"], (w, h), interpolation=cv2.INTER_AREA)
        if self.deterministic:
            action, _ = self.model.predict(obs, deterministic=True)
        else:
            probs = self.action_probabilities(obs)
            action = self.rng.choice(len(probs), p=probs / probs.sum())
        if self.auto_stop:
            return rule_action(observation["pointgoal_with_gps_compass"], int(action))
        return int(action)
