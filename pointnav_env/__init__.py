"""pointnav_env: the world and the PointNav task.

Importing this package registers ``IndoPointNav-v0`` and the render-free ``IndoWaypoint-v0``
(local-policy training) with Gymnasium (string entry points: nothing heavy is imported, no GL
context is made)."""

from __future__ import annotations

from gymnasium.envs.registration import register, registry

ENV_ID = "IndoPointNav-v0"
WAYPOINT_ENV_ID = "IndoWaypoint-v0"


def _register() -> None:
    if ENV_ID not in registry:
        register(id=ENV_ID, entry_point="pointnav_env.env:IndoPointNavEnv",
                 max_episode_steps=500)
    if WAYPOINT_ENV_ID not in registry:
        register(id=WAYPOINT_ENV_ID, entry_point="pointnav_env.waypoint_env:WaypointEnv")


_register()
