"""PointNav with the OccAnt-style agent and a swappable mapper (the thesis' Table 6.3).

    python -m experiments.pointnav --mapper indolayout
    python -m experiments.pointnav --mapper all --episodes-per-difficulty 30 --workers 2
    python -m experiments.pointnav --mapper oracle --mapper depth --video 3
    python -m experiments.pointnav --mapper oracle --noise 1 --local-policy heuristic --local-policy
    learned
    python -m experiments.pointnav --agent ppo          # the end-to-end PPO baseline

Episodes: ``--episodes-per-difficulty`` each of easy / medium / hard on the ``--split``
houses (generated with Habitat's rules, seeded, saved as ``episodes.json.gz``; the same
episodes for every agent). The shortest-path follower is the top row (``--no-follower`` drops
it). Per agent and difficulty: success, SPL, SoftSPL and time (steps); written as markdown,
CSV and JSON with the resolved config, and every episode as a line of
``episodes_<agent>.jsonl``. Rerunning the same command skips the episodes already recorded
with the same weights (sha256) and settings, and reruns the others and those that ended in
an error (``--fresh`` starts over). One failing episode is recorded as failed with its reason.
``--noise`` scales LoCoBot actuation and odometry noise (``--odometry-noise`` sets the pose
sensor's part alone); ``--local-goal-distance`` moves the local goal along the plan.
"""

from __future__ import annotations

import argparse
import json
import os
import sys
from dataclasses import asdict, dataclass, field, replace
from pathlib import Path
from typing import Any

import numpy as np
from tqdm import tqdm

from agents.mappers import LEARNED, MAPPER_REGISTRY, MAPPERS, SIMULATED, make_mapper
from agents.navigator import POSE_ESTIMATORS, NavigatorConfig, navigator_config
from agents.pose_estimation import needs_depth as pose_needs_depth
from experiments.agent_names import (
    FOLLOWER,
    LOCAL_POLICIES,
    MAP_PPO,
    PPO_AGENT,
    navigator_agent,
)
from experiments.cli import add_parallel_args
from experiments.pointnav_runner import RunSpec, agent_fingerprint, run_tasks, sensors_for
from experiments.pointnav_stats import paired_comparisons
from experiments.pointnav_summary import cpu_summary, label, read_records, summarize
from experiments.report import markdown_table, write_csv, write_table
from experiments.report_html import write_report as write_html_report
from indolayout.models import get_spec
from indolayout.onnx_backend import BACKENDS
from indolayout.precision import resolve_precision
from indolayout.weights import read_manifest
from pointnav_env.episodes import generate_split_episodes, load_episodes, save_episodes
from pointnav_env.provenance import write_json
from pointnav_env.scene_sets import parse_house_id
from pointnav_env.scenes.house import WORLDS
from pointnav_env.shipped_episodes import shipped_episode_file

ALL_ORDER = ("oracle", "depth", "depth_rgb", "ans", "occant", "indolayout",
             "occant_rgbd")  # table rows


@dataclass
class PointNavConfig:
    mappers: list[str] = field(default_factory=lambda: ["indolayout"])
    split: str = "val"
    world: str = "v1"                    # house generator version of the split's houses
    num_scenes: int = 10
    episodes_per_difficulty: int = 4
    seed: int = 0
    workers: int = 1
    ray: str = ""                        # a Ray address (local | auto | HOST:PORT); "" no Ray
    max_steps: int = 500
    video: int = 0
    follower: bool = True
    local_policies: list[str] = field(default_factory=lambda: ["heuristic"])
    noise: float = 0.0
    odometry_noise: float = 0.0          # the pose sensor's multiplier (--noise unless given)
    local_goal_distance: float = NavigatorConfig.local_goal_distance  # m along the plan
    pose_estimator: str = "none"         # none | scan | depth (agents.navigator)
    sliding: bool = False                # the env slides along obstacles (Habitat-lab default)
    nav: dict[str, str] = field(default_factory=dict)  # NavigatorConfig overrides (--nav)
    ppo: bool = False
    ppo_deterministic: bool = False
    map_ppo: bool = False                # also <mapper>@map_ppo rows (agents.map_ppo)
    image_size: int = 128
    # learned mappers: auto (bf16 on native-bf16 CPUs) | fp32 | bf16
    precision: str = "auto"
    # learned mappers: torch | onnxruntime | auto (the faster here, timed when the run starts)
    backend: str = "torch"
    checkpoints: dict[str, str] = field(default_factory=dict)
    # a Habitat dataset path (DATA_PATH) instead of --split houses
    episodes: str = ""
    scenes_dir: str = ""                 # Habitat's SCENES_DIR
    content_scenes: list[str] = field(default_factory=lambda: ["*"])  # Habitat's CONTENT_SCENES
    scene_up: str = "y"                  # up axis of the dataset's scene files
    max_triangles: int = 0               # decimate larger scene files (0: never)
    out: str = ""
    fresh: bool = False


