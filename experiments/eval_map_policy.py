"""A map policy's success and SPL on the render-free ``IndoMapNav-v0`` (issue 35): the quick
check for choosing among imitation iterations, PPO checkpoints and sampled vs most-likely
actions on ``train`` houses, before the rendered evaluation (``experiments.pointnav --agent
map_ppo``).

    python -m experiments.eval_map_policy POLICY [POLICY ...] [--episodes 200]
        [--map-errors none|indolayout|occant|ans] [--deterministic] [--out FILE.json]

``POLICY``: an SB3 policy file (``.pt``) or a PPO checkpoint (``.zip``). The envs draw train
episodes with seeds apart from training's (``--seed``), balanced over the difficulties; the
same episodes for every policy given.
"""

from __future__ import annotations

import argparse
import sys
from dataclasses import asdict, dataclass

import numpy as np
from tqdm import tqdm

from experiments.cli import add_dataclass_args, config_from_args
from pointnav_env.provenance import provenance, write_json


@dataclass
class EvalConfig:
    episodes: int = 200
    n_envs: int = 8
    num_scenes: int = 60
    map_errors: str = "none"
    deterministic: bool = False
    seed: int = 1000
    out: str = ""


def evaluate(policy_path: str, cfg: EvalConfig) -> dict:
    """Success and SPL (overall and by difficulty) of ``cfg.episodes`` episodes."""
    import torch

    from agents.map_memory import CHANNELS
    from agents.map_ppo import load_map_policy
    from experiments.train_map_ppo import MapPPOConfig, make_env

    torch.set_num_threads(1)
    policy = load_map_policy(policy_path)
    goal_field = policy.observation_space["map_fine"].shape[0] > len(CHANNELS)
    ppo = MapPPOConfig(num_scenes=cfg.num_scenes, map_errors=cfg.map_errors, seed=cfg.seed,
                       goal_field=goal_field)
    envs = [make_env(ppo, r) for r in range(cfg.n_envs)]
    obs = [e.reset(seed=cfg.seed * 1000 + r)[0] for r, e in enumerate(envs)]
    rng = np.random.default_rng(cfg.seed)
    results: list[dict] = []
    bar = tqdm(total=cfg.episodes, desc=f"eval {policy_path}", mininterval=1.0)
    while len(results) < cfg.episodes:
        batch = {k: np.stack([o[k] for o in obs]) for k in obs[0]}
        with torch.no_grad():
            dist = policy.get_distribution(policy.obs_to_tensor(batch)[0])
            probs = dist.distribution.probs.numpy().astype(np.float64)
        for i, env in enumerate(envs):
            p = probs[i] / probs[i].sum()
            motion = int(p.argmax()) if cfg.deterministic else int(rng.choice(len(p), p=p))
            difficulty = env.unwrapped.episode.difficulty
            obs[i], _, term, trunc, info = env.step(motion)
            if term or trunc:
                results.append({"difficulty": difficulty, "success": float(info["success"]),
                                "spl": float(info["spl"])})
                bar.update(1)
                obs[i] = env.reset()[0]
    bar.close()
    results = results[:cfg.episodes]
    summary = {"policy": policy_path, "episodes": len(results)}
    for d in ("overall", "easy", "medium", "hard"):
        rows = [r for r in results if d == "overall" or r["difficulty"] == d]
        if rows:
            summary[d] = {"n": len(rows), "success": round(np.mean([r["success"] for r in rows]),
                                                           3),
                          "spl": round(np.mean([r["spl"] for r in rows]), 3)}
    return summary


def main(argv: list[str] | None = None) -> int:
    p = argparse.ArgumentParser(prog="python -m experiments.eval_map_policy",
                                description=__doc__.split("\n")[0])
    p.add_argument("policies", nargs="+")
    add_dataclass_args(p, EvalConfig())
    a = p.parse_args(argv)
    cfg = config_from_args(EvalConfig, a)
    rows = []
    for path in a.policies:
        row = evaluate(path, cfg)
        rows.append(row)
        print(f"{path}: success {row['overall']['success']:.3f} SPL {row['overall']['spl']:.3f} "
              + " ".join(f"{d} {row[d]['success']:.2f}" for d in ("easy", "medium", "hard")
                         if d in row))
    if cfg.out:
        write_json(cfg.out, {"rows": rows, **provenance(asdict(cfg))})
    return 0


if __name__ == "__main__":
    sys.exit(main())
