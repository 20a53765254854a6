"""PointNav episodes: the typed episode, Habitat's generator rules, and PointNav-v1 files.

Frames
    A :class:`PointNavEpisode` lives in OUR world frame (Z up, metres; yaw in radians,
    counter-clockwise from +X; see :mod:`pointnav_env.conventions`). Files use Habitat's
    PointNav-v1 schema in Habitat's Y-up frame; conversion happens only at the file edge.

Generation (Habitat's PointNav generator, rules in :class:`EpisodeRules`)
    Start uniformly on the navigable area of islands at least 1.5 m in radius; one distance
    field from the start; goal uniformly among the cells of the same island whose geodesic
    lies in [1 m, 30 m] (and in the requested difficulty band); an episode whose
    geodesic / Euclidean ratio is below 1.1 is kept only with probability
    ``20 * (ratio - 0.98)^2``; random heading. Difficulty bands (OccAnt): easy < 5 m <=
    medium < 10 m <= hard.

Start rotation (derivation)
    Habitat agents face -Z. A rotation of angle ``theta`` about Habitat's +Y maps the forward
    (0, 0, -1) to habitat (-sin theta, 0, -cos theta). Habitat (x, y, z) is our
    (x, -z, y), so that forward is ours (-sin theta, cos theta, 0) = (cos yaw, sin yaw, 0)
    with ``yaw = theta + pi/2``. The quaternion, stored ``[x, y, z, w]`` as Habitat does,
    is ``[0, sin(theta/2), 0, cos(theta/2)]``; a quaternion with theta = 0 (identity)
    therefore means yaw = pi/2 (facing our +Y).

CLI::

    python -m pointnav_env.episodes --split val --per-difficulty 10 [--num-scenes N]
        [--seed 0] [--out data/episodes/val.json.gz] [--catalog auto|none|PATH]
"""

from __future__ import annotations

import argparse
import gzip
import json
import math
import time
import warnings
from collections import Counter
from collections.abc import Callable, Iterable, Sequence
from dataclasses import asdict, dataclass, replace
from pathlib import Path
from typing import Any

import numpy as np

from pointnav_env.conventions import difficulty_of, habitat_to_world, world_to_habitat, wrap_angle
from pointnav_env.navmap import NavMap
from pointnav_env.provenance import provenance, write_atomic

DIFFICULTIES: tuple[str, str, str] = ("easy", "medium", "hard")
DIFFICULTY_BANDS: dict[str, tuple[float, float]] = {
    "easy": (0.0, 5.0), "medium": (5.0, 10.0), "hard": (10.0, math.inf)}
"""Geodesic band of each difficulty, metres, ``[low, high)`` (OccAnt's evaluation split)."""
METADATA_KEY = "indopointnav"
"""Top-level key of our metadata block in an episode file (Habitat ignores it)."""
_JITTER = 0.45  # goal jitter inside its cell, in cells (as NavMap.sample_navigable_point)


class EpisodeGenerationError(ValueError):
    """No episode satisfying the rules (and the requested difficulty) could be found."""


class EpisodeFileError(ValueError):
    """An episode file is malformed. ``problems`` maps episode id (or ``"#<index>"``) to the
    reason, for the episodes that could not be read."""

    def __init__(self, message: str, problems: dict[str, str] | None = None) -> None:
        super().__init__(message)
        self.problems: dict[str, str] = dict(problems or {})


