"""Habitat's frame and PointNav-v1 files: episodes to and from Habitat's dicts, reading and
writing ``.json.gz`` / ``.json`` episode files, and checking episodes against a navmap.

Frames
    A :class:`~pointnav_env.episode_types.PointNavEpisode` lives in OUR world frame; files
    use Habitat's PointNav-v1 schema in Habitat's Y-up frame; conversion happens only here,
    at the file edge.

Start rotation (derivation)
    Habitat agents face -Z. A rotation of angle ``theta`` about Habitat's +Y maps the forward
    (0, 0, -1) to habitat (-sin theta, 0, -cos theta). Habitat (x, y, z) is our
    (x, -z, y), so that forward is ours (-sin theta, cos theta, 0) = (cos yaw, sin yaw, 0)
    with ``yaw = theta + pi/2``. The quaternion, stored ``[x, y, z, w]`` as Habitat does,
    is ``[0, sin(theta/2), 0, cos(theta/2)]``; a quaternion with theta = 0 (identity)
    therefore means yaw = pi/2 (facing our +Y).
"""

from __future__ import annotations

import gzip
import json
import math
from collections import Counter
from collections.abc import Iterable, Sequence
from pathlib import Path
from typing import Any

import numpy as np

from pointnav_env.conventions import difficulty_of, habitat_to_world, world_to_habitat, wrap_angle
from pointnav_env.episode_types import EpisodeFileError, PointNavEpisode, _finite, _vec3
from pointnav_env.navmap import NavMap
from pointnav_env.provenance import provenance, write_atomic

METADATA_KEY = "indopointnav"
"""Top-level key of our metadata block in an episode file (Habitat ignores it)."""


# --- Habitat rotation and frame -----------------------------------------------------------
def yaw_to_habitat_quaternion(yaw: float) -> list[float]:
    """Our yaw (rad, CCW from +X, Z-up) -> Habitat start_rotation ``[x, y, z, w]``: a rotation
    of ``theta = yaw - pi/2`` about Habitat's +Y (see the module docstring)."""
    theta = float(wrap_angle(yaw - math.pi / 2.0))
    return [0.0, math.sin(theta / 2.0), 0.0, math.cos(theta / 2.0)]


def habitat_quaternion_to_yaw(q: Sequence[float]) -> float:
    """Habitat start_rotation ``[x, y, z, w]`` -> our yaw in [-pi, pi).

    General quaternions are accepted: the rotated forward (0, 0, -1) is projected onto the
    floor. Raises ``ValueError`` for a non-quaternion or a forward pointing straight up or
    down."""
    if isinstance(q, (str, bytes)) or not hasattr(q, "__len__") or len(q) != 4:
        raise ValueError(f"start_rotation must be 4 numbers [x, y, z, w], got {q!r}")
    if not all(isinstance(c, (int, float, np.number)) and not isinstance(c, bool)
               and math.isfinite(float(c)) for c in q):
        raise ValueError(f"start_rotation must be 4 finite numbers [x, y, z, w], got {q!r}")
    v = np.array(q, dtype=np.float64)
    norm = float(np.linalg.norm(v))
    if norm < 1e-9:
        raise ValueError(f"start_rotation {list(q)} is not a rotation (zero norm)")
    x, y, z, w = v / norm
    # forward = R(q) @ (0, 0, -1) = -(third column of R), Habitat frame
    fx, fz = -2.0 * (x * z + w * y), -(1.0 - 2.0 * (x * x + y * y))
    if math.hypot(fx, fz) < 1e-6:
        raise ValueError(f"start_rotation {list(q)} faces straight up or down")
    return float(wrap_angle(math.atan2(-fz, fx)))  # ours: (x, y) = (fx, -fz)


def episode_to_habitat(ep: PointNavEpisode) -> dict[str, Any]:
    """One episode as a Habitat PointNav-v1 dict (Y-up positions; ``info.difficulty`` ours)."""
    return {
        "episode_id": ep.episode_id, "scene_id": ep.scene_id,
        "start_position": world_to_habitat(np.array(ep.start_position)).tolist(),
        "start_rotation": yaw_to_habitat_quaternion(ep.start_yaw),
        "goals": [{"position": world_to_habitat(np.array(ep.goal_position)).tolist(),
                   "radius": ep.goal_radius}],
        "info": {"geodesic_distance": ep.geodesic_distance, "difficulty": ep.difficulty},
    }