def full_comparison_mappers(checkpoints: list[str]) -> tuple[list[str], list[str]]:
    """(mappers of ``--mapper all`` in table order, learned mappers left out of it because
    they have neither shipped weights nor a ``--checkpoint NAME=PATH``)."""
    every = [*ALL_ORDER, *(m for m in MAPPERS if m not in ALL_ORDER and m not in SIMULATED)]
    shipped = read_manifest()
    given = {c.partition("=")[0] for c in checkpoints}
    left_out = [m for m in every
                if MAPPER_REGISTRY[m].learned and m not in shipped and m not in given]
    return [m for m in every if m not in left_out], left_out


FULL_NUM_SCENES, FULL_EPISODES = 20, 30  # --mapper all: the full comparison


def build_parser() -> argparse.ArgumentParser:
    """The command line; every default is :class:`PointNavConfig`'s."""
    d = PointNavConfig()
    p = argparse.ArgumentParser(prog="python -m experiments.pointnav",
                                description=__doc__.split("\n")[0],
                                formatter_class=argparse.ArgumentDefaultsHelpFormatter)
    p.add_argument("--mapper", action="append", default=None,
                   help=f"repeatable; {', '.join(MAPPERS)}, all, or a checkpoint .pt")
    p.add_argument("--split", default=d.split, help="houses: train | val | test")
    p.add_argument("--world", default=d.world, choices=WORLDS,
                   help="house generator: v1 (tidy rooms), v2 (open plans, door leaves, "
                        "clutter, angled corners, photographed surfaces, lights by room) or "
                        "v2_heldout (v2 in a look no training house has)")
    p.add_argument("--weights", default="v1", choices=("v1", "v2"),
                   help="which world's training the learned mappers' shipped weights come "
                        "from: v1 (<name>.pt) or v2 (<name>_v2.pt, fine-tuned on world-v2 "
                        "houses); --checkpoint NAME=PATH still overrides one mapper")
    p.add_argument("--num-scenes", type=int, default=None,
                   help=f"houses of the split to use (default {d.num_scenes}; "
                        f"{FULL_NUM_SCENES} with --mapper all)")
    p.add_argument("--episodes-per-difficulty", type=int, default=None,
                   help="episodes of each of easy / medium / hard, the same for every agent "
                        f"(default {d.episodes_per_difficulty}; {FULL_EPISODES} with --mapper "
                        "all: the full comparison)")
    p.add_argument("--seed", type=int, default=d.seed,
                   help="episode generation and the agents' random choices")
    add_parallel_args(p, "episodes", d.workers)
    p.add_argument("--max-steps", type=int, default=d.max_steps,
                   help="steps before an episode is cut")
    p.add_argument("--video", type=int, default=d.video, metavar="N",
                   help="GIFs of N episodes per agent")
    p.add_argument("--no-follower", action="store_true",
                   help="leave out the shortest-path follower row (the upper bound)")
    p.add_argument("--local-policy", action="append", default=None,
                   help="heuristic (default) | learned; repeat for both side by side")
    p.add_argument("--noise", type=float, default=d.noise,
                   help="LoCoBot actuation + odometry noise multiplier (0 = noise-free)")
    p.add_argument("--odometry-noise", type=float, default=None,
                   help="odometry noise multiplier alone (default: --noise); "
                        "--noise 1 --odometry-noise 0 = noisy motion, exact pose sensor")
    p.add_argument("--local-goal-distance", type=float, default=d.local_goal_distance,
                   help="m along the planned path to the local policy's goal")
    p.add_argument("--pose-correction", action="store_true",
                   help="= --pose-estimator scan")
    p.add_argument("--pose-estimator", default=d.pose_estimator, choices=list(POSE_ESTIMATORS),
                   help="the agent's pose with noisy odometry: none (the odometry), scan "
                        "(local map matched to the global map), depth (depth odometry fused "
                        "with the odometry; adds the depth sensor), depth+submap (the same, "
                        "matched against recent keyframes), learned (a CNN's correction of "
                        "each odometry step, agents/learned_pose.py); the others are the "
                        "variants of experiments.bench_pose (docs/results.md)")
    p.add_argument("--sliding", action="store_true",
                   help="slide along obstacles on a blocked forward step (Habitat-lab's "
                        "default); off: a blocked step stops at the obstacle (OccAnt's setting)")
    p.add_argument("--nav", action="append", default=[], metavar="KEY=VALUE",
                   help="navigator setting, repeatable (e.g. plan.block_cells=2, "
                        "map.aggregation=max, stuck_collisions=8); see agents/navigator.py")
    p.add_argument("--agent", action="append", default=[],
                   help="extra agents: ppo (the end-to-end PPO baseline; --checkpoint ppo=PATH), "
                        "map_ppo (PPO on each --mapper's maps, rows <mapper>@map_ppo beside "
                        "the navigator's; --checkpoint map_ppo=PATH)")
    p.add_argument("--ppo-deterministic", action="store_true",
                   help="the PPO agents (ppo, map_ppo) take their most likely action (default: "
                        "samples, seeded)")
    p.add_argument("--precision", default=d.precision, choices=("auto", "fp32", "bf16"),
                   help="learned mappers' inference: auto = bf16 only on a CPU with native bf16 "
                        "(avx512_bf16 / amx_bf16), else fp32")
    p.add_argument("--backend", default=d.backend, choices=BACKENDS,
                   help="learned mappers' engine: torch, onnxruntime (ONNX Runtime, fp32) or "
                        "auto (the faster on this machine, timed per mapper at the start; the "
                        "results record which ran)")
    p.add_argument("--checkpoint", action="append", default=[], metavar="NAME=PATH",
                   help="weights for a mapper or policy instead of the shipped ones, e.g. "
                        "indolayout=runs/indolayout/best.pt, local_policy=..., ppo=...")
    p.add_argument("--episodes", default=None, metavar="PATH",
                   help="a Habitat PointNav dataset instead of the --split houses (Habitat's "
                        "DATASET.DATA_PATH): an episode file, a split file with "
                        "content/<scene>.json.gz beside it, or a template with {split} "
                        "(filled by --split); every episode in it is played")
    p.add_argument("--scenes-dir", default=None, metavar="DIR",
                   help="the folder scene ids resolve against (Habitat's SCENES_DIR; a "
                        "leading data/scene_datasets/ is stripped), e.g. data/scene_datasets")
    p.add_argument("--content-scenes", default=",".join(d.content_scenes),
                   help="comma-separated scene names to keep (Habitat's CONTENT_SCENES), * = all")
    p.add_argument("--scene-up", default=d.scene_up, choices=("x", "y", "z", "-x", "-y", "-z"),
                   help="up axis of the dataset's scene files (Habitat's scans: y)")
    p.add_argument("--max-triangles", type=int, default=d.max_triangles, metavar="N",
                   help="decimate scene files of more than N triangles to about N (scans "
                        "too slow to render; 0 = never); see experiments.bench_world --scan")
    p.add_argument("--out", default=None, help="default results/pointnav/<mappers>")
    p.add_argument("--fresh", action="store_true", help="ignore episodes recorded earlier")
    return p


