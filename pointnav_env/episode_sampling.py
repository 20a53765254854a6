"""PointNav episode generation: Habitat's generator rules (:class:`EpisodeRules`), sampling
one episode, a scene's episodes, and a split's episodes spread over its scenes.

Generation (Habitat's PointNav generator, rules in :class:`EpisodeRules`)
    Start uniformly on the navigable area of islands at least 1.5 m in radius; one distance
    field from the start; goal uniformly among the cells of the same island whose geodesic
    lies in [1 m, 30 m] (and in the requested difficulty band); an episode whose
    geodesic / Euclidean ratio is below 1.1 is kept only with probability
    ``20 * (ratio - 0.98)^2``; random heading. Difficulty bands (OccAnt): easy < 5 m <=
    medium < 10 m <= hard.
"""

from __future__ import annotations

import math
import warnings
from collections.abc import Callable, Sequence
from dataclasses import dataclass, replace
from typing import Any

import numpy as np

from pointnav_env.conventions import difficulty_of
from pointnav_env.episode_types import (
    DIFFICULTIES,
    DIFFICULTY_BANDS,
    EpisodeGenerationError,
    PointNavEpisode,
)
from pointnav_env.navmap import NavMap

_JITTER = 0.45  # goal jitter inside its cell, in cells (as NavMap.sample_navigable_point)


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
            ep = _try_goal(navmap, scene_id, rng, rules, difficulty, episode_id,
                                    start, field, cells)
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
    from tqdm.auto import tqdm

    carry = {d: 0 for d in DIFFICULTIES}
    out: list[PointNavEpisode] = []
    bar = tqdm(list(zip(scene_ids, quotas, strict=False)), unit="scene", disable=not progress,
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
    from pointnav_env.scene_sets import build_bundle

    return lambda scene_id: build_bundle(scene_id, catalog=catalog).navmap


def generate_split_episodes(split: str, per_difficulty: int, num_scenes: int | None = None,
                            seed: int = 0, rules: EpisodeRules = DEFAULT_RULES,
                            catalog: Any = "auto", progress: bool = True,
                            navmap_fn: Callable[[str], NavMap] | None = None,
                            world: str = "v1") -> list[PointNavEpisode]:
    """``per_difficulty`` episodes of each difficulty over a split's scenes (houses of
    ``world``), ids ``"0"...``.

    Scenes come from :func:`~pointnav_env.scene_sets.split_scene_ids`; their navmaps from
    ``build_bundle(scene_id, catalog=catalog).navmap`` (or ``navmap_fn(scene_id)``).
    Episodes are spread round-robin (:func:`split_quotas`); a scene that cannot provide a
    difficulty is skipped for it (its share moves to the next scenes; one ``UserWarning``
    lists such scenes). Raises :class:`EpisodeGenerationError` if the split as a whole
    cannot provide ``per_difficulty`` of some difficulty."""
    from pointnav_env.scene_sets import split_scene_ids

    if per_difficulty < 1:
        raise ValueError(f"per_difficulty must be >= 1, got {per_difficulty}")
    scene_ids = split_scene_ids(split, num_scenes, world)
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