# --- the episode --------------------------------------------------------------------------
@dataclass(frozen=True)
class PointNavEpisode:
    """One PointNav episode in OUR frame (Z up, metres, radians).

    Attributes:
        episode_id: non-empty id, unique within a file.
        scene_id: the scene (``"house/<seed>"`` or a scene file path).
        start_position: (x, y, z) world metres; z is the floor height.
        start_yaw: heading, radians, counter-clockwise from +X.
        goal_position: (x, y, z) world metres.
        geodesic_distance: start-to-goal geodesic, metres, > 0.
        difficulty: ``"easy" | "medium" | "hard"``, equal to ``difficulty_of(geodesic)``.
        goal_radius: Habitat's goal radius (m) or ``None`` (the task's success distance).
    """

    episode_id: str
    scene_id: str
    start_position: tuple[float, float, float]
    start_yaw: float
    goal_position: tuple[float, float, float]
    geodesic_distance: float
    difficulty: str
    goal_radius: float | None = None

    def __post_init__(self) -> None:
        eid = self.episode_id
        for name in ("episode_id", "scene_id"):
            value = getattr(self, name)
            if not isinstance(value, str) or not value:
                raise ValueError(f"episode {eid!r}: {name} must be a non-empty string, "
                                 f"got {value!r}")
        for name in ("start_position", "goal_position"):
            object.__setattr__(self, name, _vec3(getattr(self, name), eid, name))
        object.__setattr__(self, "start_yaw", _finite(self.start_yaw, eid, "start_yaw"))
        geo = _finite(self.geodesic_distance, eid, "geodesic_distance")
        if geo <= 0.0:
            raise ValueError(f"episode {eid!r}: geodesic_distance must be > 0 m, got {geo}")
        object.__setattr__(self, "geodesic_distance", geo)
        if self.difficulty not in DIFFICULTIES:
            raise ValueError(f"episode {eid!r}: difficulty must be one of {DIFFICULTIES}, "
                             f"got {self.difficulty!r}")
        if self.difficulty != difficulty_of(geo):
            raise ValueError(f"episode {eid!r}: difficulty {self.difficulty!r} disagrees with "
                             f"geodesic_distance {geo:.3f} m ({difficulty_of(geo)!r})")
        if self.goal_radius is not None:
            radius = _finite(self.goal_radius, eid, "goal_radius")
            if radius <= 0.0:
                raise ValueError(f"episode {eid!r}: goal_radius must be > 0 m or None, "
                                 f"got {radius}")
            object.__setattr__(self, "goal_radius", radius)

    @property
    def euclidean_distance(self) -> float:
        """Straight-line start-to-goal distance on the floor plane (m)."""
        return math.dist(self.start_position[:2], self.goal_position[:2])

    def to_dict(self) -> dict[str, Any]:
        """Plain dict in OUR frame (JSON-ready)."""
        d = asdict(self)
        d["start_position"], d["goal_position"] = list(self.start_position), list(
            self.goal_position)
        return d

    @classmethod
    def from_dict(cls, d: dict[str, Any]) -> PointNavEpisode:
        """Inverse of :meth:`to_dict`; unknown or missing keys raise ``ValueError``."""
        eid = d.get("episode_id", "?") if isinstance(d, dict) else "?"
        if not isinstance(d, dict):
            raise ValueError(f"episode {eid!r}: expected a dict, got {type(d).__name__}")
        names = set(cls.__dataclass_fields__)
        missing = sorted(names - {"goal_radius"} - set(d))
        unknown = sorted(set(d) - names)
        if missing or unknown:
            raise ValueError(f"episode {eid!r}: missing fields {missing}, unknown fields "
                             f"{unknown}")
        return cls(**d)


def _finite(value: Any, eid: str, name: str) -> float:
    if isinstance(value, bool) or not isinstance(value, (int, float, np.number)):
        raise ValueError(f"episode {eid!r}: {name} must be a number, got {value!r}")
    if not math.isfinite(float(value)):
        raise ValueError(f"episode {eid!r}: {name} must be finite, got {value!r}")
    return float(value)


def _vec3(value: Any, eid: str, name: str) -> tuple[float, float, float]:
    if isinstance(value, (str, bytes)) or not hasattr(value, "__len__") or len(value) != 3:
        raise ValueError(f"episode {eid!r}: {name} must be 3 numbers [x, y, z], got {value!r}")
    x, y, z = (_finite(v, eid, name) for v in value)
    return (x, y, z)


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


