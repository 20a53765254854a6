"""PointNav episodes: the typed episode, Habitat's generator rules, and PointNav-v1 files.

Frames
    A :class:`PointNavEpisode` lives in OUR world frame (Z up, metres; yaw in radians,
    counter-clockwise from +X; see :mod:`pointnav_env.conventions`). Files use Habitat's
    PointNav-v1 schema in Habitat's Y-up frame; conversion happens only at the file edge.

Generation
    Habitat's PointNav generator (rules in :class:`EpisodeRules`, difficulty bands after
    OccAnt): see :mod:`pointnav_env.episode_sampling`.

Start rotation
    Habitat's ``start_rotation`` quaternion and our yaw (the derivation is in
    :mod:`pointnav_env.episode_io`).

CLI::

    python -m pointnav_env.episodes --split val --per-difficulty 10 [--num-scenes N]
        [--seed 0] [--out data/episodes/val.json.gz] [--catalog auto|none|PATH]

This is the public entry: every name is importable from here. The episode type, the
difficulties and the errors are in :mod:`pointnav_env.episode_types`; the Habitat frame and
PointNav-v1 files in :mod:`pointnav_env.episode_io`; the rules, sampling and split
generation in :mod:`pointnav_env.episode_sampling`; the CLI in
:mod:`pointnav_env.episode_cli`.
"""

# ruff: noqa: F401 - re-exports: every name stays importable from here

from __future__ import annotations

from pointnav_env.episode_cli import _parse_args, main
from pointnav_env.episode_io import (
    METADATA_KEY,
    _habitat_point,
    _problem_key,
    episode_from_habitat,
    episode_to_habitat,
    habitat_quaternion_to_yaw,
    load_episodes,
    load_metadata,
    read_episode_file,
    save_episodes,
    validate_on_navmap,
    yaw_to_habitat_quaternion,
)
from pointnav_env.episode_sampling import (
    _JITTER,
    DEFAULT_RULES,
    EpisodeRules,
    _balanced_counts,
    _choose_island,
    _default_navmap_fn,
    _eligible_islands,
    _fill_pass,
    _generate_counts,
    _refill_quotas,
    _report_unable,
    _try_goal,
    generate_episodes,
    generate_split_episodes,
    sample_episode,
    split_quotas,
)
from pointnav_env.episode_types import (
    DIFFICULTIES,
    DIFFICULTY_BANDS,
    EpisodeFileError,
    EpisodeGenerationError,
    PointNavEpisode,
    _finite,
    _vec3,
)

if __name__ == "__main__":
    raise SystemExit(main())
