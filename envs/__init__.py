"""Gymnasium environments on top of :mod:`hislo.sims`, registered on import.

From other code (Gymnasium 1.x has no plugin auto-loading)::

    import gymnasium as gym
    env = gym.make("hislo.envs:hislo/StrutMaintenance-v0")
"""

from gymnasium.envs.registration import register

# String entry points keep the import lazy; truncation is the env's own (`horizon_h` working
# hours, whatever `decision_hours` is), so no TimeLimit step count is set here.
register(
    id="hislo/StrutMaintenance-v0",
    entry_point="hislo.envs.strut_maintenance:StrutMaintenanceEnv",
)
register(
    id="hislo/StrutMaintenanceInterval-v0",
    entry_point="hislo.envs.strut_maintenance:StrutMaintenanceIntervalEnv",
)

ENV_IDS: tuple[str, ...] = ("hislo/StrutMaintenance-v0", "hislo/StrutMaintenanceInterval-v0")

__all__ = ["ENV_IDS"]
