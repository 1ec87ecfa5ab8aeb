"""TensorBoard scalars of the maintenance environment, logged during training."""

from __future__ import annotations

import os
from collections import defaultdict
from typing import Any

import numpy as np
from sb3_contrib import MaskablePPO
from sb3_contrib.common.maskable.callbacks import MaskableEvalCallback
from stable_baselines3.common.callbacks import BaseCallback
from stable_baselines3.common.vec_env import VecEnv

from hislo.sims.maintenance import MAINTENANCE_LABELS

_ACTIONS = tuple(MAINTENANCE_LABELS.values())
_MONEY_KEYS = (*(f"cost_{a}" for a in _ACTIONS), "cost_downtime", "cost_failure")
_LOGGED_KEYS = ("rms", "aw", *_MONEY_KEYS, *(f"n_{a}" for a in _ACTIONS), "downtime_h")


class MaintenanceLogger(BaseCallback):
    """Logs per-rollout means of the env's ``info``: seat RMS, costs, actions per kind, and the
    PI at the end of each finished episode (``wbv/``, ``cost/``, ``actions/``, ``ageing/``);
    and the rewards as the learner sees them (``reward_seen/``: after VecNormalize, where it
    scales rewards, with its return standard deviation), so a reward scale can be chosen from
    what reaches PPO rather than from the env's units."""

    def __init__(self) -> None:
        super().__init__()
        self._sums: dict[str, float] = defaultdict(float)
        self._steps = 0
        self._end_pi: list[float] = []

    def _on_step(self) -> bool:
        for info, done in zip(self.locals["infos"], self.locals["dones"], strict=True):
            self._steps += 1
            for key in _LOGGED_KEYS:
                self._sums[key] += float(info.get(key, 0.0))
            if done:
                self._end_pi.append(float(info.get("pi", np.nan)))
        return True

    def _on_rollout_end(self) -> None:
        n = max(self._steps, 1)
        self.logger.record("wbv/seat_rms", self._sums["rms"] / n)
        self.logger.record("wbv/seat_aw", self._sums["aw"] / n)
        money = sum(self._sums[k] for k in _MONEY_KEYS)
        self.logger.record("cost/maintenance_per_step", money / n)
        for kind in _ACTIONS:
            self.logger.record(f"actions/{kind}_per_1000_steps", 1000 * self._sums[f"n_{kind}"] / n)
        if self._end_pi:
            self.logger.record("ageing/pi_at_episode_end", float(np.mean(self._end_pi)))
        self._record_rewards_seen()
        self._sums.clear()
        self._steps = 0
        self._end_pi = []

    def _record_rewards_seen(self) -> None:
        buffer = getattr(self.model, "rollout_buffer", None)
        if buffer is None:
            return
        seen = np.abs(np.asarray(buffer.rewards, dtype=np.float64)).ravel()
        for q in (50, 99):
            self.logger.record(f"reward_seen/abs_p{q}", float(np.percentile(seen, q)))
        self.logger.record("reward_seen/abs_max", float(seen.max()))
        norm = self.model.get_vec_normalize_env()
        if norm is not None and norm.norm_reward:
            self.logger.record("reward_seen/return_std", float(np.sqrt(norm.ret_rms.var)))


