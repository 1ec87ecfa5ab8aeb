"""The fleet as a PettingZoo ``ParallelEnv``: one agent per truck, over the fleet env's core.

Each agent ``truck_i`` sees its own entries of the fleet observation (its truck's observation
and workshop entries) and the fleet's entries after them, acts with ``(choice, priority)`` as in
``hislo/FleetMaintenance-v0``, and gets the fleet's reward: the cost is shared, so every agent's
reward is the same number. ``state()`` is the whole fleet's observation (for a centralised
critic, as MAPPO's). Action masks travel in ``infos[agent]["action_mask"]`` (its 4 choices, then
its priority levels). The same seed gives the same numbers as the Gymnasium env and the batched
core (:class:`~hislo.envs.fleet_core.FleetCore`).
"""

from __future__ import annotations

import functools
from typing import Any

import numpy as np
from gymnasium import spaces
from gymnasium.utils import seeding
from pettingzoo import ParallelEnv

from hislo.envs.config import FleetConfig
from hislo.envs.fleet_core import FLEET_OBSERVATION, FleetCore


class FleetParallelEnv(ParallelEnv):
    """``hislo/FleetMaintenance-v0`` with one agent per truck (see the module docstring).

    :param kwargs: the fleet env's keyword arguments (none: its defaults).
    """

    metadata = {"name": "hislo_fleet_v0", "render_modes": []}  # noqa: RUF012 (pettingzoo API)

    def __init__(self, **kwargs: Any) -> None:
        config = FleetConfig.from_kwargs(kwargs, "fleet", type(self).__name__)
        self.core = FleetCore(1, config)
        self.possible_agents = [f"truck_{i}" for i in range(config.n_trucks)]
        self.agents: list[str] = []
        self.render_mode = None
        k = self.core.truck_obs
        self._own = [slice(i * k, (i + 1) * k) for i in range(config.n_trucks)]
        self._fleet = slice(config.n_trucks * k, self.core.n_obs)
        size = k + len(FLEET_OBSERVATION)
        self._observation_space = spaces.Box(0.0, 1.0, shape=(size,), dtype=np.float32)
        self._action_space = spaces.MultiDiscrete(np.array([4, config.n_priorities]))
        self.state_space = spaces.Box(0.0, 1.0, shape=(self.core.n_obs,), dtype=np.float32)
        self._state: np.ndarray | None = None

    @functools.cache  # noqa: B019 (the same object on every call, as the API asks)
    def observation_space(self, agent: str) -> spaces.Box:
        return self._observation_space

    @functools.cache  # noqa: B019
    def action_space(self, agent: str) -> spaces.MultiDiscrete:
        return self._action_space

    def _split(self, flat: np.ndarray) -> dict[str, np.ndarray]:
        fleet = flat[self._fleet]
        return {
            agent: np.concatenate([flat[own], fleet])
            for agent, own in zip(self.possible_agents, self._own, strict=True)
        }

    def _infos(self, extra: dict[str, Any] | None = None) -> dict[str, dict[str, Any]]:
        masks = self.core.action_masks()[0].reshape(len(self.possible_agents), -1)
        return {
            agent: {"action_mask": masks[i], **(extra or {})}
            for i, agent in enumerate(self.possible_agents)
        }

    def reset(
        self, seed: int | None = None, options: dict[str, Any] | None = None
    ) -> tuple[dict[str, np.ndarray], dict[str, dict[str, Any]]]:
        # `options` are ignored: the fleet takes none (PettingZoo's API test passes some).
        if seed is not None or not hasattr(self, "_np_random"):
            self._np_random, _ = seeding.np_random(seed)
        obs, _ = self.core.reset([0], rngs=[self._np_random])
        self.agents = list(self.possible_agents)
        self._state = obs[0]
        return self._split(obs[0]), self._infos()

    def step(
        self, actions: dict[str, Any]
    ) -> tuple[
        dict[str, np.ndarray],
        dict[str, float],
        dict[str, bool],
        dict[str, bool],
        dict[str, dict[str, Any]],
    ]:
        if not self.agents:
            raise RuntimeError("step() after the episode ended: call reset() first")
        missing = [a for a in self.agents if a not in actions]
        if missing:
            raise ValueError(f"no action for {', '.join(missing)}; give one per live agent")
        flat = np.concatenate([np.asarray(actions[a]).reshape(2) for a in self.possible_agents])
        obs, reward, terminated, truncated, info = self.core.step(flat[None])
        self._state = obs[0]
        fleet = {key: float(value[0]) for key, value in info.items()}
        observations = self._split(obs[0])
        rewards = {a: float(reward[0]) for a in self.agents}
        terminations = {a: bool(terminated[0]) for a in self.agents}
        truncations = {a: bool(truncated[0]) for a in self.agents}
        infos = self._infos(fleet)
        if terminated[0] or truncated[0]:
            self.agents = []
        return observations, rewards, terminations, truncations, infos

    def state(self) -> np.ndarray:
        """The whole fleet's observation (every truck's entries and the fleet's)."""
        if self._state is None:
            raise RuntimeError("state() before reset(): call reset() first")
        return self._state

    def close(self) -> None:
        return None

    def render(self) -> None:
        return None
