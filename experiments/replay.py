"""Replay one PointNav episode for failure analysis: per-step log and a GIF.

    python -m experiments.replay --episodes results/pointnav/oracle+depth/episodes.json.gz \\
        --id 17 --mapper oracle
    python -m experiments.replay --episodes FILE --id 17 --mapper indolayout --nav
    plan.block_cells=2

Runs the navigator (the same agent as ``experiments.pointnav``, with the same ``--nav``
overrides, ``--sliding`` and noise options) on the episode whose ``episode_id`` is ``--id``
and writes to ``--out`` (default ``results/replay/<mapper>_<id>/``, ignored by git):

* ``steps.csv``: one row per step: step, action, whether the env reports that this action
  hit something (``hit``), the true pose and the agent's pose estimate when it decided
  (x, y, yaw in the episode's start frame, m / deg), whether the navigator detected a
  collision of its previous forward step (``collided``), the geodesic
  distance to the goal, the local goal (x, y), the length of the current plan (m), the
  navigator's mode (plan / recovery / escape), its patch width, and the cells of the
  planning map that are obstacles from the mapper and from collision marks;
* ``episode.json``: the final measures (success, SPL, ...), the resolved navigator config and
  the provenance (command, code version);
* ``episode.gif``: RGB | predicted local map | global map with path, goal and collision marks.
"""

from __future__ import annotations

import argparse
import csv
import math
import os
import sys
from dataclasses import asdict
from pathlib import Path
from typing import Any

import numpy as np

from agents.astar import path_length
from agents.global_map import obstacle_mask
from agents.mappers import MAPPERS
from agents.navigator import Navigator, navigator_config
from agents.pose_estimation import POSE_ESTIMATORS
from agents.pose_estimation import needs_depth as pose_needs_depth
from experiments.pointnav_runner import RunSpec, build_agent, episode_seed, sensors_for
from pointnav_env.actions import ACTION_NAMES
from pointnav_env.episodes import PointNavEpisode, load_episodes
from pointnav_env.provenance import write_json
from pointnav_env.sensors import episode_start, pose_in_start_frame

COLUMNS = ["step", "action", "hit", "x", "y", "yaw_deg", "est_x", "est_y", "est_yaw_deg",
           "collided", "distance_to_goal", "local_goal_x", "local_goal_y", "plan_length_m", "mode",
           "collision_width", "mapper_obstacle_cells", "collision_cells"]


def find_episode(path: str | Path, episode_id: str) -> PointNavEpisode:
    """The episode with ``episode_id`` in an episode file; a clear error listing a few ids
    when there is none."""
    episodes = load_episodes(path)
    for e in episodes:
        if str(e.episode_id) == str(episode_id):
            return e
    ids = ", ".join(str(e.episode_id) for e in episodes[:10])
    raise ValueError(f"no episode with id {episode_id!r} in {path} ({len(episodes)} episodes; "
                     f"the first ids: {ids})")


def step_row(step: int, action: int, env: Any, nav: Navigator) -> dict[str, Any]:
    """One row of ``steps.csv`` for the decision just taken (before the env steps)."""
    u = env.unwrapped
    a = u.sim.agent
    true = pose_in_start_frame(a.x, a.y, a.yaw, episode_start(u.episode))
    st = nav.state
    est = st.pose if st.pose is not None else np.full(3, math.nan)
    lg = st.local_goal if st.local_goal is not None else np.full(2, math.nan)
    mapped = obstacle_mask(st.global_map, nav.config.plan.obstacle_threshold)
    return {"step": step, "action": ACTION_NAMES[int(action)],
            "x": true[0], "y": true[1], "yaw_deg": math.degrees(true[2]),
            "est_x": est[0], "est_y": est[1], "est_yaw_deg": math.degrees(est[2]),
            "collided": int(st.collided),
            "distance_to_goal": u.sim.geodesic_to(np.asarray(u.episode.goal_position[:2])),
            "local_goal_x": lg[0], "local_goal_y": lg[1],
            "plan_length_m": path_length(st.path) * nav.grid.resolution
            if st.path is not None and len(st.path) > 1 else math.nan,
            "mode": st.mode, "collision_width": st.collision_width,
            "mapper_obstacle_cells": int((mapped & ~st.collisions).sum()),
            "collision_cells": int(st.collisions.sum())}


