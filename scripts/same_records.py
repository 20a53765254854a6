"""Behaviour-unchanged check for refactors: records a fixed set of episodes with the checkout
it runs in, or compares two such recordings.

    python scripts/same_records.py record OUT     # waypoint rollouts + PointNav records
    python scripts/same_records.py compare A B    # exit 1 when they differ

``scripts/same_records.sh REF`` runs both at git REF (a temporary worktree) and here. The
fixed set: 6 random-action episodes of IndoWaypoint-v0 with actuation noise 1 (every pose,
reward and collision), and 3 PointNav train episodes (one per difficulty) with LoCoBot noise
1 for the follower and the oracle and depth mappers with both local policies (every record
field except wall-clock timings).
"""

from __future__ import annotations

import json
import subprocess
import sys
from pathlib import Path

sys.path.insert(0, str(Path.cwd()))  # the checkout under test is the working directory
POINTNAV = ["--mapper", "oracle", "--mapper", "depth", "--local-policy", "heuristic",
            "--local-policy", "learned", "--split", "train", "--num-scenes", "2",
            "--episodes-per-difficulty", "1", "--noise", "1", "--workers", "1", "--fresh"]


def waypoint_rollouts() -> list[list]:
    """[episode, step, x, y, yaw, reward, collided] of every step of the fixed rollouts."""
    import numpy as np

    from pointnav_env.waypoint_env import WaypointEnv

    env = WaypointEnv("train", num_scenes=2, actuation_noise=1.0)
    rng, out = np.random.default_rng(0), []
    for ep in range(6):
        env.reset(seed=ep)
        for t in range(40):
            _, reward, term, trunc, info = env.step(int(rng.integers(3)))
            out.append([ep, t, *env.pose, reward, bool(info["collided"])])
            if term or trunc:
                break
    return out


def record(out: Path) -> None:
    out.mkdir(parents=True, exist_ok=True)
    (out / "waypoint.json").write_text(json.dumps(waypoint_rollouts()))
    subprocess.run([sys.executable, "-m", "experiments.pointnav", *POINTNAV,
                    "--out", str(out / "pointnav")], check=True, stdout=subprocess.DEVNULL)


def _records(path: Path) -> list[dict]:
    rows = [json.loads(line) for line in path.read_text().splitlines() if line.strip()]
    timing = ("second", "_ms", "time")
    rows = [{k: v for k, v in r.items() if not any(t in k for t in timing)} for r in rows]
    return sorted(rows, key=lambda r: str(r.get("episode_id")))


def compare(a: Path, b: Path) -> bool:
    same = json.loads((a / "waypoint.json").read_text()) == \
        json.loads((b / "waypoint.json").read_text())
    print(f"waypoint rollouts: {'identical' if same else 'DIFFER'}")
    files = sorted((a / "pointnav").glob("episodes_*.jsonl"))
    if not files:
        raise SystemExit(f"no episode records under {a / 'pointnav'}")
    for f in files:
        ra, rb = _records(f), _records(b / "pointnav" / f.name)
        keys = sorted({k for x, y in zip(ra, rb, strict=False) for k in x if x.get(k) != y.get(k)})
        ok = ra == rb
        same &= ok
        print(f"{f.name}: {len(ra)} records, {'identical' if ok else f'DIFFER in {keys}'}")
    return same


if __name__ == "__main__":
    if len(sys.argv) == 3 and sys.argv[1] == "record":
        record(Path(sys.argv[2]))
    elif len(sys.argv) == 4 and sys.argv[1] == "compare":
        sys.exit(0 if compare(Path(sys.argv[2]), Path(sys.argv[3])) else 1)
    else:
        sys.exit(__doc__)