# --- generator rules ----------------------------------------------------------------------
@dataclass(frozen=True)
class EpisodeRules:
    """Habitat's PointNav generator rules, as named parameters.

    Attributes:
        min_island_radius: start and goal lie on an island at least this big, m
            (radius = sqrt(area / pi)).
        min_geodesic, max_geodesic: allowed geodesic range, m (both inclusive).
        ratio_threshold: geodesic / Euclidean ratio below which an episode is "too straight".
        ratio_keep_coef, ratio_keep_offset: such an episode is kept with probability
            ``coef * (ratio - offset)^2`` (0 for ratio <= offset).
        goals_per_start: goal candidates tried per start (Habitat's
            ``number_retries_per_target``).
        max_tries: candidate (start, goal) pairs tried before giving up; a start with no
            goal in the band counts as ``goals_per_start`` tries.
    """

    min_island_radius: float = 1.5
    min_geodesic: float = 1.0
    max_geodesic: float = 30.0
    ratio_threshold: float = 1.1
    ratio_keep_coef: float = 20.0
    ratio_keep_offset: float = 0.98
    goals_per_start: int = 10
    max_tries: int = 2000

    def __post_init__(self) -> None:
        if self.min_island_radius < 0 or self.ratio_keep_coef < 0:
            raise ValueError("min_island_radius and ratio_keep_coef must be >= 0")
        if not 0.0 < self.min_geodesic < self.max_geodesic:
            raise ValueError(f"need 0 < min_geodesic < max_geodesic, got {self.min_geodesic}, "
                             f"{self.max_geodesic}")
        if self.goals_per_start < 1 or self.max_tries < 1:
            raise ValueError("goals_per_start and max_tries must be >= 1")

    def keep_probability(self, ratio: float) -> float:
        """Probability of keeping an episode of geodesic / Euclidean ``ratio``."""
        if ratio >= self.ratio_threshold:
            return 1.0
        return min(1.0, self.ratio_keep_coef * max(0.0, ratio - self.ratio_keep_offset) ** 2)

    def window(self, difficulty: str | None) -> tuple[float, float]:
        """Geodesic range [low, high] (m) for a difficulty (``None``: any)."""
        if difficulty is None:
            return self.min_geodesic, self.max_geodesic
        if difficulty not in DIFFICULTY_BANDS:
            raise ValueError(f"unknown difficulty {difficulty!r}; valid: {DIFFICULTIES}")
        lo, hi = DIFFICULTY_BANDS[difficulty]
        return max(lo, self.min_geodesic), min(hi, self.max_geodesic)

    def accepts(self, geodesic: float, difficulty: str | None) -> bool:
        """Whether an exact geodesic (m) is in range and in the difficulty's band."""
        return (self.min_geodesic <= geodesic <= self.max_geodesic
                and (difficulty is None or difficulty_of(geodesic) == difficulty))


DEFAULT_RULES = EpisodeRules()


