"""A fixed reward scale for stable-baselines3 training envs.

VecNormalize divides rewards by the running standard deviation of the discounted return. Its
statistics never forget, so in the per-shift framing the failures of the first, random policy
(a failure costs up to ~17,000 reward units against ~1.5 for a normal shift) set that
deviation for the rest of training, and a shift's cost reaches PPO as ~0.0002. A fixed scale
keeps every cost in proportion for the whole run; PPO normalises advantages per batch anyway.
"""

from __future__ import annotations

import numpy as np
from stable_baselines3.common.vec_env import VecEnv, VecEnvWrapper
from stable_baselines3.common.vec_env.base_vec_env import VecEnvStepReturn


class ScaleReward(VecEnvWrapper):
    """Multiply every reward by ``scale`` (observations, dones and infos pass unchanged).

    :param venv: the training envs.
    :param scale: the factor, > 0 (e.g. 0.01: $100,000 per unit at the default ``cost_scale``).
    """

    def __init__(self, venv: VecEnv, scale: float) -> None:
        if not (np.isfinite(scale) and scale > 0):
            raise ValueError(f"`reward_scale` must be a positive number, got {scale}")
        super().__init__(venv)
        self.scale = float(scale)

    def reset(self) -> np.ndarray:
        return self.venv.reset()  # type: ignore[return-value]

    def step_wait(self) -> VecEnvStepReturn:
        obs, rewards, dones, infos = self.venv.step_wait()
        return obs, rewards * self.scale, dones, infos
