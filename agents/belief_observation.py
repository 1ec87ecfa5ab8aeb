"""The certainty-equivalent teacher's estimate of the state, appended to the observation.

The per-shift teacher (:class:`~hislo.agents.dp.policies.CertaintyEquivalentPolicy`)
acts on the DP's state as it estimates it from every observation so far: the loss ``L``, read
from each RMS reading of the service cycle along the expected ageing path, and the pending
shocks' ages. An MLP sees one observation; with ``observe_trend`` it also sees the mean RMS
since the last service, from which the teacher's estimate can only be approximated (the
readings' expected ageing growth and the pending shocks they included are gone). Here the
student sees what the teacher acts on. It is memory, not new information: a function of the
observations so far, computed the same way in training, in the warm start and in every
evaluation (:class:`~hislo.agents.sb3_policy.SB3Policy` keeps its own).

The entries appended, each in ``[0, 1]`` (float32, after the env's):

- the estimated loss ``L`` (PI points lost apart from pending shocks) / the DP's ``L`` range
  (``1 - pi_floor``);
- the oldest pending shock's age, ``(shifts + 1) * decision_hours / 100`` h, counting the
  shift it arrived in (0: none);
- the second-oldest pending shock's age, the same way (0: none or one).

``train.py`` uses it with ``observe_belief: true``.
"""

from __future__ import annotations

import copy
from pathlib import Path
from typing import Any

import numpy as np

from hislo.agents.dp.policies import CARRIED, Belief, CertaintyEquivalentPolicy
from hislo.envs.observation import SHOCK_SCALE_H

BELIEF_OBSERVATION: tuple[tuple[str, str, str], ...] = (
    ("estimated loss L apart from pending shocks (observe_belief)", "PI", "/ (1 - pi_floor)"),
    ("oldest pending shock's age, its shift counted (0: none; observe_belief)", "h", "/ 100"),
    ("second-oldest pending shock's age, the same (0: none or one)", "h", "/ 100"),
)
"""(meaning, unit, scale) of the entries :class:`BeliefObserver` appends."""


class BeliefObserver:
    """Appends a certainty-equivalent policy's state estimate to observations.

    Stateful in SB3's recurrent convention: :meth:`observe` takes and returns the memory (a
    :class:`~hislo.agents.dp.policies.Belief`) and reads ``episode_start``.

    :param estimator: a per-shift certainty-equivalent policy (only its estimate is used).
    """

    size = len(BELIEF_OBSERVATION)

    def __init__(self, estimator: CertaintyEquivalentPolicy) -> None:
        if not isinstance(estimator, CertaintyEquivalentPolicy):
            raise ValueError(
                "the belief observation is the per-shift certainty-equivalent policy's "
                f"estimate; got {type(estimator).__name__} (observe_belief needs "
                "hislo/StrutMaintenance-v0)"
            )
        self.estimator = estimator
        self.fingerprint = estimator.solution.problem.fingerprint()
        """The digest of the DP model the estimate reads (a saved model's entries came from
        it: :func:`~hislo.agents.sb3_policy.load_sb3_policy` checks it)."""
        self._loss_max = float(estimator.solution.problem.loss_max)
        self._shift_h = float(estimator.solution.decision_hours)

    def observe(
        self,
        observation: np.ndarray,
        state: Belief | None = None,
        episode_start: np.ndarray | None = None,
    ) -> tuple[np.ndarray, Belief]:
        """Observations ``(n, n_obs)`` (raw, as the env gives them) with the estimate
        appended, ``(n, n_obs + 3)`` float32, and the updated memory."""
        obs = np.atleast_2d(np.asarray(observation, dtype=np.float32))
        (_, loss, _, oldest, second), belief = self.estimator.estimate(obs, state, episode_start)
        # Shifts pending counting the one it arrived in, so a shock of age 0 is not "none".
        columns = [
            loss / self._loss_max,
            *[(np.maximum(k, -1) + 1) * self._shift_h / SHOCK_SCALE_H for k in (oldest, second)],
        ]
        extra = np.clip(np.column_stack(columns), 0.0, 1.0).astype(np.float32)
        return np.concatenate([obs, extra], axis=1), belief


def belief_teacher(config: Any) -> str:
    """Whose estimate a run's belief entries are (a PPOConfig or a run's config mapping): its
    certainty-equivalent teacher's, else the plain certainty-equivalent policy's."""
    ws = config.get("warm_start") if isinstance(config, dict) else config.warm_start
    teacher = ws.get("teacher") if isinstance(ws, dict) else getattr(ws, "teacher", None)
    return CARRIED if teacher == CARRIED else "certainty-equivalent"


