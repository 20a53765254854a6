"""Imitation pre-training of the map policy (issue 35): DAgger from the A* navigator on the
render-free ``IndoMapNav-v0``, train houses; the starting point of ``train_map_ppo``.

    python -m experiments.train_map_imitation [--iterations 6] [--steps-per-iteration 40000]
        [--map-errors mix] [--out runs/map_imitation]
    python -m experiments.train_map_ppo --init-from runs/map_imitation/policy.pt ...

PPO from scratch on maps learns slowly on two cores: it ran at about 260 steps/s (the update
over the two map CNNs most of it), about a million steps an hour, and its agent succeeded on
4 % of its episodes after 30 k steps, while PointNav from progress rewards needs tens of
millions. Pre-training by imitation and then fine-tuning with RL is the
recipe of PIRLNav (Ramrakhya et al., CVPR 2023) for the same reason. Each iteration ``k``
drives ``n_envs`` envs for ``steps_per_iteration`` steps, the teacher acting with probability
``beta_decay ** k`` per step and the policy (sampled) otherwise; every step is labelled with
the teacher's motion (:class:`agents.map_teacher.NavigatorTeacher`, which plans on the same
map), and the aggregate of all iterations trains the policy for ``epochs`` epochs: cross
entropy on the labels, and the value head on the episodes' discounted returns (so that PPO
starts from a critic that fits the policy). The maps are stored bit-packed (one byte a cell
for the five binary channels; the goal field, with ``--goal-field true``, as it is).

Resumable: each iteration's data (``<out>/data_<k>.npz``) and policy (``<out>/policy_<k>.pt``)
are kept, and a rerun continues after the last finished one. ``<out>/log.jsonl`` has each
iteration's success rate of the driven episodes (student only from the first iteration where
``beta`` is 0), losses and label agreement; ``<out>/policy.pt`` is the last policy, an SB3
policy file like the shipped one.
"""

from __future__ import annotations

import argparse
import json
import sys
import time
from dataclasses import asdict, dataclass
from pathlib import Path

import numpy as np
from tqdm import tqdm

from experiments.cli import add_dataclass_args, config_from_args
from pointnav_env.provenance import provenance, write_json

MAP_KEYS = ("map_fine", "map_coarse")


@dataclass
class ImitationConfig:
    iterations: int = 6
    steps_per_iteration: int = 40_000
    beta_decay: float = 0.5     # P(the teacher acts) in iteration k: beta_decay ** k
    epochs: int = 2             # over the aggregate, after each iteration
    n_envs: int = 8
    num_scenes: int = 60
    episodes_per_scene: int = 20
    map_errors: str = "mix"     # as train_map_ppo's
    goal_field: bool = False    # the goal-distance channel (agents.goal_field)
    seed: int = 0
    lr: float = 5e-4
    batch_size: int = 256
    value_coef: float = 0.5
    gamma: float = 0.99
    threads: int = 2
    out: str = "runs/map_imitation"


# --- bit-packed samples ------------------------------------------------------------------
def pack_maps(obs: dict[str, np.ndarray]) -> np.ndarray:
    """(2, 64, 64) uint8: bit c of a cell is binary channel c (``agents.map_memory.CHANNELS``)
    of ``map_fine`` / ``map_coarse``."""
    from agents.map_memory import CHANNELS

    shifts = np.arange(len(CHANNELS), dtype=np.uint8)[:, None, None]
    return np.stack([np.bitwise_or.reduce((obs[k][:len(CHANNELS)] > 0).astype(np.uint8)
                                          << shifts, axis=0) for k in MAP_KEYS])


def field_maps(obs: dict[str, np.ndarray]) -> np.ndarray:
    """(2, 64, 64) uint8: the goal-distance channel of ``map_fine`` / ``map_coarse``."""
    return np.stack([obs[k][-1] for k in MAP_KEYS])


