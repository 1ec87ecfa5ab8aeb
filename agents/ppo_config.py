"""The PPO training config (``configs/ppo.yaml``), validated at load.

It follows rl-baselines3-zoo's conventions where they fit: ``env_id``, ``env_kwargs``,
``n_envs``, ``n_timesteps``, ``policy``, ``policy_kwargs``, ``normalize`` and the PPO
hyperparameters flat beside them, with ``lin_<value>`` for a linear schedule. An unknown or
mistyped key is an error naming it.
"""

from __future__ import annotations

from collections.abc import Callable
from pathlib import Path
from typing import Any, Literal

from pydantic import ConfigDict, Field, ValidationError, field_validator, model_validator

from hislo.agents.paired import TEST_EPISODES, TEST_SEED, TUNING_EPISODES, TUNING_SEED
from hislo.agents.policies import canonical_name
from hislo.sims.errors import HisloInputError
from hislo.sims.io import (
    SEED_LIMIT,
    ConfigModel,
    format_validation_error,
    load_yaml_model,
    merged_mapping,
    read_yaml_mapping,
)

Schedule = float | str


def _check_schedule(value: Schedule, name: str) -> Schedule:
    """Validate a positive number or ``lin_<number>``.

    :param value: the config's value.
    :param name: its key, for the message.
    :return: ``value`` unchanged.
    :raises ValueError: neither a positive number nor ``lin_<number>``.
    """
    if isinstance(value, str):
        if not value.startswith("lin_"):
            raise ValueError(f"`{name}` must be a number or 'lin_<number>', got {value!r}")
        try:
            float(value[4:])
        except ValueError:
            raise ValueError(f"`{name}`: {value!r} is not 'lin_<number>'") from None
    elif not value > 0:
        raise ValueError(f"`{name}` must be positive, got {value}")
    return value


def schedule(value: Schedule) -> float | Callable[[float], float]:
    """A constant, or SB3's linear schedule from ``lin_<value>`` to 0.

    :param value: a number, or ``lin_<number>`` (validated by :func:`_check_schedule`).
    :return: the number, or a function of SB3's progress remaining (1 at the start, 0 at the end).
    """
    if isinstance(value, str):
        start = float(value[4:])
        return lambda progress_remaining: progress_remaining * start
    return value


class NormalizeConfig(ConfigModel):
    """VecNormalize options."""

    model_config = ConfigDict(extra="forbid")
    norm_obs: bool = True
    norm_reward: bool = True
    gamma: float | None = None


class WarmStartConfig(ConfigModel):
    """Behaviour cloning before PPO (:mod:`hislo.agents.warm_start`)."""

    model_config = ConfigDict(extra="forbid")
    teacher: str = "dp-policy"
    """A baseline of ``hislo evaluate`` (``dp-policy``, ``certainty-equivalent``,
    ``fixed-sm-40``, ``tuned-fixed``, ...; ``optimal`` is read as ``dp-policy``), run in the
    training env."""
    episodes: int = Field(default=16, ge=1)
    epochs: int = Field(default=20, ge=1)
    learning_rate: float = Field(default=1e-3, gt=0)
    label_smoothing: float = Field(default=0.0, ge=0, lt=1)
    """Share of each cloned action's target spread over all actions (keeps the clone
    stochastic enough for PPO to explore around it)."""
    class_weighting: float = Field(default=0.0, ge=0, le=1)
    """Cross-entropy weight ``(share of the action) ** -class_weighting`` (1: balanced)."""
    regret_scale: float | None = Field(default=None, gt=0, allow_inf_nan=False)
    """Cost-sensitive cloning (money): the loss adds the clone's expected regret by the
    teacher's own expected costs, a regret of ``regret_scale`` weighing like one nat of
    cross-entropy (:func:`~hislo.agents.warm_start.behaviour_clone`); needs the per-shift
    ``certainty-equivalent`` teacher. None: cross-entropy only."""
    regret_cap: float = Field(default=10_000.0, gt=0, allow_inf_nan=False)
    """Regrets above it count as it (money), with ``regret_scale``: the teacher prices a state
    it believes at the failure floor at millions, and a few such samples would own the
    clipped gradient (uncapped, and capped at $30,000, the clone got worse)."""
    dagger_rounds: int = Field(default=0, ge=0)
    """After the first clone, rounds in which the clone acts, the teacher labels the states it
    reaches, and the clone is refitted on everything so far (DAgger; needs a teacher that reads
    the observation)."""
    critic_warmup_steps: int = Field(default=0, ge=0)
    """Environment steps (over all envs) at the start of PPO in which only the critic learns,
    the cloned actor frozen: the critic was fitted to the teacher's returns, and until it
    knows the clone's own, its advantages are noise that moves the actor."""
    seed: int = Field(default=50_000, ge=0, lt=SEED_LIMIT)
    """First seed of the teacher's episodes (away from training, evaluation and comparison);
    DAgger round ``r`` uses ``seed + r * episodes``."""
    teacher_env_kwargs: dict[str, Any] | None = None
    """Env arguments the teacher is solved on over the env's own (e.g. ``ageing``: the model a
    planner has today, when the training env is the fleet's truth); it still acts, labels and
    is compared in the training env. None: the training env's model."""


