"""Episode files shipped with the package, so that the standard runs start at once.

``python -m experiments.pointnav`` generates its episodes with Habitat's rules
(:func:`pointnav_env.episodes.generate_split_episodes`), which takes a minute or two on 20
houses. The files in ``pointnav_env/episode_files/`` hold exactly what that generator gives
for the runs the README uses (``tests/test_shipped_episodes.py`` regenerates them, marked
slow); :func:`shipped_episode_file` returns the one matching a request, or None.

File names: ``<split>_scenes<N>_per<K>_seed<S>.json.gz``.
"""

from __future__ import annotations

from importlib import resources
from pathlib import Path

SHIPPED_DIR = "episode_files"


def shipped_name(split: str, num_scenes: int, per_difficulty: int, seed: int) -> str:
    """The file name a shipped episode set of these parameters has."""
    return f"{split}_scenes{num_scenes}_per{per_difficulty}_seed{seed}.json.gz"


def shipped_episode_file(split: str, num_scenes: int, per_difficulty: int, seed: int
                         ) -> Path | None:
    """Path of the shipped file for (split, num_scenes, per_difficulty, seed), or None."""
    path = Path(str(resources.files("pointnav_env") / SHIPPED_DIR /
                    shipped_name(split, num_scenes, per_difficulty, seed)))
    return path if path.is_file() else None


def shipped_episode_sets() -> list[str]:
    """Names of every shipped episode file."""
    folder = Path(str(resources.files("pointnav_env") / SHIPPED_DIR))
    return sorted(p.name for p in folder.glob("*.json.gz")) if folder.is_dir() else []
