"""The native vector environment on stable-baselines3's API: ``n`` trucks stepped together in
numpy as one ``VecEnv`` (:func:`make_sb3_vec_env`, also ``hislo.envs.make_sb3_vec_env``).

SB3's conventions: ``step_wait`` returns ``dones`` and a list of info dicts, an ended truck's last
observation is in ``info["terminal_observation"]`` and ``info["TimeLimit.truncated"]`` says the
horizon ended it. Its own module, so that Gymnasium's vector API
(:mod:`hislo.envs.vector`) loads neither stable-baselines3 nor torch. Truck ``i`` seeded ``s + i``
is the single environment seeded so, bit for bit (``tests/test_vector_envs.py``).
"""

from __future__ import annotations

from collections.abc import Sequence
from typing import Any

import numpy as np
from gymnasium import spaces
from stable_baselines3.common.vec_env import VecEnv

from hislo.envs.core import StrutMaintenanceCore, info_rows
from hislo.envs.ids import Framing, framing_of
from hislo.envs.trucks import Trucks, is_int, truck_count


def make_sb3_vec_env(env_id: str, n_envs: int, seed: int | None = None, **kwargs: Any) -> Any:
    """A stable-baselines3 ``VecEnv`` of ``n_envs`` trucks stepped together.

    :param env_id: ``hislo/StrutMaintenance-v0`` or ``hislo/StrutMaintenanceInterval-v0``
        (``hislo.envs:`` prefix allowed).
    :param n_envs: number of trucks.
    :param seed: truck ``i`` is seeded ``seed + i`` at the first reset (None: random).
    :param kwargs: the environment's keyword arguments.
    """
    if seed is not None and not (is_int(seed) and seed >= 0):
        raise ValueError(f"`seed` must be a whole number >= 0 or None, got {seed!r}")
    env = StrutMaintenanceSB3VecEnv(n_envs, framing=framing_of(env_id), **kwargs)
    if seed is not None:
        env.seed(int(seed))
    return env


class StrutMaintenanceSB3VecEnv(VecEnv):
    """``n_envs`` trucks as one stable-baselines3 ``VecEnv`` (see :func:`make_sb3_vec_env`).

    The same trucks as :class:`~hislo.envs.vector.StrutMaintenanceVectorEnv`, with SB3's
    conventions: ``step_wait`` returns ``dones`` and a list of info dicts; an ended truck is
    reset at once, its last observation in ``info["terminal_observation"]``,
    ``info["TimeLimit.truncated"]`` set when the horizon (not a failure) ended it.
    """

    def __init__(self, n_envs: int = 1, *, framing: Framing = "shift", **kwargs: Any) -> None:
        n_envs = truck_count("n_envs", n_envs)
        self.core = StrutMaintenanceCore.from_kwargs(n_envs, framing, type(self).__name__, **kwargs)
        self._trucks = Trucks(self.core)
        self.render_mode = None
        super().__init__(
            n_envs,
            spaces.Box(0.0, 1.0, (self.core.n_obs,), np.float32),
            spaces.Discrete(self.core.n_actions),
        )
        self._actions: np.ndarray | None = None

    def reset(self) -> np.ndarray:
        seeds = self._seeds if any(s is not None for s in self._seeds) else None
        options = self._options[0] if self._options and self._options[0] else None
        obs, info = self._trucks.reset_all(seeds, options)
        self.reset_infos = [
            {"pi": float(info["pi"][i]), "age_h": int(info["age_h"][i])}
            for i in range(self.num_envs)
        ]
        self._reset_seeds()
        self._reset_options()
        return obs

    def step_async(self, actions: np.ndarray) -> None:
        a = np.asarray(actions)
        if a.size != self.num_envs:  # (n,) or SB3's (n, 1)
            raise ValueError(
                f"expected {self.num_envs} actions, one per truck; got shape {a.shape}"
            )
        self._actions = a.reshape(self.num_envs)

    def step_wait(self) -> tuple[np.ndarray, np.ndarray, np.ndarray, list[dict[str, Any]]]:
        assert self._actions is not None, "step_async first"
        obs, reward, terminated, truncated, info = self.core.step(self._actions)
        done = terminated | truncated
        infos = info_rows(info)
        for i in range(self.num_envs):  # as DummyVecEnv: the flag on every step
            infos[i]["TimeLimit.truncated"] = bool(truncated[i] and not terminated[i])
        for j in np.flatnonzero(done):
            infos[j]["terminal_observation"] = obs[j].copy()
        if done.any():
            reset_obs, _ = self._trucks.reset_done(done)
            obs[done] = reset_obs
        return obs, reward.astype(np.float32), done, infos

    def close(self) -> None:
        return None

    def get_attr(self, attr_name: str, indices: Any = None) -> list[Any]:
        # The trucks share one core: an attribute is the vec env's own, else the core's.
        owner = self if attr_name in self.__dict__ else self.core
        return [getattr(owner, attr_name) for _ in self._get_indices(indices)]

    def set_attr(self, attr_name: str, value: Any, indices: Any = None) -> None:
        setattr(self.core, attr_name, value)

    def env_method(
        self, method_name: str, *method_args: Any, indices: Any = None, **method_kwargs: Any
    ) -> list[Any]:
        if method_name == "action_masks":  # sb3-contrib's MaskablePPO asks every env
            masks = self.core.action_masks()
            return [masks[i] for i in self._get_indices(indices)]
        raise AttributeError(
            f"{type(self).__name__} has no sub-environments to call {method_name!r} on; "
            "its trucks live in one core (`.core`)"
        )

    def env_is_wrapped(self, wrapper_class: type, indices: Any = None) -> list[bool]:
        return [False for _ in self._get_indices(indices)]

    def get_images(self) -> Sequence[np.ndarray | None]:
        return [None for _ in range(self.num_envs)]
