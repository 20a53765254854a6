"""The map-PPO agent in the real env (issue 35): a mapper's local maps registered into
:class:`agents.map_memory.MapMemory` exactly as ``IndoMapNav-v0`` registers the ground truth,
and the PPO policy trained there (``python -m experiments.train_map_ppo``) choosing forward /
left / right on the crops; STOP by the navigator's rule (:func:`agents.e2e.rule_action`).

It reads the same observation keys as the navigator: its mapper's, ``pose`` (the pose
sensor: odometry under noise) and ``pointgoal_with_gps_compass``."""

from __future__ import annotations

from pathlib import Path

import numpy as np

from agents.e2e import rule_action
from agents.global_map import probs_to_channels
from agents.map_errors import WEIGHTS_DIR
from agents.map_memory import CHANNELS, MapMemory
from agents.mappers import Mapper

SHIPPED_MAP_PPO = WEIGHTS_DIR / "map_ppo.pt"


def load_map_policy(path: str | Path | None = None):
    """The shipped (or given) map-PPO policy: an SB3 ``MultiInputActorCriticPolicy`` file
    written by ``train_map_ppo --ship``, or a training checkpoint ``.zip``."""
    p = Path(path) if path is not None else SHIPPED_MAP_PPO
    if not p.exists():
        raise FileNotFoundError(f"map-PPO policy {p} does not exist; train it with `python -m "
                                "experiments.train_map_ppo --ship`")
    try:
        if p.suffix == ".zip":
            from stable_baselines3 import PPO

            return PPO.load(p, device="cpu").policy
        from stable_baselines3.common.policies import MultiInputActorCriticPolicy

        return MultiInputActorCriticPolicy.load(p, device="cpu")
    except Exception as e:
        raise ValueError(f"{p} is not a map-PPO policy ({e}); retrain it with `python -m "
                         "experiments.train_map_ppo --ship`") from e


class MapPPOAgent:
    """``reset(seed)`` / ``act(observation)``. Actions are sampled from the policy with a
    generator seeded per episode, or its most likely action with ``deterministic=True``."""

    def __init__(self, mapper: Mapper, path: str | Path | None = None,
                 deterministic: bool = False, seed: int = 0, forward_step: float = 0.25) -> None:
        self.mapper, self.policy = mapper, load_map_policy(path)
        self.name = f"{mapper.name}@map_ppo"
        channels = self.policy.observation_space["map_fine"].shape[0]
        self.memory = MapMemory(forward_step=forward_step,
                                goal_field=channels == len(CHANNELS) + 1)
        self.deterministic = bool(deterministic)
        self.rng = np.random.default_rng(seed)
        self._last: int | None = None

    def reset(self, seed: int | None = None) -> None:
        self.memory.reset()
        self._last = None
        if seed is not None:
            self.rng = np.random.default_rng(seed)

    def action_probabilities(self, obs: dict[str, np.ndarray]) -> np.ndarray:
        """(3,) the policy's distribution over forward / left / right."""
        import torch

        tensor, _ = self.policy.obs_to_tensor(obs)
        with torch.no_grad():
            dist = self.policy.get_distribution(tensor)
        return dist.distribution.probs[0].cpu().numpy().astype(np.float64)

    def act(self, observation: dict[str, np.ndarray]) -> int:
        channels = probs_to_channels(self.mapper.predict(observation))
        self.memory.update(channels, observation["pose"], self._last)
        goal = observation["pointgoal_with_gps_compass"]
        obs = self.memory.observation(goal)
        probs = self.action_probabilities(obs)
        motion = int(probs.argmax()) if self.deterministic else int(
            self.rng.choice(len(probs), p=probs / probs.sum()))
        self._last = rule_action(goal, motion)
        return self._last