def replay(episode: PointNavEpisode, mapper: str, out: Path, *, nav: dict[str, str] | None = None,
           sliding: bool = False, noise: float = 0.0, odometry_noise: float | None = None,
           max_steps: int = 500, checkpoint: str | None = None, video: bool = True,
           seed: int = 0, video_every: int = 1, pose_estimator: str = "none"
           ) -> dict[str, Any]:
    """Play ``episode`` with the navigator and ``mapper``; write the log, record and GIF
    (every ``video_every``-th step) under ``out``; returns the record."""
    import gymnasium as gym

    import pointnav_env  # noqa: F401 - registers the env
    from experiments.pointnav_video import EpisodeRecorder

    env_kwargs = {"episodes": [episode],
                  "sensors": sensors_for([mapper], depth=pose_needs_depth(pose_estimator)),
                  "actuation_noise": noise,
                  "odometry_noise": noise if odometry_noise is None else odometry_noise,
                  "allow_sliding": sliding}
    spec = RunSpec(env_kwargs, {mapper: checkpoint} if checkpoint else {}, seed, max_steps,
                   navigator={**(nav or {}), "pose_estimator": pose_estimator,
                              "odometry_noise": env_kwargs["odometry_noise"]})
    env = gym.make("IndoPointNav-v0", **env_kwargs, max_episode_steps=max_steps,
                   disable_env_checker=True)
    agent = build_agent(mapper, spec)
    recorder = EpisodeRecorder(episode, every=video_every) if video else None
    out.mkdir(parents=True, exist_ok=True)
    rows = []
    try:
        s = episode_seed(seed, episode)  # as experiments.pointnav draws it: the same record
        obs, info = env.reset(seed=s, options={"episode": episode})
        agent.reset(seed=s)
        done, steps = False, 0
        while not done and steps < max_steps:
            action = agent.act(obs)
            rows.append(step_row(steps, action, env, agent))
            if recorder is not None:
                recorder.add(obs, agent, env)
            before = info.get("collisions", 0)
            obs, _, done, _, info = env.step(action)
            rows[-1]["hit"] = int(info.get("collisions", 0) > before)
            steps += 1
    finally:
        env.close()
    with (out / "steps.csv").open("w", newline="") as f:
        w = csv.DictWriter(f, COLUMNS)
        w.writeheader()
        w.writerows(rows)
    rec = {k: info[k] for k in ("success", "spl", "soft_spl", "distance_to_goal", "path_length",
                                "collisions") if k in info}
    rec.update(steps=steps, episode_id=episode.episode_id, scene_id=episode.scene_id,
               difficulty=episode.difficulty, geodesic_distance=episode.geodesic_distance,
               escapes=agent.state.escapes, plan_failures=agent.state.plan_failures)
    if recorder is not None:
        rec["video"] = str(recorder.save(out / "episode.gif"))
    write_json(out / "episode.json", {"record": rec, "mapper": mapper, "sliding": sliding,
                                      "noise": noise,
                                      "navigator": asdict(navigator_config(spec.navigator))})
    return rec


def main(argv: list[str] | None = None) -> int:
    os.environ.setdefault("PYOPENGL_PLATFORM", "egl")
    p = argparse.ArgumentParser(prog="python -m experiments.replay",
                                description=__doc__.split("\n")[0],
                                formatter_class=argparse.ArgumentDefaultsHelpFormatter)
    p.add_argument("--episodes", required=True, help="episode file (Habitat PointNav-v1 json.gz)")
    p.add_argument("--id", required=True, help="episode_id to replay")
    p.add_argument("--mapper", default="oracle", help=f"{', '.join(MAPPERS)} or a checkpoint .pt")
    p.add_argument("--checkpoint", default=None, help="weights for a learned mapper")
    p.add_argument("--nav", action="append", default=[], metavar="KEY=VALUE",
                   help="navigator setting, as in experiments.pointnav")
    p.add_argument("--sliding", action="store_true", help="slide along obstacles")
    p.add_argument("--noise", type=float, default=0.0, help="actuation + odometry noise multiplier")
    p.add_argument("--pose-estimator", default="none", choices=list(POSE_ESTIMATORS),
                   help="the agent's pose source, as in experiments.pointnav")
    p.add_argument("--max-steps", type=int, default=500)
    p.add_argument("--no-video", action="store_true", help="skip the GIF")
    p.add_argument("--out", default=None, help="default results/replay/<mapper>_<id>")
    a = p.parse_args(argv)
    nav = {}
    for kv in a.nav:
        key, sep, value = kv.partition("=")
        if not sep:
            p.error(f"--nav expects KEY=VALUE, got {kv!r}")
        nav[key] = value
    try:
        navigator_config(nav)
        episode = find_episode(a.episodes, a.id)
    except (ValueError, FileNotFoundError) as e:
        print(f"error: {e}", file=sys.stderr)
        return 2
    out = Path(a.out or f"results/replay/{Path(a.mapper).stem}_{a.id}")
    if "pose_estimator" in nav:
        p.error("pass the pose estimator as --pose-estimator, not --nav pose_estimator=...")
    rec = replay(episode, a.mapper, out, nav=nav, sliding=a.sliding, noise=a.noise,
                 max_steps=a.max_steps, checkpoint=a.checkpoint, video=not a.no_video,
                 pose_estimator=a.pose_estimator)
    print(", ".join(f"{k} {v:.3g}" if isinstance(v, float) else f"{k} {v}" for k, v in rec.items()))
    print(f"per-step log: {out / 'steps.csv'}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