def belief_observer(
    env_id: str, env_kwargs: dict[str, Any], teacher: str = "certainty-equivalent"
) -> BeliefObserver:
    """The observer of ``env_id`` with ``env_kwargs``: solves its DP (about half a minute, or
    the solution kept from an earlier solve of the same model).

    :param teacher: ``certainty-equivalent`` or ``certainty-equivalent-carried``, whose
        estimate the entries carry (:func:`belief_teacher`).
    :raises ValueError: for the interval env (its certainty-equivalent policy has no memory
        to share).
    """
    import gymnasium as gym

    from hislo.agents.dp.policies import certainty_equivalent_policy

    estimator = certainty_equivalent_policy(
        gym.make(env_id, **env_kwargs), carry_over=teacher == CARRIED
    )
    if not isinstance(estimator, CertaintyEquivalentPolicy):
        raise ValueError(
            f"observe_belief is for the per-shift env (hislo/StrutMaintenance-v0), not "
            f"{env_id}: the interval certainty-equivalent policy reads one observation, "
            "with no memory to share"
        )
    return BeliefObserver(estimator)


BELIEF_FILE = "belief.json"
"""In a run directory: the digest of the DP model its belief entries came from."""


def save_belief_model(observer: BeliefObserver, run_dir: Path) -> None:
    """Record in ``run_dir`` which DP model the run's belief entries read; a run resumed or
    loaded later is checked against it (:func:`check_belief_model`)."""
    from hislo.sims.io import write_json

    write_json(run_dir / BELIEF_FILE, {"dp_fingerprint": observer.fingerprint})


def check_belief_model(observer: BeliefObserver, run_dir: Path) -> None:
    """Refuse an observer whose DP model differs from the one ``run_dir``'s model was trained
    with (changed env defaults, seat table or ageing code would change what the model sees).
    A run without the record (trained before it was kept) is not checked.

    :raises HisloInputError: the digests differ.
    """
    import json

    from hislo.sims.errors import HisloInputError

    path = run_dir / BELIEF_FILE
    if not path.is_file():
        return
    try:
        saved = json.loads(path.read_text(encoding="utf-8"))["dp_fingerprint"]
    except (OSError, ValueError, KeyError, TypeError) as e:
        raise HisloInputError(f"{path}: cannot read the run's DP fingerprint: {e}") from e
    if saved != observer.fingerprint:
        raise HisloInputError(
            f"{run_dir}: the model was trained on belief entries from another DP model "
            f"(fingerprint {saved[:12]}, this code's {observer.fingerprint[:12]}): the env's "
            "defaults, seat table or ageing model changed since; use the code it was trained "
            "with, or train it again"
        )


def _vec_env_wrapper_base() -> type:
    from stable_baselines3.common.vec_env import VecEnvWrapper

    return VecEnvWrapper


class BeliefObservationVecEnv(_vec_env_wrapper_base()):  # type: ignore[misc]
    """An SB3 ``VecEnv`` whose observations carry :class:`BeliefObserver`'s entries.

    Wrap the env's own VecEnv (raw observations), below ScaleReward and VecNormalize (which
    must see the entries too); VecMonitor, which reads only rewards and ends, may be on
    either side. An ended truck's ``info["terminal_observation"]`` gets the entries of its
    episode's memory, and its memory restarts with the reset observation returned.

    :param venv: the vector env (``hislo/StrutMaintenance-v0``'s trucks).
    :param observer: the observer (:func:`belief_observer`).
    """

    def __init__(self, venv: Any, observer: BeliefObserver) -> None:
        from gymnasium import spaces

        size = int(np.prod(venv.observation_space.shape)) + observer.size
        super().__init__(venv, observation_space=spaces.Box(0.0, 1.0, (size,), np.float32))
        self.observer = observer
        self._memory: Belief | None = None

    def reset(self) -> np.ndarray:
        obs = self.venv.reset()
        out, self._memory = self.observer.observe(obs, None, np.ones(self.num_envs, dtype=bool))
        return out

    def step_wait(self) -> tuple[np.ndarray, np.ndarray, np.ndarray, list[dict[str, Any]]]:
        obs, rewards, dones, infos = self.venv.step_wait()
        dones = np.asarray(dones, dtype=bool)
        if dones.any():
            # The last observations end their episodes' memories: read on a copy, so the
            # trucks that go on are updated once, with their own new observations, below.
            last = np.array(obs, dtype=np.float32)
            for i in np.flatnonzero(dones):
                last[i] = infos[i]["terminal_observation"]
            ended, _ = self.observer.observe(last, copy.deepcopy(self._memory))
            for i in np.flatnonzero(dones):
                infos[i]["terminal_observation"] = ended[i]
        out, self._memory = self.observer.observe(obs, self._memory, dones)
        return out, rewards, dones, infos


__all__ = [
    "BELIEF_FILE",
    "BELIEF_OBSERVATION",
    "BeliefObservationVecEnv",
    "BeliefObserver",
    "belief_observer",
    "belief_teacher",
    "check_belief_model",
    "save_belief_model",
]
