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

from collections.abc import Sequence
from typing import Any

import numpy as np
from gymnasium import spaces
from gymnasium.utils import seeding
from gymnasium.vector import AutoresetMode, VectorEnv
from gymnasium.vector.utils import batch_space

from hislo.envs.core import INFO_KEYS, StrutMaintenanceCore
from hislo.envs.ids import Framing


def is_int(value: Any) -> bool:
    """An int or numpy integer, not a bool (what a seed may be)."""
    return isinstance(value, int | np.integer) and not isinstance(value, bool | np.bool_)


def truck_count(name: str, value: Any) -> int:
    """``value`` as a number of trucks, or a ``ValueError`` naming ``name``: a whole number
    >= 1 (an int, or a float such as 4.0; not a bool, a string or 2.5)."""
    whole = is_int(value) or (isinstance(value, float) and value.is_integer())
    if not whole or value < 1:
        raise ValueError(f"`{name}` must be a whole number >= 1, got {value!r}")
    return int(value)


class _Trucks:
    """Seeding and resetting the trucks of a core, shared by the two vector APIs."""

    def __init__(self, core: StrutMaintenanceCore) -> None:
        self.core = core
        self.rngs: list[np.random.Generator] = []

    def generators(self, seed: int | Sequence[int | None] | None) -> list[np.random.Generator]:
        """One generator per truck: seed ``s`` gives truck ``i`` what seed ``s + i`` gives a
        single env (``gymnasium.utils.seeding.np_random``); None keeps each truck's own."""
        n = self.core.n
        if seed is None and self.rngs:
            return self.rngs
        if isinstance(seed, bool | np.bool_) or not (
            seed is None or isinstance(seed, int | np.integer | list | tuple | np.ndarray)
        ):
            raise ValueError(
                f"`seed` must be a whole number, one per truck in a list, or None; got {seed!r}"
            )
        if seed is None or isinstance(seed, int | np.integer):
            seeds: list[int | None] = (
                [None] * n if seed is None else [int(seed) + i for i in range(n)]
            )
        else:
            seeds = list(seed)
            if len(seeds) != n:
                raise ValueError(f"one seed per truck: {n}, got {len(seeds)}")
            bad = [s for s in seeds if s is not None and not is_int(s)]
            if bad:
                raise ValueError(
                    f"`seed`: each truck's seed is a whole number or None; got {bad[0]!r}"
                )
        fresh = [seeding.np_random(s)[0] for s in seeds]
        if self.rngs:  # a None in a list keeps that truck's generator
            fresh = [
                self.rngs[i] if s is None else g
                for i, (s, g) in enumerate(zip(seeds, fresh, strict=True))
            ]
        self.rngs = fresh
        return fresh

    def reset_all(
        self, seed: int | Sequence[int | None] | None, options: dict[str, Any] | None
    ) -> tuple[np.ndarray, dict[str, np.ndarray]]:
        options = options or {}
        unknown = set(options) - {"age_h"}
        if unknown:
            raise ValueError(f"unknown reset option(s) {sorted(unknown)}; known: age_h")
        rngs = self.generators(seed)
        return self.core.reset(np.arange(self.core.n), rngs, options.get("age_h"))

    def reset_done(self, done: np.ndarray) -> tuple[np.ndarray, dict[str, np.ndarray]]:
        """Reset the ended trucks with their own generators (as a single env's ``reset()``)."""
        index = np.flatnonzero(done)
        return self.core.reset(index, [self.rngs[i] for i in index])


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
        self._trucks = _Trucks(self.core)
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


def __getattr__(name: str) -> Any:
    # The SB3 VecEnv lived here before it moved to its own module: still importable from here,
    # loaded (with SB3 and torch) only when asked for.
    if name in ("make_sb3_vec_env", "StrutMaintenanceSB3VecEnv"):
        from hislo.envs import sb3_vec_env

        return getattr(sb3_vec_env, name)
    raise AttributeError(f"module {__name__!r} has no attribute {name!r}")