def _chosen_mappers(a: argparse.Namespace) -> tuple[list[str], bool]:
    """(the run's mappers, whether it is the full comparison ``--mapper all``)."""
    mappers = a.mapper if a.mapper is not None else (
        [] if a.agent and MAP_PPO not in a.agent else ["indolayout"])
    if "all" not in mappers:
        return mappers, False
    mappers, unshipped = full_comparison_mappers(a.checkpoint)
    for m in unshipped:
        print(f"note: {m} has no shipped weights; left out of --mapper all (train it with "
              f"`python -m {get_spec(m).trainer}`, or pass --checkpoint {m}=PATH)",
              file=sys.stderr)
    return mappers, True


def _given(value: int | None, default: int) -> int:
    return default if value is None else value


def _config_from_args(a: argparse.Namespace, p: argparse.ArgumentParser) -> PointNavConfig:
    d = PointNavConfig()
    mappers, full = _chosen_mappers(a)
    for extra in a.agent:
        if extra not in (PPO_AGENT, MAP_PPO):
            p.error(f"unknown --agent {extra!r}; valid: {PPO_AGENT}, {MAP_PPO}")
    cfg = PointNavConfig(
        mappers=mappers, split=a.split, world=a.world,
        num_scenes=_given(a.num_scenes, FULL_NUM_SCENES if full else d.num_scenes),
        episodes_per_difficulty=_given(a.episodes_per_difficulty,
                                       FULL_EPISODES if full else d.episodes_per_difficulty),
        seed=a.seed, workers=a.workers, ray=a.ray, max_steps=a.max_steps, video=a.video,
        follower=not a.no_follower, noise=a.noise,
        odometry_noise=a.noise if a.odometry_noise is None else a.odometry_noise,
        local_goal_distance=a.local_goal_distance,
        pose_estimator="scan" if a.pose_correction else a.pose_estimator, sliding=a.sliding,
        nav=dict(_key_value(kv, p) for kv in a.nav),
        local_policies=a.local_policy or d.local_policies, ppo=PPO_AGENT in a.agent,
        map_ppo=MAP_PPO in a.agent,
        ppo_deterministic=a.ppo_deterministic, precision=a.precision, backend=a.backend,
        checkpoints=dict(kv.split("=", 1) for kv in a.checkpoint), fresh=a.fresh)
    if a.weights != "v1":
        for m in mappers:
            if m in MAPPER_REGISTRY and MAPPER_REGISTRY[m].learned:
                cfg.checkpoints.setdefault(m, f"{m}_{a.weights}")
    if a.episodes:
        if cfg.world != "v1":
            p.error("--world picks the --split houses; a --episodes dataset brings its own scenes")
        cfg.episodes, cfg.scene_up, cfg.max_triangles = a.episodes, a.scene_up, a.max_triangles
        cfg.scenes_dir = a.scenes_dir or ""
        cfg.content_scenes = [c.strip() for c in a.content_scenes.split(",") if c.strip()]
    elif a.scenes_dir or a.content_scenes != ",".join(d.content_scenes):
        p.error("--scenes-dir and --content-scenes need --episodes PATH (a Habitat dataset)")
    return cfg


