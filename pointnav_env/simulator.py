"""The agent in a scene: its pose, Habitat-style discrete motion with collisions against the
navigable map, and the camera frame at the current pose (rendered once per pose).

Motion: a forward step advances along the heading in sub-steps of ``collision_step`` metres
and stops at the last navigable position (``collided``); with ``allow_sliding`` the blocked
remainder is tried along the X and Y axes, like Habitat's sliding. Turns never collide.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from pointnav_env.conventions import (
    AGENT_HEIGHT,
    AGENT_RADIUS,
    CAMERA_HEIGHT,
    FORWARD_STEP,
    HFOV_DEG,
    TURN_ANGLE_DEG,
    wrap_angle,
)
from pointnav_env.memory import release_freed_memory
from pointnav_env.render import Renderer
from pointnav_env.scene_sets import BundleCache, SceneBundle, SceneFileOptions, bundle_from_scene


@dataclass(frozen=True)
class SimConfig:
    """Agent body, camera and motion. Metres, degrees at this user-facing edge."""

    width: int = 128
    height: int = 128
    hfov_deg: float = HFOV_DEG
    agent_radius: float = AGENT_RADIUS
    agent_height: float = AGENT_HEIGHT
    camera_height: float = CAMERA_HEIGHT
    forward_step: float = FORWARD_STEP
    turn_angle_deg: float = TURN_ANGLE_DEG
    allow_sliding: bool = False
    collision_step: float = 0.01
    scene_cache: int = 4
    scene_files: SceneFileOptions = SceneFileOptions()  # how scene files are read

    def __post_init__(self) -> None:
        for name in ("width", "height"):
            if getattr(self, name) < 8:
                raise ValueError(f"{name} must be at least 8 pixels, got {getattr(self, name)}")
        if not 0 < self.camera_height <= self.agent_height + 0.5:
            raise ValueError(f"camera_height {self.camera_height} must be in (0, agent_height]")
        if self.forward_step <= 0 or self.turn_angle_deg <= 0:
            raise ValueError("forward_step and turn_angle_deg must be positive")


@dataclass
class AgentState:
    """Pose in the world frame: metres and radians (yaw CCW from +X)."""

    x: float
    y: float
    yaw: float

    @property
    def xy(self) -> np.ndarray:
        return np.array([self.x, self.y])


@dataclass(frozen=True)
class MoveResult:
    """What a motion did: distance travelled (m) and whether it hit something."""

    moved: float
    collided: bool


def advance(navmap, x: float, y: float, dx: float, dy: float, step: float
            ) -> tuple[float, float, bool]:
    """Move from (x, y) by (dx, dy) m in sub-steps of at most ``step`` m; stop before the
    first sub-step that leaves ``navmap``'s navigable cells. Returns (x, y, collided)."""
    dist = math.hypot(dx, dy)
    n = max(1, int(math.ceil(dist / step)))
    k = np.arange(1, n + 1, dtype=np.float64)  # every sub-step end at once (one lookup)
    ok = navmap.navigable_at(np.stack([x + dx * k / n, y + dy * k / n], axis=-1))
    if ok.all():
        return x + dx, y + dy, False
    first = int(np.argmin(ok))  # sub-step first + 1 is the first to leave the navigable cells
    return x + dx * first / n, y + dy * first / n, True


def displace(navmap, pose: tuple[float, float, float], forward: float, lateral: float,
             dyaw: float, collision_step: float, allow_sliding: bool = False
             ) -> tuple[tuple[float, float, float], bool]:
    """The one motion rule, exact or noisy: from ``pose`` (x, y m, yaw rad, world frame)
    displace by (``forward``, ``lateral`` left) m in the agent frame along the straight line
    (:func:`advance`; with ``allow_sliding`` a blocked remainder is tried along world X and Y,
    keeping the longer), then turn by ``dyaw`` rad. Returns ((x, y, yaw), collided); the yaw
    is not wrapped (the caller's pose setter wraps it once)."""
    x, y, yaw = pose
    dist = math.hypot(forward, lateral)
    if dist == 0:
        return (x, y, yaw + dyaw), False
    heading = yaw + math.atan2(lateral, forward)
    dx, dy = dist * math.cos(heading), dist * math.sin(heading)
    nx, ny, hit = advance(navmap, x, y, dx, dy, collision_step)
    if hit and allow_sliding:
        rx, ry = x + dx - nx, y + dy - ny
        options = [advance(navmap, nx, ny, rx, 0.0, collision_step),
                   advance(navmap, nx, ny, 0.0, ry, collision_step)]
        nx, ny, _ = max(options, key=lambda o: math.hypot(o[0] - nx, o[1] - ny))
    return (nx, ny, yaw + dyaw), hit


