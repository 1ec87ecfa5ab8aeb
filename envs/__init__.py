"""Gymnasium environments on top of :mod:`hislo.sims`, registered on import.

From other code (Gymnasium 1.x has no plugin auto-loading)::

    import gymnasium as gym
    env = gym.make("hislo.envs:hislo/StrutMaintenance-v0")
"""

from gymnasium.envs.registration import register

from hislo.envs.ids import ENV_IDS, TRUCK_ENV_IDS, framing_of

# String entry points keep the import lazy; truncation is the env's own (`horizon_h` working
# hours, whatever `decision_hours` is), so no TimeLimit step count is set here.
# The vector entry points step many trucks in one numpy core:
# gymnasium.make_vec(id, num_envs=N, vectorization_mode="vector_entry_point").
register(
    id="hislo/StrutMaintenance-v0",
    entry_point="hislo.envs.strut_maintenance:StrutMaintenanceEnv",
    vector_entry_point="hislo.envs.vector:ShiftVectorEnv",
)
register(
    id="hislo/StrutMaintenanceInterval-v0",
    entry_point="hislo.envs.strut_maintenance:StrutMaintenanceIntervalEnv",
    vector_entry_point="hislo.envs.vector:IntervalVectorEnv",
)
# A fleet of trucks sharing a workshop; its PettingZoo face is hislo.envs.fleet_parallel.
register(
    id="hislo/FleetMaintenance-v0",
    entry_point="hislo.envs.fleet:FleetMaintenanceEnv",
)


def make_sb3_vec_env(env_id: str, n_envs: int, seed: int | None = None, **kwargs: object) -> object:
    """A stable-baselines3 ``VecEnv`` of ``n_envs`` trucks stepped together in numpy (see
    :func:`hislo.envs.sb3_vec_env.make_sb3_vec_env`; imported on use, so that Gymnasium's
    own API loads neither stable-baselines3 nor torch)."""
    from hislo.envs.sb3_vec_env import make_sb3_vec_env as make

    return make(env_id, n_envs, seed, **kwargs)


__all__ = ["ENV_IDS", "TRUCK_ENV_IDS", "framing_of", "make_sb3_vec_env"]