def output_tag(cfg: PointNavConfig, weights: str = "v1") -> str:
    """The run's folder under results/pointnav/: the agents, then every setting that differs
    from the default (noise, pose estimator, sliding, weights), under the dataset or world."""
    tag = "+".join([Path(m).stem for m in cfg.mappers] + ([PPO_AGENT] if cfg.ppo else [])
                   + ([MAP_PPO] if cfg.map_ppo else []))
    if cfg.ppo and cfg.ppo_deterministic:
        tag += "_deterministic"
    if cfg.noise:
        tag += f"_noise{cfg.noise:g}"
    if cfg.odometry_noise != cfg.noise:
        tag += f"_odometry{cfg.odometry_noise:g}"
    if cfg.local_goal_distance != NavigatorConfig.local_goal_distance:
        tag += f"_lgd{cfg.local_goal_distance:g}"
    if cfg.pose_estimator == "scan":
        tag += "_posecorrection"
    elif cfg.pose_estimator != "none":
        tag += f"_pose{cfg.pose_estimator}"
    if cfg.sliding:
        tag += "_sliding"
    if weights != "v1":
        tag += f"_weights{weights}"
    if cfg.episodes:
        return f"{_dataset_tag(cfg.episodes, cfg.split)}/{tag}"
    return f"world_{cfg.world}/{tag}" if cfg.world != "v1" else tag


def parse(argv: list[str] | None) -> PointNavConfig:
    """The command line -> :class:`PointNavConfig` (argparse exits on a bad flag)."""
    p = build_parser()
    a = p.parse_args(argv)
    cfg = _config_from_args(a, p)
    try:
        navigator_config(cfg.nav)
    except ValueError as e:
        p.error(str(e))
    cfg.out = a.out or f"results/pointnav/{output_tag(cfg, a.weights)}"
    return cfg