def unpack_maps(packed: np.ndarray, field: np.ndarray | None = None) -> dict[str, np.ndarray]:
    """(B, 2, 64, 64) packed (and the (B, 2, 64, 64) goal field, if any) -> ``map_fine`` /
    ``map_coarse`` (B, channels, 64, 64) uint8, binary channels in {0, 255}: the env's
    encoding."""
    from agents.map_memory import CHANNELS

    shifts = np.arange(len(CHANNELS), dtype=np.uint8)[None, :, None, None]
    out = {k: ((packed[:, i, None] >> shifts) & 1) * np.uint8(255)
           for i, k in enumerate(MAP_KEYS)}
    if field is not None:
        out = {k: np.concatenate([v, field[:, i, None]], axis=1)
               for i, (k, v) in enumerate(out.items())}
    return out


def discounted_returns(rewards: list[float], gamma: float, bootstrap: float = 0.0
                       ) -> np.ndarray:
    """(T,) sum_{t' >= t} gamma^(t' - t) r_t' of one episode (+ gamma^(T - t) ``bootstrap``,
    the value after its last step, for an episode cut off)."""
    out, acc = np.zeros(len(rewards), np.float32), float(bootstrap)
    for t in range(len(rewards) - 1, -1, -1):
        acc = rewards[t] + gamma * acc
        out[t] = acc
    return out


# --- collection --------------------------------------------------------------------------
def make_envs(cfg: ImitationConfig):
    from experiments.train_map_ppo import MapPPOConfig, make_env

    ppo = MapPPOConfig(n_envs=cfg.n_envs, num_scenes=cfg.num_scenes,
                       episodes_per_scene=cfg.episodes_per_scene, map_errors=cfg.map_errors,
                       seed=cfg.seed, goal_field=cfg.goal_field)
    return [make_env(ppo, r) for r in range(cfg.n_envs)]


class _Episode:
    def __init__(self) -> None:
        self.maps, self.goals, self.prev, self.labels, self.rewards = [], [], [], [], []
        self.fields: list[np.ndarray] = []