class PPOConfig(ConfigModel):
    """Everything ``train.py`` needs, with PPO hyperparameters flat as in the zoo."""

    model_config = ConfigDict(extra="forbid")

    name: str = "ppo"
    env_id: str = "hislo.envs:hislo/StrutMaintenance-v0"
    env_config: Path | None = None
    """A YAML of env kwargs (a cost scenario, ``configs/scenarios/``), read at load; the keys of
    ``env_kwargs`` apply on top of it, mappings key by key (``costs: {cost_sm: 3000}`` changes
    one cost). A relative path is taken from the working directory."""
    env_kwargs: dict[str, Any] = Field(default_factory=dict)
    train_env_kwargs: dict[str, Any] = Field(default_factory=dict)
    """Added to ``env_kwargs`` for the training envs only, for what helps learning but must not
    change the task the policy is judged on (``start_age_max_h``: random start ages).
    Evaluation and the comparison use ``env_kwargs`` alone."""
    n_envs: int = Field(default=4, ge=1, le=4096)
    algo: Literal["ppo", "maskable_ppo"] = "ppo"
    """``maskable_ppo``: sb3-contrib's MaskablePPO (PPO that never samples an action that does
    nothing: CM with no pending shock, in the per-shift framing)."""
    vec_env: Literal["batched", "dummy"] = "batched"
    """``batched``: the native SB3 VecEnv stepping all trucks in one numpy core
    (:func:`hislo.envs.make_sb3_vec_env`, the same numbers as ``dummy``, faster);
    ``dummy``: SB3's DummyVecEnv of single environments."""
    n_timesteps: int = Field(default=1_000_000, ge=1)
    policy: Literal["MlpPolicy"] = "MlpPolicy"
    policy_kwargs: dict[str, Any] = Field(default_factory=dict)
    observe_belief: bool = False
    """Append the certainty-equivalent teacher's estimate of the state (the loss ``L`` and the
    pending shocks' ages) to what the policy sees, in training, the warm start and every
    evaluation (:mod:`hislo.agents.belief_observation`: memory of the observations, not new
    information). Per-shift env only, with a teacher that reads the observation; loading the
    model solves its DP (once a process)."""
    normalize: bool | NormalizeConfig = True
    warm_start: WarmStartConfig | None = None
    """Clone a teacher before PPO trains (None: PPO from scratch); needs ``normalize: false``
    (observations already lie in [0, 1]; rewards take a fixed ``reward_scale``)."""
    reward_scale: float | None = Field(default=None, gt=0)
    """Multiply rewards by this before PPO (and VecNormalize) see them: a fixed scale, to use
    with ``normalize: {norm_reward: false}`` (:mod:`hislo.agents.reward_scale` says why).
    None: rewards as the env gives them."""
    seed: int = Field(default=0, ge=0, lt=SEED_LIMIT)
    # PPO hyperparameters (stable-baselines3 names).
    learning_rate: Schedule = 3e-4
    n_steps: int = Field(default=512, ge=8)
    batch_size: int = Field(default=256, ge=2)
    n_epochs: int = Field(default=10, ge=1)
    gamma: float = Field(default=0.999, gt=0, le=1)
    gae_lambda: float = Field(default=0.95, gt=0, le=1)
    clip_range: Schedule = 0.2
    ent_coef: float = Field(default=0.0, ge=0)
    vf_coef: float = Field(default=0.5, ge=0)
    max_grad_norm: float = Field(default=0.5, gt=0)
    target_kl: float | None = Field(default=None, gt=0)
    """Stop a rollout's epochs once the approximate KL to the rollout's policy passes 1.5x
    this (None: all ``n_epochs``): keeps a cloned policy from being pushed far at once."""
    # Run bookkeeping.
    eval_freq: int = Field(default=50_000, ge=1)
    """Environment steps between evaluations (over all envs)."""
    eval_episodes: int = Field(default=3, ge=1)
    """Episodes of each evaluation, run side by side and the same at every evaluation (seeds
    ``seed + 10000`` on): ``best_model.zip`` is the best of these, the warm start included."""
    checkpoint_freq: int = Field(default=100_000, ge=1)
    """Environment steps between checkpoints (over all envs)."""
    compare_episodes: int = Field(default=30, ge=2)
    """Paired episodes of the final comparison with the baselines."""
    compare_seed: int = Field(default=1_000, ge=0, lt=SEED_LIMIT)

    @field_validator("policy_kwargs")
    @classmethod
    def _net_arch(cls, v: dict[str, Any]) -> dict[str, Any]:
        # Checked here, before a run folder is made: torch would fail on a bad layer only when
        # the model is built.
        arch = v.get("net_arch")
        if arch is None:
            return v
        lists = arch.values() if isinstance(arch, dict) else [arch]
        if isinstance(arch, dict) and not set(arch) <= {"pi", "vf"}:
            raise ValueError(f"`net_arch` takes the keys pi and vf, got {sorted(arch)}")
        for layers in lists:
            if not isinstance(layers, list) or not all(
                isinstance(w, int) and not isinstance(w, bool) and w >= 1 for w in layers
            ):
                raise ValueError(
                    "`net_arch` must be a list of layer widths (whole numbers >= 1), or "
                    f"{{pi: [...], vf: [...]}}; got {arch!r}"
                )
        return v

    @field_validator("learning_rate")
    @classmethod
    def _lr(cls, v: Schedule) -> Schedule:
        return _check_schedule(v, "learning_rate")

    @field_validator("clip_range")
    @classmethod
    def _clip(cls, v: Schedule) -> Schedule:
        return _check_schedule(v, "clip_range")

    @model_validator(mode="after")
    def _read_env_config(self) -> PPOConfig:
        if self.env_config is not None:
            scenario = read_yaml_mapping(self.env_config, "env config")
            self.env_kwargs = merged_mapping(scenario, self.env_kwargs)
            # Absolute, so a resumed run or a sweep trial elsewhere finds the same file.
            self.env_config = self.env_config.resolve()
        return self

    @model_validator(mode="after")
    def _one_reward_scale(self) -> PPOConfig:
        norm = self.normalize_kwargs()
        if self.reward_scale is not None and norm is not None and norm["norm_reward"]:
            raise ValueError(
                "`reward_scale` with VecNormalize's reward scaling: VecNormalize would undo it; "
                "set `normalize: {norm_obs: true, norm_reward: false}`"
            )
        return self

    @model_validator(mode="after")
    def _warm_start_sees_raw_observations(self) -> PPOConfig:
        norm = self.normalize_kwargs()
        if self.warm_start is not None and norm is not None:
            raise ValueError(
                "`warm_start` clones on the env's observations and fits the critic to its "
                "rewards, which VecNormalize would change during training; set `normalize: "
                "false` (observations lie in [0, 1]) and a fixed `reward_scale`"
            )
        return self

    @model_validator(mode="after")
    def _belief_per_shift(self) -> PPOConfig:
        if not self.observe_belief:
            return self
        if not self.env_id.endswith("/StrutMaintenance-v0"):
            raise ValueError(
                f"`observe_belief` is the per-shift certainty-equivalent estimate; env_id "
                f"{self.env_id!r} is not hislo/StrutMaintenance-v0 (set observe_belief: false)"
            )
        if self.warm_start is not None and canonical_name(self.warm_start.teacher) == "dp-policy":
            raise ValueError(
                f"`observe_belief` with warm_start.teacher {self.warm_start.teacher!r}: the DP "
                "policy acts on the "
                "true state in its own env, one episode at a time, and its demonstrations "
                "carry no belief; use teacher certainty-equivalent"
            )
        if self.warm_start is not None and self.warm_start.teacher_env_kwargs:
            raise ValueError(
                "`observe_belief` with `warm_start.teacher_env_kwargs`: the belief entries are "
                "env_kwargs' model's estimate, not the teacher's; set observe_belief: false"
            )
        # The estimate is built from env_kwargs' model; the training envs must be that model.
        other = sorted(set(self.train_env_kwargs) - {"start_age_max_h"})
        if other:
            raise ValueError(
                f"`observe_belief` reads the training envs through env_kwargs' model, so "
                f"train_env_kwargs may set only start_age_max_h; move {other} to env_kwargs"
            )
        return self

    @property
    def eval_seed(self) -> int:
        """The first seed of the evaluation episodes (``best_model.zip``'s): 10,000 above the
        training seeds, away from the comparison's."""
        return self.seed + 10_000

    def seed_sets(self) -> dict[str, range]:
        """Every set of episode seeds a run uses, by what it is for: they must not overlap (a
        choice made on one set is judged on another). The training envs' trucks are seeded
        once (``seed + i``) and go on from their generators."""
        sets = {
            "training": range(self.seed, self.seed + self.n_envs),
            "evaluation (best_model)": range(self.eval_seed, self.eval_seed + self.eval_episodes),
            "comparison": range(self.compare_seed, self.compare_seed + self.compare_episodes),
            "tuned-fixed's grid": range(TUNING_SEED, TUNING_SEED + TUNING_EPISODES),
            "test (untouched)": range(TEST_SEED, TEST_SEED + TEST_EPISODES),
        }
        if self.warm_start is not None:
            ws = self.warm_start
            sets["warm start"] = range(ws.seed, ws.seed + (ws.dagger_rounds + 1) * ws.episodes)
        return sets

    def training_env_kwargs(self) -> dict[str, Any]:
        """The training envs' keyword arguments: ``env_kwargs`` updated by ``train_env_kwargs``."""
        return self.env_kwargs | self.train_env_kwargs

    def ppo_kwargs(self) -> dict[str, Any]:
        """Keyword arguments for ``stable_baselines3.PPO``."""
        return {
            "learning_rate": schedule(self.learning_rate),
            "n_steps": self.n_steps,
            "batch_size": self.batch_size,
            "n_epochs": self.n_epochs,
            "gamma": self.gamma,
            "gae_lambda": self.gae_lambda,
            "clip_range": schedule(self.clip_range),
            "ent_coef": self.ent_coef,
            "vf_coef": self.vf_coef,
            "max_grad_norm": self.max_grad_norm,
            "target_kl": self.target_kl,
            "policy_kwargs": self.policy_kwargs,
        }

    def normalize_kwargs(self) -> dict[str, Any] | None:
        """VecNormalize keyword arguments, or None without normalisation."""
        if self.normalize is False:
            return None
        cfg = NormalizeConfig() if self.normalize is True else self.normalize
        kw: dict[str, Any] = {
            "norm_obs": cfg.norm_obs,
            "norm_reward": cfg.norm_reward,
            "gamma": cfg.gamma if cfg.gamma is not None else self.gamma,
        }
        return kw