def _episodes_note(cfg: PointNavConfig, episodes: list, records: list[dict]) -> str:
    """Where the episodes came from, and for a dataset how far our geodesic distances are
    from the file's (which SPL uses, as Habitat's does)."""
    if not cfg.episodes:
        return (f"{cfg.episodes_per_difficulty} episodes per difficulty on {cfg.num_scenes} "
                f"'{cfg.split}' houses")
    scenes = len({e.scene_id for e in episodes})
    by_id = {e.episode_id: e.geodesic_distance for e in episodes}
    rel = [abs(r["geodesic_recomputed"] - by_id[r["episode_id"]]) / by_id[r["episode_id"]]
           for r in records if r.get("geodesic_recomputed") is not None
           and np.isfinite(r["geodesic_recomputed"]) and r["episode_id"] in by_id]
    geo = (f"; our geodesic vs the file's (SPL uses the file's): median "
           f"{100 * np.median(rel):.1f} %, worst {100 * max(rel):.1f} %" if rel else "")
    return (f"{len(episodes)} episodes of {cfg.episodes} (split {cfg.split}, scenes dir "
            f"{cfg.scenes_dir or '-'}, content scenes {','.join(cfg.content_scenes)}) on "
            f"{scenes} scenes{geo}")


def _dataset_tag(episodes: str, split: str) -> str:
    """A run folder name for a dataset path: the folder holding its split (``gibson_v1_val``
    for ``.../pointnav/gibson/v1/{split}/{split}.json.gz``)."""
    from pointnav_env.habitat_dataset import resolve_data_path

    path = resolve_data_path(episodes, split) if "{split}" in episodes else Path(episodes)
    parts = [p for p in path.parent.parts[-3:] if p not in ("", "/")]
    return "_".join(parts) or path.stem


def _key_value(text: str, parser: argparse.ArgumentParser) -> tuple[str, str]:
    key, sep, value = text.partition("=")
    if not sep or not key:
        parser.error(f"expected KEY=VALUE, got {text!r}")
    return key.strip(), value.strip()


def agent_names(cfg: PointNavConfig) -> list[str]:
    """Run names: the follower, the PPO baseline, then each mapper with each local policy
    (``<mapper>`` for the heuristic, ``<mapper>@learned``)."""
    names = ([FOLLOWER] if cfg.follower else []) + ([PPO_AGENT] if cfg.ppo else [])
    for m in cfg.mappers:
        for pol in cfg.local_policies:
            names.append(navigator_agent(m, pol))
        if cfg.map_ppo:
            names.append(navigator_agent(m, MAP_PPO))
    return names


def houses_fingerprint(episodes: list) -> str:
    """The fingerprint of the first generated house the episodes use when it is a world-v2
    one (its generator may still change); "" otherwise (v1 houses are kept bit for bit,
    tests/test_house_v2.py, and scene files are named by their path)."""
    from pointnav_env.scene_sets import load_scene

    ids = sorted({e.scene_id for e in episodes
                  if (parse_house_id(e.scene_id) or ("v1",))[0] != "v1"})
    return load_scene(ids[0]).fingerprint() if ids else ""


def episodes_for(cfg: PointNavConfig) -> tuple[list, str]:
    """The run's episodes and the frame of their scenes ("world" or "habitat"): the
    ``--episodes`` dataset, read as Habitat reads it; else read back from the run's
    ``episodes.json.gz``, else the shipped file for these parameters
    (``pointnav_env.shipped_episodes``), else generated with Habitat's rules; saved into the
    run folder either way (and then read back from there)."""
    path = Path(cfg.out) / "episodes.json.gz"
    if cfg.episodes:
        from pointnav_env.habitat_dataset import load_dataset

        data = load_dataset(cfg.episodes, cfg.scenes_dir or None, cfg.split, cfg.content_scenes)
        save_episodes(path, data.episodes, metadata={
            "dataset": str(data.path), "content_files": [str(f) for f in data.content_files],
            "scene_frame": data.scene_frame})
        return data.episodes, data.scene_frame
    if path.exists():
        eps = load_episodes(path)
        if len(eps) == 3 * cfg.episodes_per_difficulty and all(
                (parse_house_id(e.scene_id) or (cfg.world,))[0] == cfg.world for e in eps):
            return eps, "world"
    shipped = (shipped_episode_file(cfg.split, cfg.num_scenes, cfg.episodes_per_difficulty,
                                    cfg.seed) if cfg.world == "v1" else None)
    if shipped is not None:
        eps = load_episodes(shipped)
    else:
        eps = generate_split_episodes(cfg.split, cfg.episodes_per_difficulty,
                                      num_scenes=cfg.num_scenes, seed=cfg.seed, world=cfg.world)
    if not eps:
        raise ValueError(f"split {cfg.split!r} gave no episodes")
    save_episodes(path, eps, metadata={"split": cfg.split, "world": cfg.world, "seed": cfg.seed,
                                       "shipped": shipped.name if shipped else None})
    # the episodes as read back from the run's file: a resumed run reads them from there,
    # and the file's frame conversion moves poses by ~1e-15, which can change an agent's
    # path in the last bits -- a fresh and a resumed run must see the very same episodes
    return load_episodes(path), "world"


