"""Where the env's episodes come from: a list (an episode file) or a generator that draws
episodes on the fly in a split's scenes, switching scene every few episodes."""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from pointnav_env.episode_types import DIFFICULTIES
from pointnav_env.episodes import (
    EpisodeGenerationError,
    EpisodeRules,
    PointNavEpisode,
    sample_episode,
)


@dataclass
class EpisodeList:
    """Episodes in order, cycling; ``shuffle`` reorders each pass with the env's generator."""

    episodes: list[PointNavEpisode]
    shuffle: bool = False
    _order: list[int] = field(default_factory=list)
    _pos: int = 0

    def __post_init__(self) -> None:
        if not self.episodes:
            raise ValueError("the episode list is empty; generate episodes with "
                             "`python -m pointnav_env.episodes` or pass a split instead")

    def restart(self) -> None:
        """Back to the first episode (a seeded reset starts the sequence anew)."""
        self._order, self._pos = [], 0

    def next(self, rng: np.random.Generator, navmap_of) -> PointNavEpisode:
        if self._pos >= len(self._order):
            self._order = (list(rng.permutation(len(self.episodes))) if self.shuffle
                           else list(range(len(self.episodes))))
            self._pos = 0
        ep = self.episodes[self._order[self._pos]]
        self._pos += 1
        return ep

    @property
    def scene_ids(self) -> list[str]:
        return sorted({e.scene_id for e in self.episodes})


@dataclass
class EpisodeGenerator:
    """Random episodes in ``scene_ids``: a new scene (drawn at random) every
    ``episodes_per_scene`` episodes; with ``balanced`` the difficulties take turns."""

    scene_ids: list[str]
    rules: EpisodeRules = field(default_factory=EpisodeRules)
    episodes_per_scene: int = 10
    balanced: bool = False
    _scene: str | None = None
    _count: int = 0

    def __post_init__(self) -> None:
        if not self.scene_ids:
            raise ValueError("no scenes to draw episodes from")
        if self.episodes_per_scene < 1:
            raise ValueError("episodes_per_scene must be >= 1")

    def restart(self) -> None:
        """Forget the current scene and count (a seeded reset starts the sequence anew)."""
        self._scene, self._count = None, 0

    def next(self, rng: np.random.Generator, navmap_of) -> PointNavEpisode:
        """Draw the next episode; ``navmap_of(scene_id)`` gives a scene's NavMap. A scene
        that cannot provide the wanted difficulty (a small house has no hard episodes) is
        swapped for another, up to 8 times."""
        if self._scene is None or self._count % self.episodes_per_scene == 0:
            self._scene = self.scene_ids[int(rng.integers(len(self.scene_ids)))]
        difficulty = DIFFICULTIES[self._count % 3] if self.balanced else None
        self._count += 1
        for attempt in range(8):
            try:
                return sample_episode(navmap_of(self._scene), self._scene, rng, self.rules,
                                      difficulty=difficulty,
                                      episode_id=f"{self._scene}:{self._count}")
            except EpisodeGenerationError:
                if attempt == 7 or len(self.scene_ids) == 1:
                    raise
                self._scene = self.scene_ids[int(rng.integers(len(self.scene_ids)))]
        raise AssertionError("unreachable")
