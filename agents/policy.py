"""What a maintenance policy is: stable-baselines3's ``predict``, on one observation or a batch.

Every policy the evaluations, the warm start and the reports run (the baselines, the DP's
policies, a trained model) is a :class:`MaintenancePolicy`; most derive from
:class:`BatchPolicy`, which writes SB3's ``predict`` once over :meth:`BatchPolicy.act`.
"""

from __future__ import annotations

from typing import Any, Protocol

import numpy as np


class MaintenancePolicy(Protocol):
    """Anything with SB3's ``predict`` signature (a trained model qualifies).

    A policy with a memory takes and returns it as ``state`` and reads ``episode_start`` (SB3's
    recurrent convention); one that reads its env's true state sets ``needs_env = True`` and
    holds the env it acts in as ``env``.
    """

    def predict(
        self,
        observation: np.ndarray,
        state: Any = None,
        episode_start: np.ndarray | None = None,
        deterministic: bool = True,
    ) -> tuple[np.ndarray, Any]: ...


class BatchPolicy:
    """SB3's ``predict`` from :meth:`act` on a batch: one observation ``(size,)`` gives one
    action (a 0-d array), a batch ``(n, size)`` gives ``(n,)``.

    :param name: the policy's label in reports.
    """

    needs_env = False
    """Whether it reads its env's true state (then evaluations run it in its own env)."""

    def __init__(self, name: str) -> None:
        self.name = name

    def act(
        self, observations: np.ndarray, state: Any, episode_start: np.ndarray | None
    ) -> tuple[np.ndarray, Any]:
        """Actions ``(n,)`` for observations ``(n, size)``, and the updated memory (None for a
        policy without one)."""
        raise NotImplementedError

    def predict(
        self,
        observation: np.ndarray,
        state: Any = None,
        episode_start: np.ndarray | None = None,
        deterministic: bool = True,
    ) -> tuple[np.ndarray, Any]:
        """SB3-style: observations (one, or a batch) to actions, and the memory."""
        obs = np.asarray(observation)
        actions, memory = self.act(np.atleast_2d(obs), state, episode_start)
        return (np.asarray(actions[0]) if obs.ndim == 1 else actions), memory