def run_spec(cfg: PointNavConfig, agents: list[str], episodes: list, scene_frame: str
             ) -> RunSpec:
    """What every episode worker needs: the env's settings, weights, navigator settings."""
    env_kwargs = {"split": cfg.split, "episodes": episodes, "image_size": cfg.image_size,
                  "sensors": sensors_for(agents, depth=pose_needs_depth(cfg.pose_estimator)),
                  "actuation_noise": cfg.noise,
                  "odometry_noise": cfg.odometry_noise, "allow_sliding": cfg.sliding}
    if scene_frame != "world":
        env_kwargs.update(scene_frame=scene_frame, scene_up=cfg.scene_up)
    if cfg.max_triangles:
        env_kwargs["max_triangles"] = cfg.max_triangles
    return RunSpec(env_kwargs, cfg.checkpoints, cfg.seed, cfg.max_steps,
                   str(Path(cfg.out) / "videos") if cfg.video else None,
                   maps_dir=str(Path(cfg.out) / "maps"),
                   navigator={**cfg.nav, "local_goal_distance": cfg.local_goal_distance,
                              "pose_estimator": cfg.pose_estimator,
                              "odometry_noise": cfg.odometry_noise},
                   ppo_deterministic=cfg.ppo_deterministic, precision=cfg.precision,
                   scenes=houses_fingerprint(episodes))


def resumable_records(cfg: PointNavConfig, agents: list[str], fingerprints: dict[str, str]
                      ) -> dict[str, list[dict]]:
    """Per agent, the finished records of an earlier run that carry the same fingerprint
    (none with ``--fresh``); the records files are rewritten to hold only those."""
    out = Path(cfg.out)
    records = {a: [] if cfg.fresh else read_records(out / f"episodes_{a}.jsonl")
               for a in agents}
    for a in agents:
        kept = [r for r in records[a]
                if r.get("fingerprint") == fingerprints[a] and r.get("error") is None]
        if len(kept) < len(records[a]):
            print(f"note: {len(records[a]) - len(kept)} recorded {a} episodes failed with an "
                  "error or were made with other weights or settings; running them again",
                  file=sys.stderr)
        if cfg.fresh or len(kept) < len(records[a]):
            path = out / f"episodes_{a}.jsonl"
            path.unlink(missing_ok=True)
            if kept:
                path.write_text("".join(json.dumps(r, default=float) + "\n" for r in kept))
        records[a] = kept
    return records


def play(cfg: PointNavConfig, agents: list[str], episodes: list, spec: RunSpec,
         records: dict[str, list[dict]], fingerprints: dict[str, str]) -> None:
    """Run every (agent, episode) not in ``records``, appending each record to ``records``
    and to the agent's ``episodes_<agent>.jsonl`` as it finishes; one progress bar per agent
    (each agent's rate estimates its own remaining time), or with ``--ray`` one over the
    cluster (episodes/s)."""
    out = Path(cfg.out)
    done = {(r["agent"], r["episode_id"]) for rs in records.values() for r in rs}
    tasks = [(a, e.to_dict(), i < cfg.video) for a in agents for i, e in enumerate(episodes)
             if (a, e.episode_id) not in done]
    tasks.sort(key=lambda t: t[1]["scene_id"])  # by scene: each worker loads a scene once
    if cfg.ray:
        from experiments.ray_episodes import run_tasks_ray
        from experiments.ray_pool import ray_actors

        results = run_tasks_ray(tasks, spec, cfg.ray, ray_actors(cfg.workers))
        bars = {None: tqdm(total=len(tasks), desc="episodes on Ray", unit="episode",
                           dynamic_ncols=True)}
    else:
        results = run_tasks(tasks, spec, cfg.workers)
        left = {a: sum(t[0] == a for t in tasks) for a in agents}
        bars = {a: tqdm(total=len(records[a]) + left[a], initial=len(records[a]), position=i,
                        desc=f"{a[:14]:>14} episodes", dynamic_ncols=True, leave=True)
                for i, a in enumerate(agents)}
    for rec in results:
        rec["fingerprint"] = fingerprints[rec["agent"]]
        records[rec["agent"]].append(rec)
        with (out / f"episodes_{rec['agent']}.jsonl").open("a") as f:
            f.write(json.dumps(rec, default=float) + "\n")
        bar = bars.get(rec["agent"], bars.get(None))
        bar.set_postfix(success=f"{np.mean([r['success'] for r in records[rec['agent']]]):.2f}")
        bar.update(1)
    for bar in bars.values():
        bar.close()


