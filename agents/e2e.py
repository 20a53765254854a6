"""The end-to-end PPO baseline as an agent: a Stable-Baselines3 policy on RGB +
``pointgoal_with_gps_compass`` (``python -m experiments.train_e2e``)."""

from __future__ import annotations

from pathlib import Path

import cv2
import numpy as np

from agents.learned_policy import WEIGHTS

SHIPPED_E2E = WEIGHTS / "e2e_ppo.zip"
OBS_KEYS = ("rgb", "pointgoal_with_gps_compass")


class EndToEndAgent:
    """``act(observation)`` with the PPO policy (deterministic). An RGB frame of another
    size than the policy was trained on is resized to it (area interpolation), so the
    policy can be evaluated beside mappers that see larger frames."""

    name = "ppo"

    def __init__(self, path: str | Path | None = None) -> None:
        from stable_baselines3 import PPO  # noqa: PLC0415

        p = Path(path) if path is not None else SHIPPED_E2E
        if not p.exists():
            raise FileNotFoundError(f"end-to-end policy {p} does not exist; train it with "
                                    "`python -m experiments.train_e2e --ship`")
        try:
            self.model = PPO.load(p, device="cpu")
        except Exception as e:  # noqa: BLE001 - SB3 raises many kinds on a bad zip
            raise ValueError(f"{p} is not a Stable-Baselines3 PPO policy ({e}); retrain it "
                             "with `python -m experiments.train_e2e --ship`") from e
        space = self.model.observation_space
        missing = [k for k in OBS_KEYS if k not in getattr(space, "spaces", {})]
        if missing:
            raise ValueError(f"{p} was not trained on {OBS_KEYS} (missing {missing}); it is "
                             "not an end-to-end PointNav policy")
        self.rgb_hw = tuple(space["rgb"].shape[:2])

    def reset(self) -> None:
        pass

    def act(self, observation: dict[str, np.ndarray]) -> int:
        obs = {k: observation[k] for k in OBS_KEYS}
        if obs["rgb"].shape[:2] != self.rgb_hw:
            h, w = self.rgb_hw
            obs["rgb"] = cv2.resize(obs["rgb"], (w, h), interpolation=cv2.INTER_AREA)
        action, _ = self.model.predict(obs, deterministic=True)
        return int(action)
