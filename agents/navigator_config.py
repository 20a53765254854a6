"""The navigator's rules (:class:`NavigatorConfig`) and their overrides from the command line
(:func:`navigator_config`); defaults chosen on ``train`` houses (docs/design.md, "The agent")."""

from __future__ import annotations

import dataclasses
from dataclasses import dataclass, field
from typing import Any

from agents.depth_odometry import DepthOdometryConfig
from agents.global_map import GlobalMapConfig
from agents.planner import PlanConfig
from agents.pose_correction import PoseCorrectionConfig
from agents.pose_estimation import POSE_ESTIMATORS
from pointnav_env.conventions import FORWARD_STEP, TURN_ANGLE_DEG


@dataclass(frozen=True)
class NavigatorConfig:
    """The navigator's rules; defaults chosen on ``train`` houses (docs/design.md, "The agent")."""

    forward_step: float = FORWARD_STEP       # m, the env's
    turn_angle_deg: float = TURN_ANGLE_DEG   # the env's
    # m, STOP when the goal estimate is this close: 0.2 m in OccAnt, less a margin because the
    # success check measures a geodesic on a 5 cm grid, which reads up to ~2 cm more than the
    # straight line (0.2 m stopped 5 of 90 oracle episodes at 0.20-0.21 m)
    stop_distance: float = 0.15
    initial_turns: int = 3
    # OccAnt turns left; turning toward the goal's side maps the way it will take and saves
    # turning back (chosen on train houses)
    initial_turns_toward_goal: bool = True
    replan_every: int = 25
    local_goal_distance: float = 0.25        # m along the path
    reach_distance: float = 0.15             # m, the local goal counts as reached
    collision_ratio: float = 0.7             # a forward step shorter than this x step collided
    collision_length: int = 2                # cells
    collision_width_step: int = 2            # cells wider per forward step that moved < a cell
    collision_width_max: int = 9
    collision_moved_cell: float = 0.05       # m, "moved less than a cell" (OccAnt)
    recovery_every: int = 10                 # steps between recovery goals
    stuck_collisions: int = 4                # this many collisions ...
    stuck_window: int = 40                   # ... within this many steps: escape, back along
    backtrack_distance: float = 0.5          # m of its own way back (else behind the heading)
    backtrack_keep: int = 20                 # forward moves remembered for that
    forget_after: int = 30                   # steps; boxed in: forget older collision marks
    # per plan, also plan on the collision marks alone and count whether the mapper's map
    # changed the local goal (the episode records' mapper_changed_plans); costs one A*
    measure_mapper: bool = True
    agent_radius: float = 0.1                # m, the collision patch's offset ahead
    map: GlobalMapConfig = field(default_factory=GlobalMapConfig)
    plan: PlanConfig = field(default_factory=PlanConfig)
    # the pose the navigator believes, for the noisy setting: "none" (the pose sensor's
    # odometry), "scan" (each local map matched against the global map,
    # agents.pose_correction) or "depth" (depth odometry fused with the odometry,
    # agents.depth_odometry; needs the depth sensor) or "depth+scan" (the depth odometry's
    # increment predicts, the scan match corrects) or "depth+depthmap" (as depth+scan, but
    # the depth projection is matched against a map of depth projections, not the mapper's
    # maps; agents.pose_estimation). pose_correction=True is the old spelling of "scan".
    pose_estimator: str = "none"
    pose_correction: bool = False
    pose_search: PoseCorrectionConfig = field(default_factory=PoseCorrectionConfig)
    depth_odometry: DepthOdometryConfig = field(default_factory=DepthOdometryConfig)
    odometry_noise: float = 1.0              # the odometry noise the depth prior assumes

    def __post_init__(self) -> None:
        if self.pose_estimator not in POSE_ESTIMATORS:
            raise ValueError(f"unknown pose_estimator {self.pose_estimator!r}; valid: "
                             f"{', '.join(POSE_ESTIMATORS)}")

    @property
    def pose_source(self) -> str:
        """The estimator in use ("scan" also when ``pose_correction`` is set)."""
        return "scan" if self.pose_correction and self.pose_estimator == "none" \
            else self.pose_estimator


def navigator_config(overrides: dict[str, Any] | None = None) -> NavigatorConfig:
    """A :class:`NavigatorConfig` with ``overrides`` applied: flat keys for its own fields
    (``{"stop_distance": 0.2}``), dotted keys for the nested ones (``{"plan.block_cells": 2,
    "map.aggregation": "max"}``). String values are converted to the field's type, so the
    pairs of a command line (``--nav plan.block_cells=2``) can be passed as they are."""
    top: dict[str, Any] = {}
    nested: dict[str, dict[str, Any]] = {}
    for key, value in (overrides or {}).items():
        head, _, rest = key.partition(".")
        if rest:
            nested.setdefault(head, {})[rest] = value
        else:
            top[key] = value
    base = NavigatorConfig()
    fields = {f.name: f for f in dataclasses.fields(NavigatorConfig)}
    for name, sub in nested.items():
        if name not in fields or not dataclasses.is_dataclass(getattr(base, name)):
            raise ValueError(f"unknown navigator setting {name!r}.*; nested settings: "
                             + ", ".join(f for f in fields
                                         if dataclasses.is_dataclass(getattr(base, f))))
        top[name] = _replace_typed(getattr(base, name), sub)
    return _replace_typed(base, top)


def _replace_typed(obj: Any, values: dict[str, Any]) -> Any:
    """``dataclasses.replace`` converting strings to the current values' types."""
    names = {f.name for f in dataclasses.fields(obj)}
    out = {}
    for key, value in values.items():
        if key not in names:
            raise ValueError(f"unknown setting {key!r} of {type(obj).__name__}; valid: "
                             + ", ".join(sorted(names)))
        current = getattr(obj, key)
        if isinstance(value, str) and not isinstance(current, str):
            if isinstance(current, bool):
                if value.lower() not in ("true", "false", "1", "0"):
                    raise ValueError(f"{key} must be true or false, got {value!r}")
                value = value.lower() in ("true", "1")
            else:
                value = type(current)(value)
        out[key] = value
    return dataclasses.replace(obj, **out)