# --- generation ---------------------------------------------------------------------------
def sample_episode(navmap: NavMap, scene_id: str, rng: np.random.Generator,
                   rules: EpisodeRules = DEFAULT_RULES, difficulty: str | None = None,
                   episode_id: str = "0") -> PointNavEpisode:
    """Draw one episode by Habitat's rules (see the module docstring); every draw from ``rng``.

    Positions are world metres (z = the navmap's floor height); the stored geodesic is
    ``navmap.geodesic_distance(start, goal)`` for the exact points. Raises
    :class:`EpisodeGenerationError` naming the scene and difficulty if nothing is found
    within ``rules.max_tries`` candidate pairs, or if the scene cannot have such an episode.
    """
    lo, hi = rules.window(difficulty)
    what = f"scene {scene_id!r}: no {difficulty + ' ' if difficulty else ''}episode " \
           f"(geodesic in [{lo:g}, {hi:g}] m)"
    if lo > hi:
        raise EpisodeGenerationError(f"{what}: the rules leave an empty range")
    islands = _eligible_islands(navmap, rules)
    if not islands:
        biggest = max((i.radius for i in navmap.island_list), default=0.0)
        raise EpisodeGenerationError(f"{what}: no navigable island of radius >= "
                                     f"{rules.min_island_radius} m (largest {biggest:.2f} m)")
    tries = 0
    while tries < rules.max_tries and islands:
        label = _choose_island(islands, rng)
        start = navmap.sample_navigable_point(rng, label)
        field = navmap.distance_field(start)
        finite = np.isfinite(field)
        if 2.0 * float(field[finite].max()) < lo:  # island diameter <= 2 * eccentricity
            del islands[label]
            continue
        cells = np.flatnonzero(finite & (field >= lo) & (field <= hi))
        if cells.size == 0:
            tries += rules.goals_per_start
            continue
        for _ in range(min(rules.goals_per_start, rules.max_tries - tries)):
            tries += 1
            ep = _try_goal(navmap, scene_id, rng, rules, difficulty, episode_id, start, field,
                           cells)
            if ep is not None:
                return ep
    reason = f"none found within max_tries={rules.max_tries} candidate pairs" if islands \
        else "every island is too small for it"
    raise EpisodeGenerationError(f"{what}: {reason}")


def _eligible_islands(navmap: NavMap, rules: EpisodeRules) -> dict[int, float]:
    """Island label -> area (m^2) for the islands big enough to hold episodes."""
    return {i.label: i.area for i in navmap.island_list if i.radius >= rules.min_island_radius}


def _choose_island(islands: dict[int, float], rng: np.random.Generator) -> int:
    """An island with probability proportional to its area (a uniform start point)."""
    labels = list(islands)
    areas = np.array([islands[k] for k in labels])
    return labels[int(rng.choice(len(labels), p=areas / areas.sum()))]


def _try_goal(navmap: NavMap, scene_id: str, rng: np.random.Generator, rules: EpisodeRules,
              difficulty: str | None, episode_id: str, start: np.ndarray, field: np.ndarray,
              cells: np.ndarray) -> PointNavEpisode | None:
    """One goal candidate among ``cells`` (flat indices into the start's distance field),
    jittered inside its cell; the ratio rule's uniform draw is made once and applied to the
    field's estimate (cheap filter) and then to the exact geodesic."""
    k = int(cells[rng.integers(cells.size)])
    rc = np.array(divmod(k, navmap.grid.shape[1]), float)
    goal = navmap.grid.cell_to_world(rc + rng.uniform(-_JITTER, _JITTER, 2))
    u = float(rng.random())
    euclid = float(np.linalg.norm(goal - start[:2]))
    if euclid < 1e-9 or u >= rules.keep_probability(float(field.flat[k]) / euclid):
        return None
    geo = navmap.geodesic_distance(start, goal)
    if not math.isfinite(geo) or not rules.accepts(geo, difficulty) \
            or u >= rules.keep_probability(geo / euclid):
        return None
    z = float(navmap.topdown.floor_z)
    return PointNavEpisode(
        episode_id=episode_id, scene_id=scene_id,
        start_position=(float(start[0]), float(start[1]), z),
        start_yaw=float(rng.uniform(-math.pi, math.pi)),
        goal_position=(float(goal[0]), float(goal[1]), z),
        geodesic_distance=geo, difficulty=difficulty_of(geo))


def _generate_counts(navmap: NavMap, scene_id: str, rng: np.random.Generator,
                     counts: dict[str, int], rules: EpisodeRules, id_prefix: str = ""
                     ) -> tuple[list[PointNavEpisode], dict[str, str]]:
    """``counts[d]`` episodes of each difficulty, interleaved easy/medium/hard. Returns the
    episodes (ids ``id_prefix + k`` in order) and difficulty -> reason for the difficulties
    the scene could not provide (their remaining episodes are left out)."""
    want, out, failed = dict(counts), [], {}
    while any(n > 0 for d, n in want.items() if d not in failed):
        for d in DIFFICULTIES:
            if want.get(d, 0) <= 0 or d in failed:
                continue
            try:
                out.append(sample_episode(navmap, scene_id, rng, rules, d,
                                          f"{id_prefix}{len(out)}"))
                want[d] -= 1
            except EpisodeGenerationError as e:
                failed[d] = str(e)
    return out, failed


