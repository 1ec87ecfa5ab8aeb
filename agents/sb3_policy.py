"""A trained stable-baselines3 model as a maintenance policy, with its observation scaling (and
the belief entries it was trained with, :mod:`hislo.agents.belief_observation`)."""

from __future__ import annotations

import pickle
from pathlib import Path
from typing import Any

import numpy as np

from hislo.agents.policy import BatchPolicy
from hislo.sims.errors import HisloInputError


def algorithm_class(algo: str) -> Any:
    """The stable-baselines3 (or sb3-contrib) class of a config's ``algo``."""
    if algo == "maskable_ppo":
        from sb3_contrib import MaskablePPO

        return MaskablePPO
    if algo == "ppo":
        from stable_baselines3 import PPO

        return PPO
    raise HisloInputError(f"unknown algo {algo!r}; use ppo or maskable_ppo")


class SB3Policy(BatchPolicy):
    """PPO (or any SB3 algorithm) plus the VecNormalize statistics it was trained with.

    :param model: the loaded SB3 model.
    :param obs_rms: the running mean/variance of observations (None: no normalisation).
    :param clip_obs: VecNormalize's clip.
    :param epsilon: VecNormalize's epsilon.
    :param observer: appends the belief entries the model was trained with
        (``observe_belief``; None: the env's observation as it is). With one, the policy has a
        memory: ``predict`` takes and returns it (SB3's recurrent convention).
    :param name: label in reports.
    """

    def __init__(
        self,
        model: object,
        obs_rms: object | None,
        clip_obs: float = 10.0,
        epsilon: float = 1e-8,
        observer: Any = None,
        name: str = "ppo",
    ) -> None:
        super().__init__(name)
        self.model = model
        self.masked = type(model).__name__ == "MaskablePPO"
        self.obs_rms = obs_rms
        self.clip_obs = clip_obs
        self.epsilon = epsilon
        self.observer = observer
        self._deterministic = True

    def predict(
        self,
        observation: np.ndarray,
        state: Any = None,
        episode_start: np.ndarray | None = None,
        deterministic: bool = True,
    ) -> tuple[np.ndarray, Any]:
        """:meth:`BatchPolicy.predict`, the model sampling its action unless ``deterministic``."""
        self._deterministic = deterministic
        return super().predict(observation, state, episode_start, deterministic)

    def act(
        self, observations: np.ndarray, state: Any, episode_start: np.ndarray | None
    ) -> tuple[np.ndarray, Any]:
        """The model's actions on ``observations`` (with any belief entries appended), and the
        observer's memory (None without one)."""
        obs = np.asarray(observations, dtype=np.float32)
        memory = None
        if self.observer is not None:
            obs, memory = self.observer.observe(obs, state, episode_start)
        if self.obs_rms is not None:
            mean, var = self.obs_rms.mean, self.obs_rms.var  # type: ignore[attr-defined]
            obs = np.clip(
                (obs - mean) / np.sqrt(var + self.epsilon), -self.clip_obs, self.clip_obs
            ).astype(np.float32)
        if self.masked:  # the masks are a function of the (unnormalised) observation
            from hislo.envs.observation import maintenance_action_masks

            masks = maintenance_action_masks(np.asarray(observations))
            action, _ = self.model.predict(  # type: ignore[attr-defined]
                obs, deterministic=self._deterministic, action_masks=masks
            )
        else:
            action, _ = self.model.predict(  # type: ignore[attr-defined]
                obs, deterministic=self._deterministic
            )
        return np.asarray(action), memory


def _run_dir_of(zip_path: Path) -> Path:
    """The train.py run a model file belongs to: its folder, or the run above
    ``checkpoints/``."""
    parent = zip_path.parent
    if not (parent / "config.yaml").is_file() and parent.name == "checkpoints":
        return parent.parent
    return parent


def _run_config(run_dir: Path) -> dict[str, Any]:
    """The config of the train.py run a model file sits in (empty outside a run)."""
    import yaml

    config = run_dir / "config.yaml"
    if not config.is_file():
        return {}
    try:
        loaded = yaml.safe_load(config.read_text(encoding="utf-8")) or {}
    except (OSError, yaml.YAMLError) as e:
        raise HisloInputError(f"{config}: cannot read the run's config: {e}") from e
    if not isinstance(loaded, dict):
        raise HisloInputError(f"{config}: not a mapping of config keys")
    return loaded


def stats_for(zip_path: Path) -> Path:
    """The VecNormalize statistics that belong to a model file: ``best_vecnormalize.pkl`` for
    ``best_model.zip`` (saved when it was), ``vecnormalize.pkl`` (the last step's) otherwise."""
    from hislo.agents.callbacks import BEST_STATS

    if zip_path.name == "best_model.zip" and (zip_path.parent / BEST_STATS).exists():
        return zip_path.parent / BEST_STATS
    return zip_path.parent / "vecnormalize.pkl"


def load_sb3_policy(path: Path) -> tuple[str, SB3Policy]:
    """Load ``best_model.zip`` (or the given ``.zip``) with the statistics that belong to it
    (:func:`stats_for`), and the belief entries of a run trained with ``observe_belief`` (its
    env's DP solved again, about half a minute)."""
    zip_path = path / "best_model.zip" if path.is_dir() else path
    if not zip_path.exists():
        raise HisloInputError(
            f"{path}: no trained model here; give a policy name (hislo evaluate --help lists "
            "them), a model .zip, or a run directory with best_model.zip"
        )
    run_dir = _run_dir_of(zip_path)
    run = _run_config(run_dir)
    model = algorithm_class(str(run.get("algo", "ppo"))).load(zip_path, device="cpu")
    stats_path = stats_for(zip_path)
    obs_rms, clip = None, 10.0
    if stats_path.exists():
        with open(stats_path, "rb") as fh:
            vecnorm = pickle.load(fh)
        if getattr(vecnorm, "norm_obs", False):
            obs_rms, clip = vecnorm.obs_rms, vecnorm.clip_obs
    observer = None
    if run.get("observe_belief"):
        from hislo.agents.belief_observation import (
            belief_observer,
            belief_teacher,
            check_belief_model,
        )

        env_kwargs = dict(run.get("env_kwargs") or {})
        observer = belief_observer(str(run["env_id"]), env_kwargs, belief_teacher(run))
        check_belief_model(observer, run_dir)
    # A run's best model is named by its run; another of its files by both (every run has a
    # bc_model.zip: two runs' clones in one evaluation need two names).
    if zip_path.name == "best_model.zip":
        label = zip_path.parent.name
    elif run:
        label = f"{run_dir.name}/{zip_path.stem}"
    else:
        label = zip_path.stem
    name = f"ppo:{label}"
    return name, SB3Policy(model, obs_rms, clip, observer=observer, name=name)