def load_ppo_config(path: str | Path, updates: dict[str, Any] | None = None) -> PPOConfig:
    """Read and validate a PPO YAML config.

    A config may start from another: ``base: ppo.yaml`` (relative to the file) takes that
    file's keys, and this file's keys apply on top, mappings key by key (``warm_start:
    {teacher: ...}`` changes the teacher and keeps the rest of the warm start).

    :param path: the YAML file.
    :param updates: keys set over the file's (``train.py``'s overrides), validated with it.
    :return: the config.
    :raises HisloInputError: a missing or unreadable file, a base that names itself, or a
        wrong or unknown key (named).
    """
    raw = _with_base(Path(path), ())
    if raw is None:
        return load_yaml_model(path, PPOConfig, updates)
    try:
        return PPOConfig.model_validate(raw | (updates or {}))
    except ValidationError as e:
        raise HisloInputError(format_validation_error(str(path), e)) from e


def _with_base(path: Path, seen: tuple[Path, ...]) -> dict[str, Any] | None:
    """The keys of a config with ``base:``, its base's merged under them; None without one."""
    raw = read_yaml_mapping(path, "PPO config")
    if "base" not in raw:
        return None if not seen else raw
    base = path.parent / str(raw.pop("base"))
    if base.resolve() in {p.resolve() for p in (*seen, path)}:
        raise HisloInputError(f"{path}: `base: {base.name}` leads back to itself")
    if not base.is_file():
        raise HisloInputError(f"{path}: `base` {base} is not a file")
    return merged_mapping(_with_base(base, (*seen, path)) or {}, raw)