def _balanced_counts(n: int) -> dict[str, int]:
    """Episode i of n gets difficulty ``DIFFICULTIES[i % 3]``."""
    return {d: len(range(i, n, len(DIFFICULTIES))) for i, d in enumerate(DIFFICULTIES)}


def generate_episodes(navmap: NavMap, scene_id: str, rng: np.random.Generator, n: int,
                      rules: EpisodeRules = DEFAULT_RULES, balanced: bool = False,
                      id_prefix: str = "", skip_unavailable: bool = False
                      ) -> list[PointNavEpisode]:
    """``n`` episodes of one scene, ids ``f"{id_prefix}{k}"``.

    ``balanced=False``: any difficulty (Habitat's distribution). ``balanced=True``:
    difficulties cycle easy/medium/hard; a difficulty the scene cannot provide raises
    :class:`EpisodeGenerationError` with the counts, or with ``skip_unavailable=True`` its
    episodes are left out (fewer than ``n`` returned) and a ``UserWarning`` names them."""
    if n < 0:
        raise ValueError(f"n must be >= 0, got {n}")
    if not balanced:
        return [sample_episode(navmap, scene_id, rng, rules, None, f"{id_prefix}{k}")
                for k in range(n)]
    counts = _balanced_counts(n)
    episodes, failed = _generate_counts(navmap, scene_id, rng, counts, rules, id_prefix)
    if failed:
        got = {d: sum(e.difficulty == d for e in episodes) for d in DIFFICULTIES}
        summary = ", ".join(f"{d} {got[d]}/{counts[d]}" for d in DIFFICULTIES)
        missing = ", ".join(f"{counts[d] - got[d]} {d!r}" for d in failed)
        msg = (f"scene {scene_id!r} cannot provide {missing} episode(s) of a balanced set of "
               f"{n} (generated {summary}): " + "; ".join(failed.values()))
        if not skip_unavailable:
            raise EpisodeGenerationError(msg + " (pass skip_unavailable=True to skip them)")
        warnings.warn(f"skipped {msg}", UserWarning, stacklevel=2)
    return episodes


def split_quotas(num_scenes: int, per_difficulty: int) -> list[dict[str, int]]:
    """Round-robin share of ``per_difficulty`` episodes of each difficulty over scenes:
    episode j of difficulty index i goes to scene ``(3 j + i) % num_scenes``."""
    quotas = [{d: 0 for d in DIFFICULTIES} for _ in range(num_scenes)]
    for j in range(per_difficulty):
        for i, d in enumerate(DIFFICULTIES):
            quotas[(len(DIFFICULTIES) * j + i) % num_scenes][d] += 1
    return quotas


def _fill_pass(scene_ids: Sequence[str], quotas: Sequence[dict[str, int]], seed: int,
               pass_no: int, rules: EpisodeRules, navmap_fn: Callable[[str], NavMap],
               progress: bool, unable: dict[str, dict[str, str]]
               ) -> tuple[list[PointNavEpisode], dict[str, int]]:
    """One pass over scenes; what a scene cannot provide is carried to the next scene.
    Records ``unable[difficulty][scene_id] = reason``; returns the episodes and the
    per-difficulty shortfall left after the last scene."""
    from tqdm.auto import tqdm  # noqa: PLC0415

    carry = {d: 0 for d in DIFFICULTIES}
    out: list[PointNavEpisode] = []
    bar = tqdm(list(zip(scene_ids, quotas)), unit="scene", disable=not progress,
               desc=f"generating episodes: scenes (pass {pass_no + 1})")
    for i, (sid, quota) in enumerate(bar):
        want = {d: quota[d] + carry[d] for d in DIFFICULTIES if sid not in unable[d]}
        episodes: list[PointNavEpisode] = []
        if sum(want.values()) > 0:
            rng = np.random.default_rng([seed, pass_no, i])
            episodes, failed = _generate_counts(navmap_fn(sid), sid, rng, want, rules)
            for d, reason in failed.items():
                unable[d][sid] = reason
        for d in DIFFICULTIES:
            carry[d] += quota[d] - sum(e.difficulty == d for e in episodes)
        out += episodes
        bar.set_postfix({d: sum(e.difficulty == d for e in out) for d in DIFFICULTIES})
    return out, carry


