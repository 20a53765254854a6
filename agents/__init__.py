"""agents: see docs/design.md. Layering: experiments -> agents -> indolayout -> pointnav_env.

Importing the package registers ``IndoMapNav-v0`` (:mod:`agents.mapnav_env`), so
``gym.make("agents:IndoMapNav-v0")`` works without an import of its own."""

from gymnasium.envs.registration import register, registry

MAPNAV_ENV_ID = "IndoMapNav-v0"

if MAPNAV_ENV_ID not in registry:
    register(id=MAPNAV_ENV_ID, entry_point="agents.mapnav_env:IndoMapNavEnv",
             max_episode_steps=500)