def episode_from_habitat(d: dict[str, Any]) -> PointNavEpisode:
    """A Habitat PointNav-v1 episode dict -> :class:`PointNavEpisode` in our frame.

    Without ``info.difficulty`` (real Habitat files) it is derived from
    ``info.geodesic_distance``. Raises ``ValueError`` naming what is wrong."""
    if not isinstance(d, dict):
        raise ValueError(f"an episode must be a JSON object, got {type(d).__name__}")
    missing = [k for k in ("episode_id", "scene_id", "start_position", "start_rotation",
                           "goals") if k not in d]
    if missing:
        raise ValueError(f"missing {', '.join(missing)}")
    goals, info = d["goals"], d.get("info")
    if not isinstance(goals, list) or len(goals) != 1 or not isinstance(goals[0], dict) \
            or "position" not in goals[0]:
        raise ValueError("goals must be a list of exactly one {'position': [x, y, z]}")
    if not isinstance(info, dict) or info.get("geodesic_distance") is None:
        raise ValueError("info.geodesic_distance is missing (needed for the difficulty)")
    eid = d["episode_id"]
    eid = str(eid) if isinstance(eid, (str, int)) and not isinstance(eid, bool) else eid
    geo = _finite(info["geodesic_distance"], str(eid), "info.geodesic_distance")
    return PointNavEpisode(
        episode_id=eid, scene_id=d["scene_id"],
        start_position=_habitat_point(d["start_position"], eid, "start_position"),
        start_yaw=habitat_quaternion_to_yaw(d["start_rotation"]),
        goal_position=_habitat_point(goals[0]["position"], eid, "goals[0].position"),
        geodesic_distance=geo, difficulty=info.get("difficulty") or difficulty_of(geo),
        goal_radius=goals[0].get("radius"))


def _habitat_point(p: Any, eid: Any, name: str) -> tuple[float, float, float]:
    x, y, z = habitat_to_world(np.array(_vec3(p, str(eid), name))).tolist()
    return (x, y, z)


# --- files --------------------------------------------------------------------------------
def save_episodes(path: str | Path, episodes: Iterable[PointNavEpisode],
                  metadata: dict[str, Any] | None = None) -> Path:
    """Write episodes atomically as a Habitat PointNav-v1 file (Y-up frame).

    ``.json.gz`` is gzip-compressed (reproducible bytes), ``.json`` plain. ``metadata`` (e.g.
    rules, seed) goes into a top-level ``"indopointnav"`` block with :func:`provenance`
    (code version, machine, command); Habitat ignores the block. Duplicate episode ids raise
    ``ValueError``."""
    path = Path(path)
    if not (path.name.endswith(".json.gz") or path.suffix == ".json"):
        raise ValueError(f"episode file must end in .json.gz or .json, got {path}")
    episodes = list(episodes)
    dupes = sorted(i for i, n in Counter(e.episode_id for e in episodes).items() if n > 1)
    if dupes:
        raise ValueError(f"duplicate episode ids {dupes[:10]} in {path}")
    doc: dict[str, Any] = {"episodes": [episode_to_habitat(e) for e in episodes]}
    if metadata is not None:
        doc[METADATA_KEY] = {"format": "habitat-pointnav-v1", "frame": "habitat Y-up",
                             "num_episodes": len(episodes), "provenance": provenance(metadata)}
    if path.suffix == ".json":
        return write_atomic(path, json.dumps(doc, indent=1) + "\n")
    return write_atomic(path, gzip.compress(json.dumps(doc).encode(), mtime=0))


def read_episode_file(path: str | Path) -> dict[str, Any]:
    """The decoded JSON document of an episode file (gzip detected by content).

    Raises ``FileNotFoundError`` naming a missing file and :class:`EpisodeFileError` for
    corrupt gzip, invalid JSON or a document without an ``"episodes"`` list."""
    path = Path(path)
    if not path.is_file():
        raise FileNotFoundError(f"episode file not found: {path}")
    raw = path.read_bytes()
    try:
        if raw[:2] == b"\x1f\x8b":
            raw = gzip.decompress(raw)
        doc = json.loads(raw.decode("utf-8"))
    except (OSError, EOFError, UnicodeDecodeError, json.JSONDecodeError) as e:
        raise EpisodeFileError(f"{path}: not a valid (gzip) JSON episode file: {e}") from e
    if not isinstance(doc, dict) or not isinstance(doc.get("episodes"), list):
        found = type(doc).__name__ if not isinstance(doc, dict) else f"keys {sorted(doc)}"
        raise EpisodeFileError(f"{path}: expected a JSON object with an 'episodes' list "
                               f"(Habitat PointNav-v1), found {found}")
    return doc