def _default_navmap_fn(catalog: Any) -> Callable[[str], NavMap]:
    from pointnav_env.scene_sets import build_bundle  # noqa: PLC0415

    return lambda scene_id: build_bundle(scene_id, catalog=catalog).navmap


def generate_split_episodes(split: str, per_difficulty: int, num_scenes: int | None = None,
                            seed: int = 0, rules: EpisodeRules = DEFAULT_RULES,
                            catalog: Any = "auto", progress: bool = True,
                            navmap_fn: Callable[[str], NavMap] | None = None
                            ) -> list[PointNavEpisode]:
    """``per_difficulty`` episodes of each difficulty over a split's scenes, ids ``"0"...``.

    Scenes come from :func:`~pointnav_env.scene_sets.split_scene_ids`; their navmaps from
    ``build_bundle(scene_id, catalog=catalog).navmap`` (or ``navmap_fn(scene_id)``).
    Episodes are spread round-robin (:func:`split_quotas`); a scene that cannot provide a
    difficulty is skipped for it (its share moves to the next scenes; one ``UserWarning``
    lists such scenes). Raises :class:`EpisodeGenerationError` if the split as a whole
    cannot provide ``per_difficulty`` of some difficulty."""
    from pointnav_env.scene_sets import split_scene_ids  # noqa: PLC0415

    if per_difficulty < 1:
        raise ValueError(f"per_difficulty must be >= 1, got {per_difficulty}")
    scene_ids = split_scene_ids(split, num_scenes)
    navmap_fn = navmap_fn or _default_navmap_fn(catalog)
    unable: dict[str, dict[str, str]] = {d: {} for d in DIFFICULTIES}
    out, short = _fill_pass(scene_ids, split_quotas(len(scene_ids), per_difficulty), seed, 0,
                            rules, navmap_fn, progress, unable)
    if any(short.values()):  # the last scenes could not take their share: wrap around
        quotas, unplaced = _refill_quotas(scene_ids, short, unable)
        more, short = _fill_pass(scene_ids, quotas, seed, 1, rules, navmap_fn, progress,
                                 unable)
        out += more
        short = {d: short[d] + unplaced[d] for d in DIFFICULTIES}
    _report_unable(split, scene_ids, short, unable)
    return [replace(e, episode_id=str(k)) for k, e in enumerate(out)]


def _refill_quotas(scene_ids: Sequence[str], short: dict[str, int],
                   unable: dict[str, dict[str, str]]
                   ) -> tuple[list[dict[str, int]], dict[str, int]]:
    """Spread a shortfall round-robin over the scenes not known to be unable; returns the
    quotas and what no scene can take."""
    quotas = [{d: 0 for d in DIFFICULTIES} for _ in scene_ids]
    unplaced = {d: 0 for d in DIFFICULTIES}
    for d, n in short.items():
        able = [i for i, s in enumerate(scene_ids) if s not in unable[d]]
        if not able:
            unplaced[d] = n
        for j in range(n if able else 0):
            quotas[able[j % len(able)]][d] += 1
    return quotas, unplaced