def _paired_section(cfg: PointNavConfig, agents: list[str], records: list[dict]
                    ) -> tuple[list[dict], str]:
    """(paired comparison rows, their markdown section; "" with a single agent)."""
    paired = paired_comparisons(records, [a for a in agents if a != FOLLOWER], cfg.seed)
    for r in paired:
        r["pair"] = f"{label(r['a'])} vs {label(r['b'])}"
        r["spl_diff_ci"] = (f"{r['spl_diff']:+.3f} "
                            f"[{r['spl_diff_lo']:+.3f}, {r['spl_diff_hi']:+.3f}]")
    if not paired:
        return paired, ""
    table = markdown_table(
        [r for r in paired if r["difficulty"] == "overall"]
        + [r for r in paired if r["difficulty"] != "overall"],
        ["difficulty", "pair", "success_a", "success_b", "only_a", "only_b", "mcnemar_p",
         "spl_diff_ci", "spl_p"],
        ["difficulty", "A vs B", "success A", "success B", "only A", "only B",
         "McNemar p", "SPL A - B [95 % CI]", "paired bootstrap p"])
    return paired, ("\n\n## Paired comparisons (same episodes)\n\n" + table
                    + "\nOnly A / only B: episodes solved by one agent and not the other; "
                    "McNemar's exact test on them, and a paired bootstrap (2,000 resamples of "
                    "episodes) of the SPL difference.\n")


def _engines(backends: dict[str, str]) -> str:
    """"indolayout onnxruntime, ans torch" (or "none" without a learned mapper)."""
    return ", ".join(f"{m} {b}" for m, b in backends.items()) or "none"


def _table_notes(cfg: PointNavConfig, episodes: list, records: list[dict], rows: list[dict],
                 backends: dict[str, str]) -> str:
    """The notes under the PointNav table: the run's settings and how to read the columns."""
    overall = [r for r in rows if r["difficulty"] == "overall"]
    nav = f"; navigator overrides {cfg.nav}" if cfg.nav else ""
    return (_episodes_note(cfg, episodes, records) + f", seed {cfg.seed}; max "
            f"{cfg.max_steps} steps; noise multipliers: actuation {cfg.noise:g}, "
            f"odometry {cfg.odometry_noise:g}; local goals {cfg.local_goal_distance:g} m ahead "
            f"on the plan; pose estimator {cfg.pose_estimator}; sliding "
            f"{'on' if cfg.sliding else 'off'}{nav}; learned mappers at "
            f"{resolve_precision(cfg.precision, 'cpu')} (--precision {cfg.precision}; "
            f"engines: {_engines(backends)} from --backend {cfg.backend}; "
            f"{cpu_summary()}). Intervals: 95 % percentile bootstrap over episodes. Plans the "
            "map changed: share of the navigator's plans whose local goal differs from a plan "
            "on its collision marks alone; the mapper's share of the obstacle cells in the "
            "planning windows (the rest are collision marks): "
            + ", ".join(f"{r['key']} {r['mapper_cell_share']:.2f}" for r in overall
                        if r["plans"])
            + ". Agent work per step (mapper excluded), median ms: "
            + ", ".join(f"{r['key']} {r['agent_ms']:.1f}" for r in overall
                        if r["key"] != FOLLOWER) + ".")


