"""Native vector environments: ``n`` trucks stepped together in numpy, on both vector APIs.

- Gymnasium: ``gymnasium.make_vec("hislo.envs:hislo/StrutMaintenance-v0", num_envs=N,
  vectorization_mode="vector_entry_point")`` gives a :class:`StrutMaintenanceVectorEnv`
  (``AutoresetMode.SAME_STEP``: an ended truck is reset in the step that ends it; its last
  observation and info are in ``info["final_obs"]`` and ``info["final_info"]``).
- stable-baselines3: :func:`hislo.envs.make_sb3_vec_env` gives a
  :class:`~hislo.envs.sb3_vec_env.StrutMaintenanceSB3VecEnv` (SB3's conventions:
  ``info["terminal_observation"]``, ``info["TimeLimit.truncated"]``), in its own module so that
  this one loads neither stable-baselines3 nor torch.

Both run one :class:`~hislo.envs.core.StrutMaintenanceCore` of ``n`` trucks. Truck ``i`` of a
vector env reset with seed ``s`` is the single environment reset with seed ``s + i``: same
observations, rewards, terminations and infos, bit for bit (``tests/test_vector_envs.py``).
"""

from __future__ import annotations

from typing import Any

import numpy as np
from gymnasium import spaces
from gymnasium.vector import AutoresetMode, VectorEnv
from gymnasium.vector.utils import batch_space

from hislo.envs.core import INFO_KEYS, StrutMaintenanceCore
from hislo.envs.ids import Framing
from hislo.envs.trucks import Trucks, truck_count


class StrutMaintenanceVectorEnv(VectorEnv):
    """``num_envs`` trucks of a strut-maintenance environment as one Gymnasium ``VectorEnv``.

    Observation, action, reward, start and episode end are those of the single environment
    (``hislo/StrutMaintenance-v0`` or ``hislo/StrutMaintenanceInterval-v0``, see their
    docstrings), batched: observations ``(num_envs, 6)`` (7 with ``observe_pi``), rewards,
    terminations and truncations ``(num_envs,)``; ``info[key]`` is an array over trucks with its
    ``info["_key"]`` mask. Autoreset is ``SAME_STEP``.

    :param num_envs: number of trucks.
    :param framing: ``"shift"`` or ``"interval"``.
    :param kwargs: the single environment's keyword arguments.
    """

    metadata = {"autoreset_mode": AutoresetMode.SAME_STEP}  # noqa: RUF012 (gymnasium API)

    def __init__(self, num_envs: int = 1, *, framing: Framing = "shift", **kwargs: Any) -> None:
        num_envs = truck_count("num_envs", num_envs)
        self.core = StrutMaintenanceCore.from_kwargs(
            num_envs, framing, type(self).__name__, **kwargs
        )
        self._trucks = Trucks(self.core)
        self.num_envs = num_envs
        self.single_observation_space = spaces.Box(0.0, 1.0, (self.core.n_obs,), np.float32)
        self.single_action_space = spaces.Discrete(self.core.n_actions)
        self.observation_space = batch_space(self.single_observation_space, self.num_envs)
        self.action_space = batch_space(self.single_action_space, self.num_envs)

    def reset(
        self,
        *,
        seed: int | list[int | None] | None = None,
        options: dict[str, Any] | None = None,
    ) -> tuple[np.ndarray, dict[str, Any]]:
        """Reset every truck; ``seed`` ``s`` seeds truck ``i`` with ``s + i``."""
        obs, info = self._trucks.reset_all(seed, options)
        return obs, _masked(info, np.ones(self.num_envs, dtype=bool))

    def step(
        self, actions: np.ndarray
    ) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray, dict[str, Any]]:
        """Step every truck; ended trucks are reset at once (``SAME_STEP``)."""
        obs, reward, terminated, truncated, info = self.core.step(np.asarray(actions))
        done = terminated | truncated
        kept = ~done
        infos = _masked(info, kept)
        if done.any():
            infos["final_obs"] = np.full(self.num_envs, None, dtype=object)
            for i in np.flatnonzero(done):
                infos["final_obs"][i] = obs[i].copy()
            infos["_final_obs"] = done.copy()
            infos["final_info"] = _masked(info, done)
            infos["_final_info"] = done.copy()
            reset_obs, reset_info = self._trucks.reset_done(done)
            obs[done] = reset_obs
            for key, values in reset_info.items():
                infos[key][done] = values
                infos[f"_{key}"] = infos[f"_{key}"] | done
        return obs, reward, terminated, truncated, infos


class ShiftVectorEnv(StrutMaintenanceVectorEnv):
    """``hislo/StrutMaintenance-v0`` as a native vector environment."""

    def __init__(self, num_envs: int = 1, **kwargs: Any) -> None:
        super().__init__(num_envs, framing="shift", **kwargs)


class IntervalVectorEnv(StrutMaintenanceVectorEnv):
    """``hislo/StrutMaintenanceInterval-v0`` as a native vector environment."""

    def __init__(self, num_envs: int = 1, **kwargs: Any) -> None:
        super().__init__(num_envs, framing="interval", **kwargs)


def _masked(info: dict[str, np.ndarray], mask: np.ndarray) -> dict[str, Any]:
    """Gymnasium's vector info layout: every key with its ``_key`` mask."""
    out: dict[str, Any] = {}
    every = bool(mask.all())  # the usual step: no truck ended, nothing to blank
    # One mask per key, each its own row of one block (one allocation, not one per key).
    masks = np.repeat(mask[None], len(info), axis=0)
    for (key, values), key_mask in zip(info.items(), masks, strict=True):
        out[key] = values if every else np.where(mask, values, 0)
        out[_MASK_KEYS.get(key) or f"_{key}"] = key_mask
    return out


_MASK_KEYS = {key: f"_{key}" for key in INFO_KEYS}
"""Gymnasium's mask key of each info key (built once)."""