def _report_unable(split: str, scene_ids: Sequence[str], short: dict[str, int],
                   unable: dict[str, dict[str, str]]) -> None:
    """Raise for a shortfall of the whole split; warn about skipped scenes."""
    lacking = {d: n for d, n in short.items() if n > 0}
    if lacking:
        parts = [f"{n} {d!r} short ({len(unable[d])} of {len(scene_ids)} scenes cannot "
                 f"provide {d!r})" for d, n in lacking.items()]
        example = next(iter(unable[next(iter(lacking))].values()), "")
        raise EpisodeGenerationError(f"split {split!r} ({len(scene_ids)} scenes) cannot "
                                     f"provide the episodes asked for: {'; '.join(parts)}. "
                                     f"{example}")
    skipped = {d: sorted(s) for d, s in unable.items() if s}
    if skipped:
        listing = "; ".join(f"{d}: {', '.join(s)}" for d, s in skipped.items())
        warnings.warn(f"split {split!r}: scenes skipped for a difficulty they cannot provide "
                      f"(their share went to other scenes): {listing}", UserWarning,
                      stacklevel=3)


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
    if not doc["episodes"] and doc.get("content_scenes_path"):
        raise EpisodeFileError(f"{path}: a Habitat split index whose episodes are in per-scene "
                               f"files ({doc['content_scenes_path']}); load those instead")
    return doc


def load_episodes(path: str | Path) -> list[PointNavEpisode]:
    """Read a Habitat PointNav-v1 file (ours or Habitat's) into episodes in OUR frame.

    Every episode is checked; if any is bad, :class:`EpisodeFileError` lists them all by
    episode id (``"#<index>"`` when the id is unusable or repeated) with the reason."""
    path = Path(path)
    doc = read_episode_file(path)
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


# --- CLI ----------------------------------------------------------------------------------
def _parse_args(argv: Sequence[str] | None) -> argparse.Namespace:
    from pointnav_env.scene_sets import SPLITS  # noqa: PLC0415

    p = argparse.ArgumentParser(prog="python -m pointnav_env.episodes",
                                description="Generate a PointNav episode file for a split.")
    p.add_argument("--split", required=True, choices=SPLITS)
    p.add_argument("--per-difficulty", type=int, required=True,
                   help="episodes of each difficulty (easy, medium, hard)")
    p.add_argument("--num-scenes", type=int, default=None, help="default: the split's size")
    p.add_argument("--seed", type=int, default=0)
    p.add_argument("--out", type=Path, default=None,
                   help="output file (default data/episodes/{split}.json.gz)")
    p.add_argument("--catalog", default="auto", help="furniture catalog: auto, none or a path")
    p.add_argument("--no-progress", action="store_true", help="no progress bar")
    return p.parse_args(argv)


def main(argv: Sequence[str] | None = None) -> int:
    """CLI entry: generate, save, print counts per difficulty and the output path."""
    from pointnav_env.scene_sets import split_scene_ids  # noqa: PLC0415

    args = _parse_args(argv)
    out = args.out or Path("data") / "episodes" / f"{args.split}.json.gz"
    t0 = time.perf_counter()
    episodes = generate_split_episodes(args.split, args.per_difficulty, args.num_scenes,
                                       args.seed, catalog=args.catalog,
                                       progress=not args.no_progress)
    counts = {d: sum(e.difficulty == d for e in episodes) for d in DIFFICULTIES}
    meta = {"split": args.split, "per_difficulty": args.per_difficulty,
            "num_scenes": len(split_scene_ids(args.split, args.num_scenes)), "seed": args.seed,
            "catalog": str(args.catalog), "rules": asdict(DEFAULT_RULES), "counts": counts}
    save_episodes(out, episodes, metadata=meta)
    for d, n in counts.items():
        print(f"{d:>6}: {n}")
    print(f"{len(episodes)} episodes from {meta['num_scenes']} scenes in "
          f"{time.perf_counter() - t0:.1f} s -> {out}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
