"""The end-to-end PPO baseline as an agent: a Stable-Baselines3 policy on RGB +
``pointgoal_with_gps_compass`` (``python -m experiments.train_e2e``)."""

from __future__ import annotations

from pathlib import Path

import numpy as np

from agents.learned_policy import WEIGHTS

SHIPPED_E2E = WEIGHTS / "e2e_ppo.zip"
OBS_KEYS = ("rgb", "pointgoal_with_gps_compass")


class EndToEndAgent:
    """``act(observation)`` with the PPO policy (deterministic)."""

    name = "ppo"

    def __init__(self, path: str | Path | None = None) -> None:
        from stable_baselines3 import PPO  # noqa: PLC0415

        p = Path(path) if path is not None else SHIPPED_E2E
        if not p.exists():
            raise FileNotFoundError(f"end-to-end policy {p} does not exist; train it with "
                                    "`python -m experiments.train_e2e --ship`")
        self.model = PPO.load(p, device="cpu")

    def reset(self) -> None:
        pass

    def act(self, observation: dict[str, np.ndarray]) -> int:
        obs = {k: observation[k] for k in OBS_KEYS}
        action, _ = self.model.predict(obs, deterministic=True)
        return int(action)
