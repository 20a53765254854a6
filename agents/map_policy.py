"""The map-PPO policy's network: what it makes of ``IndoMapNav-v0``'s observation
(:mod:`agents.map_memory`), as a Stable-Baselines3 features extractor.

Each map crop (5, 64, 64) uint8 goes through its own small CNN (a 4 x 4 convolution of
stride 4, one weight set per 0.2 m patch at the fine scale, then two 3 x 3 of stride 2 down to
4 x 4 x 64, then a 128-unit layer; 2-4x cheaper to train than four stride-2 layers from full
resolution, which made PPO's update most of a step's cost): a few hundred thousand weights
in all, so that a policy checkpoint stays small enough to commit and resume across
machines. The goal becomes [min(d, 10) / 10, log(1 + d) / 3, cos, sin] of its distance d (m)
and bearing, and the previous action stays one-hot. SB3's policy / value MLPs sit on top.
"""

from __future__ import annotations

import gymnasium as gym
import torch
from stable_baselines3.common.torch_layers import BaseFeaturesExtractor
from torch import nn

MAP_KEYS = ("map_fine", "map_coarse")
MAP_FEATURES = 128
GOAL_FEATURES = 4


def map_cnn(channels: int, out: int = MAP_FEATURES) -> nn.Sequential:
    """(B, channels, 64, 64) float in [0, 1] -> (B, out)."""
    return nn.Sequential(
        nn.Conv2d(channels, 32, 4, stride=4), nn.ReLU(),              # 16 x 16
        nn.Conv2d(32, 32, 3, stride=2, padding=1), nn.ReLU(),         # 8 x 8
        nn.Conv2d(32, 64, 3, stride=2, padding=1), nn.ReLU(),         # 4 x 4
        nn.Flatten(), nn.Linear(64 * 4 * 4, out), nn.ReLU())


def goal_features(goal: torch.Tensor) -> torch.Tensor:
    """(B, 3) [distance m, cos, sin] -> (B, 4) [min(d, 10) / 10, log1p(d) / 3, cos, sin]."""
    d = goal[:, :1].clamp(min=0.0)
    return torch.cat([d.clamp(max=10.0) / 10.0, torch.log1p(d) / 3.0, goal[:, 1:3]], dim=1)


class MapFeatures(BaseFeaturesExtractor):
    """Features of ``IndoMapNav-v0``'s Dict observation: both map CNNs, the goal features
    and the previous action, concatenated."""

    def __init__(self, observation_space: gym.spaces.Dict) -> None:
        channels = observation_space["map_fine"].shape[0]
        actions = observation_space["prev_action"].shape[0]
        super().__init__(observation_space, 2 * MAP_FEATURES + GOAL_FEATURES + actions)
        self.cnns = nn.ModuleDict({k: map_cnn(channels) for k in MAP_KEYS})

    def forward(self, obs: dict[str, torch.Tensor]) -> torch.Tensor:
        # SB3 hands Box uint8 image spaces over already scaled to [0, 1]
        maps = [self.cnns[k](obs[k].float()) for k in MAP_KEYS]
        return torch.cat([*maps, goal_features(obs["goal"]), obs["prev_action"]], dim=1)