def write_report(cfg: PointNavConfig, agents: list[str], episodes: list,
                 records: dict[str, list[dict]], resolved: dict[str, Any]) -> list[dict]:
    """pointnav.md/.csv/.json (and pointnav_paired.csv) in the run folder; returns the rows."""
    out = Path(cfg.out)
    all_records = [r for a in agents for r in records[a]]
    rows = summarize(all_records, cfg.seed)
    for r in rows:  # the markdown cells: mean [95 % interval]
        r["success_ci"] = f"{r['success']:.2f} [{r['success_lo']:.2f}, {r['success_hi']:.2f}]"
        r["spl_ci"] = f"{r['spl']:.2f} [{r['spl_lo']:.2f}, {r['spl_hi']:.2f}]"
    paired, paired_md = _paired_section(cfg, agents, all_records)
    if paired:
        write_csv(out / "pointnav_paired.csv", paired)
    write_table(out, "pointnav", rows,
                ["difficulty", "agent", "success_ci", "spl_ci", "soft_spl", "time", "collisions",
                 "mapper_ms", "mapper_changed", "episodes", "errors"],
                resolved, "PointNav by difficulty (Table 6.3)",
                ["difficulty", "agent", "success [95 % CI]", "SPL [95 % CI]", "SoftSPL",
                 "time (steps)", "collisions", "mapper ms/step", "plans the map changed",
                 "episodes", "errors"],
                notes=_table_notes(cfg, episodes, all_records, rows,
                                   resolved.get("backends", {})) + paired_md,
                extra={"paired": paired})
    write_html_report([out])
    return rows


def _check_inputs(cfg: PointNavConfig) -> dict[str, str]:
    """Fail fast on a bad mapper name, checkpoint or local policy; returns each learned
    mapper's backend (``auto`` resolved by timing it at a worker's thread count)."""
    import torch

    threads = torch.get_num_threads()
    torch.set_num_threads(max(1, (os.cpu_count() or 1) // max(cfg.workers, 1)))
    try:
        backends = {}
        for m in cfg.mappers:
            learned = m in LEARNED or m.endswith(".pt")
            mapper = make_mapper(m, checkpoint=cfg.checkpoints.get(m),
                                 **({"backend": cfg.backend} if learned else {}))
            if learned:
                backends[m] = mapper.backend
    finally:
        torch.set_num_threads(threads)
    for pol in cfg.local_policies:
        if pol not in LOCAL_POLICIES:
            raise ValueError(f"unknown local policy {pol!r}; valid: {', '.join(LOCAL_POLICIES)}")
    return backends


def main(argv: list[str] | None = None) -> int:
    os.environ.setdefault("PYOPENGL_PLATFORM", "egl")
    cfg = parse(argv)
    try:
        if cfg.ray:
            from experiments.ray_pool import connect

            connect(cfg.ray)
        backends = _check_inputs(cfg)
        episodes, scene_frame = episodes_for(cfg)
    except (ValueError, KeyError, FileNotFoundError, ImportError, ConnectionError) as e:
        print(f"error: {e}", file=sys.stderr)
        return 2
    agents = agent_names(cfg)
    spec = replace(run_spec(cfg, agents, episodes, scene_frame), backends=backends)
    fingerprints = {a: agent_fingerprint(a, spec) for a in agents}
    records = resumable_records(cfg, agents, fingerprints)
    resolved = {**asdict(cfg), "navigator": asdict(navigator_config(spec.navigator)),
                "backends": backends}
    write_json(Path(cfg.out) / "config.json", resolved)
    play(cfg, agents, episodes, spec, records, fingerprints)
    rows = write_report(cfg, agents, episodes, records, resolved)
    print((Path(cfg.out) / "pointnav.md").read_text())
    for r in rows:
        if r["difficulty"] == "overall" and r["plans"] and r["mapper_changed"] == 0:
            print(f"note: the {r['agent']} mapper changed none of its {r['plans']} plans: the "
                  "navigator steered by its collision marks alone")
    if cfg.episodes_per_difficulty < FULL_EPISODES and not cfg.noise:
        print("The full comparison (30 episodes per difficulty on 20 val houses, every mapper): "
              "python -m experiments.pointnav --mapper all --workers 2 (30 per difficulty on "
              "20 houses by default); results in results/pointnav/ (docs/results.md).")
    return 0


if __name__ == "__main__":
    sys.exit(main())