class PairedEvalCallback(MaskableEvalCallback):
    """SB3's EvalCallback, judging every evaluation on the same episodes, and once before PPO's
    first step; a MaskablePPO model acts with its action masks, as in training and in the
    comparison (SB3's EvalCallback would ask it unmasked: sb3-contrib's MaskableEvalCallback).

    The evaluation env is reseeded with ``eval_seed`` before each evaluation, so two
    evaluations differ by the policy alone (common random numbers): with whole-life episodes a
    few of them differ by more between seeds than between nearby policies. The first
    evaluation, at the training's start (a new run only), lets a warm-started model compete
    for ``best_model.zip`` with what PPO makes of it.

    A resumed run (the model's step counter above 0) takes up the evaluations already in
    ``log_path``'s ``evaluations.npz`` up to that step, and the best score of all of them:
    ``best_model.zip`` is then replaced only by a model better than every earlier one, and the
    file keeps the run's history (SB3's callback would start both afresh, so its first
    evaluation after a resume always "won").

    :param eval_env: the evaluation environments (one episode each per evaluation is cheapest).
    :param eval_seed: the seed of every evaluation's episodes.
    :param kwargs: EvalCallback's other arguments.
    """

    def __init__(self, eval_env: VecEnv, eval_seed: int, **kwargs: object) -> None:
        super().__init__(eval_env, **kwargs)  # type: ignore[arg-type]
        self.eval_seed = eval_seed

    def _on_training_start(self) -> None:
        if self.model.num_timesteps == 0:
            self._on_step()  # n_calls is 0 here: an evaluation
        else:
            self._take_up_history(self.model.num_timesteps)

    def _take_up_history(self, up_to_step: int) -> None:
        """The evaluations of the run so far (EvalCallback's lists and its best mean)."""
        if self.log_path is None or not os.path.exists(f"{self.log_path}.npz"):
            return
        with np.load(f"{self.log_path}.npz") as log:
            keep = log["timesteps"] <= up_to_step
            self.evaluations_timesteps = [int(t) for t in log["timesteps"][keep]]
            self.evaluations_results = [list(r) for r in log["results"][keep]]
            self.evaluations_length = [list(n) for n in log["ep_lengths"][keep]]
            # The best over every row: after a crash between checkpoints, best_model.zip may
            # come from an evaluation past the checkpoint, whose row the history drops.
            if len(log["results"]):
                self.best_mean_reward = float(log["results"].mean(axis=1).max())

    def _init_callback(self) -> None:
        super()._init_callback()
        self.use_masking = isinstance(self.model, MaskablePPO)  # plain PPO takes no masks

    def _on_step(self) -> bool:
        if self.eval_freq > 0 and self.n_calls % self.eval_freq == 0:
            self.eval_env.seed(self.eval_seed)
        return super()._on_step()


class CriticWarmup(BaseCallback):
    """Freezes the actor (its hidden layers and action head) for the first ``steps``
    environment steps, so PPO's first updates fit only the value function to the returns of
    the policy as it is (a warm-started one, typically).

    :param steps: environment steps (over all envs) with the actor frozen.
    """

    def __init__(self, steps: int) -> None:
        super().__init__()
        self.steps = steps
        self.frozen = False

    def _actor(self) -> list[Any]:
        # SB3 types the policy as BasePolicy; its actor-critic policies (MaskablePPO's too)
        # hold the actor's hidden layers in mlp_extractor.policy_net and its head in action_net.
        policy: Any = self.model.policy
        return [*policy.mlp_extractor.policy_net.parameters(), *policy.action_net.parameters()]

    def _set_frozen(self, frozen: bool) -> None:
        for param in self._actor():
            param.requires_grad_(not frozen)
        self.frozen = frozen

    def _on_training_start(self) -> None:
        if self.model.num_timesteps < self.steps:
            self._set_frozen(True)

    def _on_rollout_start(self) -> None:
        # After the previous rollout's update: the first update past ``steps`` moves the actor.
        if self.frozen and self.model.num_timesteps >= self.steps:
            self._set_frozen(False)

    def _on_rollout_end(self) -> None:
        self.logger.record("train/actor_frozen", float(self.frozen))

    def _on_step(self) -> bool:
        return True


BEST_STATS = "best_vecnormalize.pkl"
"""VecNormalize statistics saved beside ``best_model.zip`` when it is written."""


class SaveStatsWithBestModel(BaseCallback):
    """Run by EvalCallback on a new best model: saves the training VecNormalize statistics of
    that moment beside it, so the best model is evaluated with its own statistics (not those
    of the end of training).

    :param run_dir: where ``best_model.zip`` is written.
    """

    def __init__(self, run_dir: str) -> None:
        super().__init__()
        self.run_dir = run_dir

    def _on_step(self) -> bool:
        import os

        vecnorm = self.model.get_vec_normalize_env()
        if vecnorm is not None:
            vecnorm.save(os.path.join(self.run_dir, BEST_STATS))
        return True


class HParamsLogger(BaseCallback):
    """Writes the resolved hyperparameters to TensorBoard once, as ``hparams`` (the HParams tab
    compares runs by them) and as a text table.

    :param hparams: flat name -> value (numbers, strings, booleans).
    """

    def __init__(self, hparams: dict[str, float | int | str | bool]) -> None:
        super().__init__()
        self.hparams = hparams

    def _on_training_start(self) -> None:
        from stable_baselines3.common.logger import HParam

        metrics = {"rollout/ep_rew_mean": 0.0, "eval/mean_reward": 0.0}
        self.logger.record(
            "hparams", HParam(self.hparams, metrics), exclude=("stdout", "log", "json", "csv")
        )

    def _on_step(self) -> bool:
        return True
