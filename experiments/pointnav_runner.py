"""Running PointNav episodes for :mod:`experiments.pointnav`: one episode with any agent,
per-episode records, and a pool of worker processes that each keep their env and mappers."""

from __future__ import annotations

import hashlib
import json
import math
import os
import time
import traceback
from collections.abc import Iterator
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from agents.mappers import LEARNED, MAPPER_REGISTRY, SIMULATED, Mapper, make_mapper
from agents.navigator import Navigator, navigator_config
from experiments.agent_names import FOLLOWER, MAP_PPO, PPO_AGENT, parse_agent
from pointnav_env.episodes import PointNavEpisode
from pointnav_env.hashing import file_sha256
from pointnav_env.sensors import episode_start, pose_in_start_frame

BASE_SENSORS = ("pointgoal_with_gps_compass", "pose")


class TimedMapper:
    """A mapper proxy that records how long each ``predict`` takes (s)."""

    def __init__(self, mapper: Mapper) -> None:
        self.mapper, self.name, self.needs = mapper, mapper.name, mapper.needs
        self.seconds: list[float] = []

    def predict(self, observation: dict[str, np.ndarray]) -> np.ndarray:
        t0 = time.perf_counter()
        out = self.mapper.predict(observation)
        self.seconds.append(time.perf_counter() - t0)
        return out


class FollowerAgent:
    """The shortest-path follower (ground truth) behind the agent interface."""

    name = FOLLOWER

    def __init__(self, env) -> None:
        from pointnav_env.follower import ShortestPathFollower

        self.follower = ShortestPathFollower(env)

    def reset(self, seed: int | None = None) -> None:
        pass

    def act(self, observation: dict[str, np.ndarray]) -> int:
        return self.follower.act()


@dataclass(frozen=True)
class RunSpec:
    """What every worker needs to build its env and agents."""

    env_kwargs: dict[str, Any]
    checkpoints: dict[str, str]
    seed: int
    max_steps: int
    video_dir: str | None = None
    maps_dir: str | None = None  # where each scene's top-down map is saved for the report
    navigator: dict[str, Any] = field(default_factory=dict)  # NavigatorConfig overrides
    ppo_deterministic: bool = False                          # the PPO agent's argmax actions
    precision: str = "auto"                                  # learned mappers' autocast
    backends: dict[str, str] = field(default_factory=dict)   # learned mapper -> engine
    scenes: str = ""  # fingerprint of the generated houses (world v2; "" for v1, kept stable)


SEEDING = "per-episode-v1"  # how episode randomness is drawn; part of every fingerprint


def episode_seed(seed: int, episode: PointNavEpisode) -> int:
    """The seed of one episode's randomness (actuation and odometry noise, the agent's
    recovery goals): a hash of the run seed and the episode's scene, start and goal, so that
    a record is the same whichever worker plays it, in whichever order, and whichever
    episode file (ids differ between files) holds the episode."""
    key = json.dumps([int(seed), episode.scene_id,
                      [round(float(v), 4) for v in episode.start_position],
                      [round(float(v), 4) for v in episode.goal_position]])
    return int.from_bytes(hashlib.sha256(key.encode()).digest()[:8], "little") >> 1


def _weights_sha256(name_or_path: str | Path) -> str:
    """sha256 of a weights file, given as a path or as a shipped name (``indolayout_v2``)."""
    from indolayout.weights import weights_file

    return file_sha256(weights_file(name_or_path))