def collect(policy, envs, teachers, beta: float, steps: int, gamma: float,
            rng: np.random.Generator, iteration: int) -> tuple[dict[str, np.ndarray], dict]:
    """Drive ``envs`` for ``steps`` steps in all (teacher with probability ``beta``); the
    labelled samples (those of episodes still running at the end too, their returns
    bootstrapped with the policy's value), and the success rate of the episodes that
    ended."""
    import torch

    from agents.e2e import MOTIONS
    from agents.map_memory import CHANNELS

    obs = [e.reset()[0] for e in envs]
    with_field = obs[0]["map_fine"].shape[0] > len(CHANNELS)
    for k, t in enumerate(teachers):
        t.reset(seed=iteration * 10 ** 6 + k)
    eps = [_Episode() for _ in envs]
    done_eps, successes, teacher_steps = [], [], 0
    bar = tqdm(total=steps, desc=f"DAgger {iteration} (beta {beta:.3f})", mininterval=1.0)
    for _ in range(0, steps, len(envs)):
        labels = [t.label(e.unwrapped.sensors) for t, e in zip(teachers, envs, strict=True)]
        batch = {k: np.stack([o[k] for o in obs]) for k in obs[0]}
        with torch.no_grad():
            tensor, _ = policy.obs_to_tensor(batch)
            student = policy.get_distribution(tensor).sample().cpu().numpy()
        for i, env in enumerate(envs):
            ep, lab = eps[i], labels[i]
            use_teacher = lab is not None and rng.random() < beta
            teacher_steps += int(use_teacher)
            motion = lab if use_teacher else int(student[i])
            if lab is not None:
                ep.maps.append(pack_maps(obs[i]))
                if with_field:
                    ep.fields.append(field_maps(obs[i]))
                ep.goals.append(obs[i]["goal"])
                ep.prev.append(obs[i]["prev_action"])
                ep.labels.append(lab)
            obs[i], reward, term, trunc, info = env.step(motion)
            teachers[i].executed(MOTIONS[motion])
            if lab is not None:
                ep.rewards.append(float(reward))
            elif ep.rewards:
                ep.rewards[-1] += float(reward)
            if term or trunc:
                successes.append(float(info.get("success", False)))
                if ep.labels:
                    done_eps.append((ep, discounted_returns(ep.rewards, gamma)))
                eps[i] = _Episode()
                obs[i] = env.reset()[0]
                teachers[i].reset(seed=iteration * 10 ** 6 + len(done_eps) * 100 + i)
        bar.update(len(envs))
        if successes:
            bar.set_postfix(success=f"{np.mean(successes[-200:]):.3f}")
    bar.close()
    batch = {k: np.stack([o[k] for o in obs]) for k in obs[0]}
    with torch.no_grad():  # the episodes still running: their returns bootstrapped
        values = policy.predict_values(policy.obs_to_tensor(batch)[0]).flatten().numpy()
    done_eps += [(ep, discounted_returns(ep.rewards, gamma, float(v)))
                 for ep, v in zip(eps, values, strict=True) if ep.labels]
    if not done_eps:
        raise RuntimeError(f"no labelled step in {steps} steps; raise --steps-per-iteration")
    data = {"maps": np.concatenate([np.stack(e.maps) for e, _ in done_eps]),
            "goal": np.concatenate([np.stack(e.goals) for e, _ in done_eps]).astype(np.float32),
            "prev_action": np.concatenate([np.stack(e.prev) for e, _ in done_eps]
                                          ).astype(np.float32),
            "labels": np.concatenate([np.asarray(e.labels, np.int64) for e, _ in done_eps]),
            "returns": np.concatenate([r for _, r in done_eps])}
    if with_field:
        data["field"] = np.concatenate([np.stack(e.fields) for e, _ in done_eps])
    stats = {"episodes": len(successes),
             "success": float(np.mean(successes)) if successes else None,
             "teacher_share": teacher_steps / max(1, steps), "samples": len(data["labels"])}
    return data, stats


# --- behaviour cloning -------------------------------------------------------------------
def fit(policy, data: dict[str, np.ndarray], cfg: ImitationConfig, optimizer,
        rng: np.random.Generator) -> dict:
    """``cfg.epochs`` epochs of cross entropy on the labels + value regression on the
    returns; mean losses and label agreement of the last epoch."""
    import torch

    n = len(data["labels"])
    policy.set_training_mode(True)
    for epoch in range(cfg.epochs):
        order = rng.permutation(n)
        sums = {"policy_loss": 0.0, "value_loss": 0.0, "agreement": 0.0}
        batches = range(0, n, cfg.batch_size)
        for lo in tqdm(batches, desc=f"BC epoch {epoch}", mininterval=1.0, leave=False):
            idx = np.sort(order[lo:lo + cfg.batch_size])
            field = data["field"][idx] if "field" in data else None
            obs = {**unpack_maps(data["maps"][idx], field), "goal": data["goal"][idx],
                   "prev_action": data["prev_action"][idx]}
            tensor, _ = policy.obs_to_tensor(obs)
            labels = torch.as_tensor(data["labels"][idx])
            dist, values = policy_outputs(policy, tensor)
            log_prob = dist.log_prob(labels)
            value_loss = torch.nn.functional.mse_loss(
                values.flatten(), torch.as_tensor(data["returns"][idx]))
            loss = -log_prob.mean() + cfg.value_coef * value_loss
            optimizer.zero_grad()
            loss.backward()
            torch.nn.utils.clip_grad_norm_(policy.parameters(), 0.5)
            optimizer.step()
            w = len(idx) / n
            sums["policy_loss"] += w * float(-log_prob.mean().detach())
            sums["value_loss"] += w * float(value_loss.detach())
            sums["agreement"] += w * float(
                (dist.distribution.probs.argmax(1) == labels).float().mean())
    policy.set_training_mode(False)
    return sums