class Simulator:
    """Holds the current scene, the agent and a renderer. Pickles without GL state or
    scene caches; those are rebuilt (deterministically) on first use."""

    def __init__(self, config: SimConfig, catalog="auto") -> None:
        self.config = config
        self.catalog = catalog
        self._cache = self._new_cache()
        self.renderer = Renderer(config.width, config.height, config.hfov_deg,
                                 config.camera_height)
        self.scene_id: str | None = None
        self._storey_z: float | None = None  # the height the current storey was chosen by
        self._bundle: SceneBundle | None = None
        self.agent = AgentState(0.0, 0.0, 0.0)
        self.estimated_pose: np.ndarray | None = None  # (x, y, yaw) odometry, when noisy
        self._frame: tuple[np.ndarray, np.ndarray | None] | None = None
        # whether frames read depth back even for callers that only ask for RGB (the env
        # sets it from its sensors, so that an RGB + depth observation renders once)
        self.depth_wanted = True

    # --- scene ------------------------------------------------------------------------
    def _new_cache(self) -> BundleCache:
        c = self.config
        return BundleCache(c.scene_cache, self.catalog, c.agent_radius, c.agent_height,
                           c.scene_files)

    def load_scene(self, scene_id: str, z: float | None = None) -> SceneBundle:
        """Switch to ``scene_id``'s storey at height ``z`` (m; default its main floor),
        built once and cached. Raises :class:`~pointnav_env.storeys.StoreyError` when no
        storey's floor is at ``z``."""
        evictions = self._cache.evictions
        bundle = self._cache.get(scene_id, z)
        if bundle is not self._bundle:
            self._bundle, self.scene_id, self._storey_z = bundle, scene_id, z
            self.renderer.set_scene(bundle.scene)  # the same Scene for every storey: no upload
            self._frame = None
        if self._cache.evictions > evictions:  # a bundle was dropped: its memory is free
            release_freed_memory()
        return bundle

    def add_scene(self, scene_id: str, scene) -> SceneBundle:
        """Make an already built :class:`Scene` available under ``scene_id`` (for scenes
        the id alone cannot rebuild, such as houses with their own HouseParams)."""
        bundle = bundle_from_scene(scene_id, scene, self.config.agent_radius,
                                   self.config.agent_height)
        self._cache.put(bundle)
        return bundle

    @property
    def bundle(self) -> SceneBundle:
        if self._bundle is None:
            if self.scene_id is None:
                raise RuntimeError("no scene loaded; call reset() first")
            self.load_scene(self.scene_id, self._storey_z)
        return self._bundle  # type: ignore[return-value]

    # --- agent ------------------------------------------------------------------------
    def set_agent(self, x: float, y: float, yaw: float) -> None:
        self.agent = AgentState(float(x), float(y), float(wrap_angle(yaw)))
        self._frame = None

    def _displace(self, x: float, y: float, yaw: float, forward: float, lateral: float = 0.0,
                  dyaw: float = 0.0) -> tuple[tuple[float, float, float], bool]:
        return displace(self.bundle.navmap, (x, y, yaw), forward, lateral, dyaw,
                        self.config.collision_step, self.config.allow_sliding)

    def forward_result(self, x: float, y: float, yaw: float, distance: float | None = None
                       ) -> tuple[float, float, bool]:
        """Where a forward step from (x, y, yaw) would end, and whether it collides; the
        agent is not moved (followers use this to look ahead)."""
        d = self.config.forward_step if distance is None else float(distance)
        (nx, ny, _), hit = self._displace(x, y, yaw, d)
        return nx, ny, hit

    def move_forward(self, distance: float | None = None) -> MoveResult:
        """Step ``distance`` (default the configured step) along the heading."""
        a = self.agent
        x, y, hit = self.forward_result(a.x, a.y, a.yaw, distance)
        moved = math.hypot(x - a.x, y - a.y)
        self.set_agent(x, y, a.yaw)
        return MoveResult(moved, hit)

    def move_noisy(self, forward: float, lateral: float, dyaw: float) -> MoveResult:
        """Displace by (``forward``, ``lateral`` left) m in the agent frame, then turn by
        ``dyaw`` rad (noisy actuation; :func:`displace`)."""
        a = self.agent
        (x, y, yaw), hit = self._displace(a.x, a.y, a.yaw, forward, lateral, dyaw)
        moved = math.hypot(x - a.x, y - a.y)
        self.set_agent(x, y, yaw)
        return MoveResult(moved, hit)

    def turn(self, angle: float) -> MoveResult:
        """Turn by ``angle`` radians (positive = left / counter-clockwise)."""
        self.set_agent(self.agent.x, self.agent.y, self.agent.yaw + angle)
        return MoveResult(0.0, False)

    # --- sensing ----------------------------------------------------------------------
    def frame(self, depth: bool = True) -> tuple[np.ndarray, np.ndarray | None]:
        """RGB (H, W, 3) uint8 and depth (H, W) float32 metres at the current pose, rendered
        once per pose. With ``depth`` False the depth may be None (not read back, unless
        ``depth_wanted``)."""
        if self._frame is None or (depth and self._frame[1] is None):
            self.bundle  # noqa: B018  (make sure the scene is loaded into the renderer)
            a = self.agent
            self._frame = self.renderer.render(a.x, a.y, a.yaw, floor_z=self.bundle.floor_z,
                                               with_depth=depth or self.depth_wanted)
        return self._frame

    def geodesic_to(self, goal_xy) -> float:
        """Geodesic distance (m) from the agent to a world point."""
        return self.bundle.navmap.geodesic_distance(self.agent.xy, goal_xy)

    def close(self) -> None:
        self.renderer.close()
        self._cache.clear()
        self._bundle = None

    def __getstate__(self) -> dict:
        state = self.__dict__.copy()
        state["_bundle"], state["_frame"] = None, None
        state["_cache"] = self._new_cache()
        state["renderer"] = Renderer(self.config.width, self.config.height,
                                     self.config.hfov_deg, self.config.camera_height)
        return state