def agent_weights(name: str, checkpoints: dict[str, str]) -> dict[str, str]:
    """``{role: sha256}`` of every weights file agent ``name`` loads: its learned mapper
    (the ``--checkpoint`` override or the shipped file), the learned local policy, the PPO
    policy. Empty for agents without trained parts (follower, oracle, depth)."""
    from agents.e2e import SHIPPED_E2E
    from agents.learned_policy import SHIPPED
    from indolayout.weights import shipped_temperature

    if name == FOLLOWER:
        return {}
    if name == PPO_AGENT:
        return {"ppo": _weights_sha256(checkpoints.get(PPO_AGENT) or SHIPPED_E2E)}
    agent = parse_agent(name)
    mapper, out = agent.mapper, {}
    if mapper.endswith(".pt"):
        out["mapper"] = _weights_sha256(mapper)
    elif mapper in LEARNED:
        chosen = checkpoints.get(mapper) or mapper
        out["mapper"] = _weights_sha256(chosen)
        temperature = shipped_temperature(str(chosen))
        if temperature != 1.0:  # a fitted temperature changes the agent
            out["temperature"] = temperature
    elif mapper in SIMULATED:  # a refitted error model changes the agent
        from agents.map_errors import error_model_path

        out["map_errors"] = file_sha256(error_model_path(mapper.removeprefix("sim_")))
    if agent.learned_local_policy:
        out["local_policy"] = _weights_sha256(checkpoints.get("local_policy") or SHIPPED)
    if agent.map_ppo:
        from agents.map_ppo import SHIPPED_MAP_PPO

        out["map_ppo"] = _weights_sha256(checkpoints.get(MAP_PPO) or SHIPPED_MAP_PPO)
    return out


def agent_fingerprint(name: str, spec: RunSpec) -> str:
    """A short hash of everything that decides agent ``name``'s episode records apart from
    the episode itself: its weights' sha256, the env settings, the navigator overrides, the
    step limit, the seed and the precision. A resumed run reuses only records carrying the
    same fingerprint (the code version is recorded in the results, not hashed: a commit
    must not invalidate every run)."""
    env = {k: v for k, v in spec.env_kwargs.items() if k != "episodes"}
    weights = agent_weights(name, spec.checkpoints)
    navigator = parse_agent(name).is_navigator
    if navigator and spec.navigator.get("pose_estimator") == "learned":
        from agents.learned_pose import WEIGHTS as POSE_NET  # lazy import: torch

        weights["pose_net"] = _weights_sha256(POSE_NET) if POSE_NET.is_file() else None
    blob = {"agent": name, "weights": weights, "env": env,
            "navigator": spec.navigator if navigator else {}, "max_steps": spec.max_steps,
            "seed": spec.seed,
            "precision": spec.precision, "ppo_deterministic": spec.ppo_deterministic,
            "seeding": SEEDING}
    if spec.scenes:  # a changed house generator must not reuse the old houses' records
        blob["scenes"] = spec.scenes
    backend = spec.backends.get(parse_agent(name).mapper, "torch") if navigator else "torch"
    if backend != "torch":  # torch's records keep the fingerprints they had before backends
        blob["backend"] = backend
    text = json.dumps(blob, sort_keys=True, default=str)
    return hashlib.sha256(text.encode()).hexdigest()[:16]


def sensors_for(mappers: list[str], depth: bool = False) -> list[str]:
    """The env sensors the agents of a run need (``depth``: also the depth camera, for the
    depth pose estimator)."""
    need = set(BASE_SENSORS) | ({"depth"} if depth else set())
    for agent in map(parse_agent, mappers):
        if not agent.is_navigator:
            continue
        entry = MAPPER_REGISTRY.get(agent.mapper)
        need |= set(entry.needs) if entry is not None else {"rgb"}  # else: a checkpoint .pt
    need |= {"rgb"}  # videos and the render
    return sorted(need)


def _pose_error(env, believed: np.ndarray) -> float:
    """Distance (m) between an agent's pose estimate and its true pose, in the start frame."""
    u = env.unwrapped
    a = u.sim.agent
    true = pose_in_start_frame(a.x, a.y, a.yaw, episode_start(u.episode))
    return float(np.hypot(*(np.asarray(believed[:2], float) - true[:2])))


def _position(env) -> list[float]:
    """The agent's true world position [x, y] (m), to the centimetre (the report's path)."""
    a = env.unwrapped.sim.agent
    return [round(float(a.x), 2), round(float(a.y), 2)]