def policy_outputs(policy, tensor):
    """The action distribution and (B, 1) values of an SB3 actor-critic in one forward pass
    (shared features extractor)."""
    latent_pi, latent_vf = policy.mlp_extractor(policy.extract_features(tensor))
    return policy._get_action_dist_from_latent(latent_pi), policy.value_net(latent_vf)


def new_policy(cfg: ImitationConfig, envs):
    """A fresh SB3 policy with ``train_map_ppo``'s architecture."""
    from stable_baselines3.common.vec_env import DummyVecEnv

    from experiments.train_map_ppo import MapPPOConfig, _new_model

    vec = DummyVecEnv([lambda e=e: e for e in envs])
    return _new_model(MapPPOConfig(seed=cfg.seed, out=cfg.out, goal_field=cfg.goal_field),
                      vec).policy


def load_data(out: Path, k: int) -> dict[str, np.ndarray]:
    with np.load(out / f"data_{k}.npz") as z:
        return {name: z[name] for name in z.files}


def train(cfg: ImitationConfig) -> dict:
    import torch
    from stable_baselines3.common.policies import MultiInputActorCriticPolicy

    from agents.map_teacher import NavigatorTeacher

    torch.set_num_threads(cfg.threads)
    out = Path(cfg.out)
    out.mkdir(parents=True, exist_ok=True)
    envs = make_envs(cfg)
    teachers = [NavigatorTeacher(seed=cfg.seed * 100 + i) for i in range(cfg.n_envs)]
    policy = new_policy(cfg, envs)
    done = [k for k in range(cfg.iterations) if (out / f"policy_{k}.pt").exists()
            and (out / f"data_{k}.npz").exists()]
    start = len(done) if done == list(range(len(done))) else 0
    if start:
        policy.load_state_dict(MultiInputActorCriticPolicy.load(
            out / f"policy_{start - 1}.pt", device="cpu").state_dict())
    optimizer = torch.optim.Adam(policy.parameters(), lr=cfg.lr)
    parts = [load_data(out, k) for k in range(start)]
    for k in range(start, cfg.iterations):
        rng = np.random.default_rng([cfg.seed, k])
        t0 = time.perf_counter()
        data, stats = collect(policy, envs, teachers, cfg.beta_decay ** k,
                              cfg.steps_per_iteration, cfg.gamma, rng, k)
        np.savez_compressed(out / f"data_{k}.npz", **data)
        parts.append(data)
        merged = {key: np.concatenate([p[key] for p in parts]) for key in data}
        t1 = time.perf_counter()
        losses = fit(policy, merged, cfg, optimizer, rng)
        policy.save(out / f"policy_{k}.pt")
        entry = {"iteration": k, "beta": cfg.beta_decay ** k, **stats, **losses,
                 "aggregate": len(merged["labels"]), "collect_s": round(t1 - t0, 1),
                 "fit_s": round(time.perf_counter() - t1, 1)}
        with open(out / "log.jsonl", "a") as f:
            f.write(json.dumps(entry) + "\n")
        print(json.dumps(entry))
    policy.save(out / "policy.pt")
    summary = {"log": [json.loads(line) for line in open(out / "log.jsonl")],
               **provenance(asdict(cfg))}
    write_json(out / "summary.json", summary)
    return summary


def main(argv: list[str] | None = None) -> int:
    p = argparse.ArgumentParser(prog="python -m experiments.train_map_imitation",
                                description=__doc__.split("\n")[0])
    add_dataclass_args(p, ImitationConfig())
    cfg = config_from_args(ImitationConfig, p.parse_args(argv))
    from experiments.train_map_ppo import MapPPOConfig, env_errors

    env_errors(MapPPOConfig(map_errors=cfg.map_errors), 0)  # a bad name fails first
    train(cfg)
    return 0


if __name__ == "__main__":
    sys.exit(main())

