"""One success and one failure per agent of a PointNav run, replayed as GIFs.

    python -m experiments.pointnav_picks --results results/pointnav/all_30

For every navigator agent of the run (the follower and PPO rows have no map to show), picks
from its ``episodes_<agent>.jsonl``:

* the **success** with the longest geodesic distance (the hardest episode it solved);
* the **failure** with the shortest geodesic distance (the easiest episode it failed; errors
  are not failures of the agent and are left out);

ties broken by episode id. Each pick is replayed with :func:`experiments.replay.replay` under
the run's settings (``config.json``: noise, sliding, navigator overrides, pose estimator,
step limit, seed) and the run's torch threads per worker, into
``<results>/picked/<agent>_<success|failure>/`` (``episode.gif``, ``steps.csv``,
``episode.json``). Episodes are seeded per episode (:func:`experiments.pointnav_runner.
episode_seed`), so a replay reproduces its record; ``picked/picks.json`` says for each pick
whether success, steps and SPL came out the same.
"""

from __future__ import annotations

import argparse
import json
import math
import os
import sys
from pathlib import Path
from typing import Any

from experiments.agent_names import parse_agent
from experiments.pointnav_summary import read_records
from pointnav_env.episodes import load_episodes
from pointnav_env.provenance import write_json

GIF_FRAMES = 60  # at most this many frames per GIF (every k-th step of a long episode)


def pick(records: list[dict[str, Any]]) -> dict[str, dict[str, Any]]:
    """``{"success": record, "failure": record}`` by the module's rules (a key is missing
    when the agent has no episode of that kind)."""
    def key(r: dict[str, Any]) -> tuple[float, str]:
        return float(r["geodesic_distance"]), str(r["episode_id"])

    ok = [r for r in records if r.get("error") is None]
    wins = sorted((r for r in ok if r["success"] > 0), key=key)
    losses = sorted((r for r in ok if r["success"] == 0), key=key)
    out = {}
    if wins:
        out["success"] = wins[-1]
    if losses:
        out["failure"] = losses[0]
    return out


def replay_pick(results: Path, config: dict[str, Any], agent: str, kind: str,
                record: dict[str, Any], episodes: dict[str, Any]) -> dict[str, Any]:
    """Replay one picked record with video; returns a summary with the match check."""
    from experiments.replay import replay  # lazy import: loads torch and GL

    parsed = parse_agent(agent)
    mapper = parsed.mapper
    if parsed.learned_local_policy:
        raise ValueError(f"{agent}: picks replay the heuristic local policy only")
    out = results / "picked" / f"{agent}_{kind}"
    nav = {**config.get("nav", {}), "local_goal_distance": config["local_goal_distance"]}
    every = max(1, math.ceil(int(record["steps"]) / GIF_FRAMES))
    again = replay(episodes[str(record["episode_id"])], mapper, out, nav=nav,
                   sliding=config["sliding"], noise=config["noise"],
                   odometry_noise=config["odometry_noise"], max_steps=config["max_steps"],
                   checkpoint=config.get("checkpoints", {}).get(mapper), seed=config["seed"],
                   video_every=every, pose_estimator=config["pose_estimator"])
    same = all(_close(again[k], record[k]) for k in ("success", "steps", "spl"))
    return {"agent": agent, "kind": kind, "episode_id": record["episode_id"],
            "difficulty": record["difficulty"], "geodesic_distance": record["geodesic_distance"],
            "success": record["success"], "spl": record["spl"], "steps": record["steps"],
            "gif": str(out / "episode.gif"), "frame_every": every, "reproduced": same,
            "replayed": {k: again[k] for k in ("success", "spl", "steps")}}


def _close(a: float, b: float) -> bool:
    return abs(float(a) - float(b)) <= 1e-6


def main(argv: list[str] | None = None) -> int:
    os.environ.setdefault("PYOPENGL_PLATFORM", "egl")
    p = argparse.ArgumentParser(prog="python -m experiments.pointnav_picks",
                                description=__doc__.split("\n")[0],
                                formatter_class=argparse.ArgumentDefaultsHelpFormatter)
    p.add_argument("--results", required=True, help="a folder experiments.pointnav wrote")
    p.add_argument("--agent", action="append", default=None,
                   help="repeatable; default every navigator agent of the run")
    a = p.parse_args(argv)
    results = Path(a.results)
    try:
        config = json.loads((results / "config.json").read_text())
        episodes = {str(e.episode_id): e for e in load_episodes(results / "episodes.json.gz")}
    except FileNotFoundError as e:
        print(f"error: {e.filename} is missing; --results must be a folder written by "
              "`python -m experiments.pointnav`", file=sys.stderr)
        return 2
    found = sorted(f.stem.removeprefix("episodes_") for f in results.glob("episodes_*.jsonl"))
    agents = a.agent or [x for x in found if parse_agent(x).is_navigator
                         and not parse_agent(x).learned_local_policy]
    unknown = sorted(set(agents) - set(found))
    if unknown:
        print(f"error: no records of {', '.join(unknown)} in {results} (have "
              f"{', '.join(found)})", file=sys.stderr)
        return 2
    import torch  # lazy import: the run's threads per worker, for identical arithmetic

    torch.set_num_threads(max(1, (os.cpu_count() or 1) // max(int(config.get("workers", 1)), 1)))
    rows = []
    for agent in agents:
        for kind, record in pick(read_records(results / f"episodes_{agent}.jsonl")).items():
            row = replay_pick(results, config, agent, kind, record, episodes)
            rows.append(row)
            print(f"{agent} {kind}: episode {row['episode_id']} ({row['difficulty']}, "
                  f"{row['geodesic_distance']:.1f} m), {row['steps']} steps, "
                  + ("reproduced" if row["reproduced"]
                     else "NOT reproduced: " + str(row["replayed"]))
                  + f" -> {row['gif']}")
    old = results / "picked" / "picks.json"
    if old.is_file():  # keep the picks of the agents not replayed now (--agent)
        kept = [r for r in json.loads(old.read_text()).get("picks", []) if r["agent"] not in agents]
        rows = kept + rows
    write_json(results / "picked" / "picks.json", {"picks": rows, "rules": {
        "success": "longest geodesic distance solved", "failure": "shortest geodesic failed",
        "gif_frames_at_most": GIF_FRAMES}})
    print(f"wrote {results / 'picked' / 'picks.json'}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