def run_episode(env, agent, episode: PointNavEpisode, max_steps: int,
                recorder: Any | None = None, seed: int = 0) -> dict[str, Any]:
    """Play one episode; returns its record (measures of the last step, steps, timings).
    The env and the agent are seeded with :func:`episode_seed` of ``seed``."""
    s = episode_seed(seed, episode)
    obs, info = env.reset(seed=s, options={"episode": episode})
    # our geodesic on the episode's storey; SPL uses the episode's (a Habitat file's own)
    recomputed = env.unwrapped.sim.geodesic_to(episode.goal_position[:2])
    storey = env.unwrapped.sim.bundle.storey
    agent.reset(seed=s)
    steps, agent_s, pose_error = 0, [], None
    path, collided = [_position(env)], []
    mapper = getattr(agent, "mapper", None)
    done = False
    while not done and steps < max_steps:
        n_map = len(mapper.seconds) if isinstance(mapper, TimedMapper) else 0
        t0 = time.perf_counter()
        action = agent.act(obs)
        dt = time.perf_counter() - t0
        if isinstance(mapper, TimedMapper) and len(mapper.seconds) > n_map:
            dt -= mapper.seconds[-1]
        agent_s.append(dt)
        believed = getattr(getattr(agent, "state", None), "pose", None)
        if believed is not None:  # the agent's own pose estimate vs the truth, this step (m)
            pose_error = _pose_error(env, believed)
        if recorder is not None:
            recorder.add(obs, agent, env)
        obs, _, done, _, info = env.step(action)
        steps += 1
        path.append(_position(env))
        if info.get("collided"):
            collided.append(steps)
    rec = {k: info[k] for k in ("success", "spl", "soft_spl", "distance_to_goal", "path_length",
                                "collisions", "odometry_error", "odometry_heading_error")
           if k in info}
    if pose_error is not None:
        rec["agent_pose_error"] = pose_error
    state = getattr(agent, "state", None)
    for key in ("escapes", "plan_failures", "plans", "mapper_changed_plans", "mapper_cells",
                "collision_cells"):  # the navigator's own counts
        if hasattr(state, key):
            rec[key] = int(getattr(state, key))
    rec.update(steps=steps, stopped=bool(done), geodesic_recomputed=float(recomputed),
               storey=storey, path=path, collided_steps=collided,
               goal=[round(float(v), 2) for v in env.unwrapped.episode.goal_position[:2]],
               agent_ms_median=1000 * float(np.median(agent_s)) if agent_s else math.nan)
    if isinstance(mapper, TimedMapper) and mapper.seconds:
        rec["mapper_ms_median"] = 1000 * float(np.median(mapper.seconds[-steps:]))
    return rec


# --- worker processes -------------------------------------------------------------------------
_WORKER: dict[str, Any] = {}


def _init_worker(spec: RunSpec, threads: int, raster_threads: int | None = None) -> None:
    os.environ.setdefault("PYOPENGL_PLATFORM", "egl")
    if raster_threads is not None:  # before the worker's GL context exists
        os.environ["LP_NUM_THREADS"] = str(raster_threads)
    import torch

    torch.set_num_threads(threads)
    _WORKER.clear()
    _WORKER.update(spec=spec, env=None, agents={})


def _env():
    if _WORKER["env"] is None:
        import gymnasium as gym

        import pointnav_env  # noqa: F401 - registers the env

        # no passive checker: after a reset that raised (an unreachable goal) gymnasium's
        # checker fails on the next episode's first step (it keeps the failed reset's data)
        _WORKER["env"] = gym.make("IndoPointNav-v0", **_WORKER["spec"].env_kwargs,
                                  max_episode_steps=_WORKER["spec"].max_steps,
                                  disable_env_checker=True)
    return _WORKER["env"]


def build_agent(name: str, spec: RunSpec, env=None):
    """An agent by run name: ``follower``, ``ppo`` (the end-to-end baseline), or
    ``<mapper>[@learned]`` (the navigator with that mapper and local policy)."""
    if name == FOLLOWER:
        return FollowerAgent(env)
    if name == PPO_AGENT:
        from agents.e2e import EndToEndAgent

        return EndToEndAgent(spec.checkpoints.get(PPO_AGENT), deterministic=spec.ppo_deterministic,
                             seed=spec.seed)
    agent = parse_agent(name)
    mapper_name = agent.mapper
    learned = mapper_name in LEARNED or mapper_name.endswith(".pt")
    engine = {"precision": spec.precision, "backend": spec.backends.get(mapper_name, "torch")}
    mapper = TimedMapper(make_mapper(mapper_name, checkpoint=spec.checkpoints.get(mapper_name),
                                     **(engine if learned else {})))
    if agent.map_ppo:
        from agents.map_ppo import MapPPOAgent

        return MapPPOAgent(mapper, spec.checkpoints.get(MAP_PPO),
                           deterministic=spec.ppo_deterministic, seed=spec.seed)
    local = None
    if agent.learned_local_policy:
        from agents.learned_policy import LearnedLocalPolicy

        local = LearnedLocalPolicy(spec.checkpoints.get("local_policy"))
    return Navigator(mapper, config=navigator_config(spec.navigator), local_policy=local,
                     seed=spec.seed)


