"""The PointNav episode type: :class:`PointNavEpisode` in OUR world frame (Z up, metres; yaw
in radians, counter-clockwise from +X; see :mod:`pointnav_env.conventions`), the difficulties
and their geodesic bands, and the episode errors."""

from __future__ import annotations

import math
from dataclasses import asdict, dataclass
from typing import Any

import numpy as np

# re-exported: the episode modules import them from here
from pointnav_env.conventions import DIFFICULTIES, DIFFICULTY_BANDS, difficulty_of  # noqa: F401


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