def load_episodes(path: str | Path, allow_empty: bool = False) -> list[PointNavEpisode]:
    """Read a Habitat PointNav-v1 file (ours or Habitat's) into episodes in OUR frame.

    Every episode is checked; if any is bad, :class:`EpisodeFileError` lists them all by
    episode id (``"#<index>"`` when the id is unusable or repeated) with the reason. A file
    without episodes is an error (a Habitat split index whose episodes live in
    ``content/``: read it with :func:`pointnav_env.habitat_dataset.load_dataset`) unless
    ``allow_empty``."""
    path = Path(path)
    doc = read_episode_file(path)
    if not doc["episodes"] and not allow_empty:
        content = path.parent / "content"
        hint = (f"; its episodes are in the per-scene files of {content}: pass the split file "
                "as a dataset (gym.make(..., episodes=PATH) or experiments.pointnav "
                "--episodes PATH read content/ as Habitat does)" if content.is_dir()
                else "; generate episodes with `python -m pointnav_env.episodes`")
        raise EpisodeFileError(f"{path}: the file holds no episodes{hint}")
    episodes, problems, seen = [], {}, set()
    for index, raw in enumerate(doc["episodes"]):
        key, repeated = _problem_key(raw, index, seen)
        try:
            episode = episode_from_habitat(raw)
        except ValueError as e:
            problems[key] = str(e)
            continue
        if repeated:
            problems[key] = f"episode id {episode.episode_id!r} is repeated"
        else:
            episodes.append(episode)
    if problems:
        listing = "\n".join(f"  {k}: {v}" for k, v in problems.items())
        raise EpisodeFileError(f"{path}: {len(problems)} of {len(doc['episodes'])} episodes "
                               f"are bad:\n{listing}", problems)
    return episodes


def load_metadata(path: str | Path) -> dict[str, Any] | None:
    """The ``"indopointnav"`` metadata block of an episode file, or ``None``."""
    return read_episode_file(path).get(METADATA_KEY)


def _problem_key(raw: Any, index: int, seen: set[str]) -> tuple[str, bool]:
    """How an episode is named in errors (its id, else ``"#index"``) and whether its id
    was seen before in the file (then ``"#index (id)"``)."""
    eid = raw.get("episode_id") if isinstance(raw, dict) else None
    usable = isinstance(eid, (str, int)) and not isinstance(eid, bool) and str(eid) != ""
    if not usable:
        return f"#{index}", False
    if str(eid) in seen:
        return f"#{index} ({eid})", True
    seen.add(str(eid))
    return str(eid), False


def validate_on_navmap(episodes: Iterable[PointNavEpisode], navmap: NavMap,
                       rel_tol: float = 0.05, abs_tol: float = 0.1) -> dict[str, str]:
    """Episode id -> problem for episodes that do not fit ``navmap`` (world frame): start or
    goal not navigable, goal unreachable from the start, or a stored geodesic off the
    recomputed one by more than ``rel_tol * recomputed + abs_tol`` metres. Empty if all fit."""
    problems: dict[str, str] = {}
    for ep in episodes:
        found = [f"{name} {tuple(round(v, 3) for v in p[:2])} is not navigable"
                 for name, p in (("start", ep.start_position), ("goal", ep.goal_position))
                 if not navmap.is_navigable(p[:2])]
        if not found:
            geo = navmap.geodesic_distance(ep.start_position[:2], ep.goal_position[:2])
            if not math.isfinite(geo):
                found.append("goal unreachable from start")
            elif abs(geo - ep.geodesic_distance) > rel_tol * geo + abs_tol:
                found.append(f"stored geodesic {ep.geodesic_distance:.3f} m, recomputed "
                             f"{geo:.3f} m")
        if found:
            problems[ep.episode_id] = "; ".join(found)
    return problems