def _agent(name: str):
    agents = _WORKER["agents"]
    if name not in agents:
        agents[name] = build_agent(name, _WORKER["spec"], _env() if name == FOLLOWER else None)
    return agents[name]


def _record_base(task: tuple[str, dict[str, Any], bool]) -> dict[str, Any]:
    name, ep_dict, _ = task
    return {"agent": name, "episode_id": ep_dict["episode_id"], "scene_id": ep_dict["scene_id"],
            "difficulty": ep_dict.get("difficulty"),
            "geodesic_distance": ep_dict.get("geodesic_distance")}


def error_record(task: tuple[str, dict[str, Any], bool], error: BaseException,
                 wall_seconds: float = 0.0) -> dict[str, Any]:
    """The record of a task that failed with ``error``: zero success, the reason."""
    return {**_record_base(task), "success": 0.0, "spl": 0.0, "soft_spl": 0.0, "steps": 0,
            "error": f"{type(error).__name__}: {error}",
            "traceback": "".join(traceback.format_exception(error, limit=4)),
            "wall_seconds": wall_seconds}


def play(task: tuple[str, dict[str, Any], bool]) -> dict[str, Any]:
    """Worker entry: (agent name, episode dict, record video?) -> record. An exception is
    recorded as a failed episode with its reason."""
    name, ep_dict, video = task
    t0 = time.perf_counter()
    try:
        episode = PointNavEpisode.from_dict(ep_dict)
        env, agent = _env(), _agent(name)
        recorder = None
        if video and _WORKER["spec"].video_dir:
            from experiments.pointnav_video import EpisodeRecorder

            recorder = EpisodeRecorder(episode)
        rec = run_episode(env, agent, episode, _WORKER["spec"].max_steps, recorder,
                          seed=_WORKER["spec"].seed)
        if recorder is not None:
            rec["video"] = str(recorder.save(Path(_WORKER["spec"].video_dir)
                                             / f"{name}_{episode.episode_id}.gif"))
        rec["error"] = None
        if _WORKER["spec"].maps_dir:
            from experiments.report_maps import save_scene_map

            save_scene_map(env, episode.scene_id, Path(_WORKER["spec"].maps_dir))
    except Exception as e:
        return error_record(task, e, time.perf_counter() - t0)
    rec["wall_seconds"] = time.perf_counter() - t0
    return {**_record_base(task), **rec}


def run_tasks(tasks: list[tuple[str, dict[str, Any], bool]], spec: RunSpec, workers: int,
              threads: int | None = None, pooled: bool = False) -> Iterator[dict[str, Any]]:
    """Records of ``tasks`` as they finish: in this process when ``workers <= 1`` (unless
    ``pooled``), else in ``workers`` processes, each fed the episodes of the scene it holds
    while that scene has any left (:mod:`experiments.process_pool`; a worker that dies is
    replaced and its episode recorded as failed). ``threads``: torch (and, pooled, llvmpipe)
    threads per worker; default the machine's cores shared out between the workers."""
    threads = threads or max(1, (os.cpu_count() or 1) // max(workers, 1))
    if workers <= 1 and not pooled:
        _init_worker(spec, threads)
        for t in tasks:
            yield play(t)
        return
    # Mesa's llvmpipe rasterises with one thread per core by default: several worker
    # processes on few cores oversubscribe the machine, so each gets its share of the cores,
    # as for torch (unless LP_NUM_THREADS is set already)
    raster = None if "LP_NUM_THREADS" in os.environ else threads
    from experiments.process_pool import run_grouped

    for _, rec in run_grouped(play, tasks, max(workers, 1), group=lambda t: t[1]["scene_id"],
                              initializer=_init_worker, initargs=(spec, threads, raster),
                              failed=error_record):
        yield rec
