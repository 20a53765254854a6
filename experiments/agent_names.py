"""The agent names of ``experiments.pointnav``, written and parsed here only.

    follower                 the shortest-path follower (the upper bound)
    ppo                      the end-to-end PPO baseline
    <mapper>[@<policy>]      the navigator with a mapper (a registry name or a checkpoint
                             ``.pt``) and a local policy: ``heuristic`` (the default, written
                             without a suffix) or ``learned``
    <mapper>@map_ppo         the map-PPO policy (agents.map_ppo) on that mapper's maps instead
                             of the navigator's A* and local policy
"""

from __future__ import annotations

from dataclasses import dataclass

FOLLOWER = "follower"
PPO_AGENT = "ppo"
LOCAL_POLICIES = ("heuristic", "learned")
MAP_PPO = "map_ppo"


@dataclass(frozen=True)
class AgentName:
    """A parsed agent name; ``mapper`` and ``policy`` are set for navigator agents only."""

    name: str
    mapper: str = ""
    policy: str = ""

    @property
    def is_navigator(self) -> bool:
        return self.name not in (FOLLOWER, PPO_AGENT)

    @property
    def learned_local_policy(self) -> bool:
        return self.policy == "learned"

    @property
    def map_ppo(self) -> bool:
        """The map-PPO policy drives instead of the navigator (same mapper and sensors)."""
        return self.policy == MAP_PPO


def parse_agent(name: str) -> AgentName:
    """``name`` -> :class:`AgentName`; an unknown local policy is a ``ValueError``."""
    if name in (FOLLOWER, PPO_AGENT):
        return AgentName(name)
    mapper, _, policy = name.partition("@")
    policy = policy or "heuristic"
    if policy not in (*LOCAL_POLICIES, MAP_PPO):
        raise ValueError(f"unknown local policy {policy!r} in agent {name!r}; valid: "
                         + ", ".join((*LOCAL_POLICIES, MAP_PPO)))
    return AgentName(name, mapper, policy)


def navigator_agent(mapper: str, policy: str = "heuristic") -> str:
    """The name of the navigator agent with ``mapper`` and local ``policy``."""
    return mapper if policy == "heuristic" else f"{mapper}@{policy}"
