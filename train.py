"""Train PPO to plan strut maintenance, then compare it with the fixed 40-hour schedule.

    python train.py --config configs/ppo.yaml [--seed S] [--total-timesteps N]
                    [--run-dir DIR] [--resume DIR]

Read it like CleanRL's ``ppo.py``: :func:`main`, at the end, runs the steps in numbered blocks
(arguments, config, run directory, seeding, environments, model, training, saving, and the
comparison with the fixed schedules on common random numbers), and the functions it calls are
defined above it in that order. Heavy imports (torch, stable-baselines3, the environments) are
made inside the functions that need them, so that ``--help`` and a bad config answer at once.

A run directory holds:

- ``config.yaml``: the config in force, command-line overrides included (what --resume reads);
- ``command.txt``: one line per invocation;
- ``ppo_1/``: TensorBoard events (--resume goes on writing there);
- ``checkpoints/ppo_<steps>_steps.zip`` and ``ppo_vecnormalize_<steps>_steps.pkl``;
- ``eval/evaluations.npz`` and ``best_model.zip``: SB3's EvalCallback on the same episodes
  every time, the first before PPO's first step (a warm start competes too);
- ``final_model.zip`` and ``vecnormalize.pkl``: the model and statistics at the last step;
- ``comparison/``: ``report.json``, ``report.md`` and the figures;
- ``report.html``: the run's page (the training curve, then the comparison), one file that
  opens offline; ``hislo report RUN_DIR`` rebuilds it.
"""

from __future__ import annotations

import argparse
import json
import random
import shlex
import sys
import time
from dataclasses import dataclass
from pathlib import Path
from typing import TYPE_CHECKING, Any

from hislo.agents.cli.common import seed_arg

if TYPE_CHECKING:
    from stable_baselines3 import PPO
    from stable_baselines3.common.callbacks import CallbackList
    from stable_baselines3.common.vec_env import VecEnv

    from hislo.agents.ppo_config import PPOConfig


@dataclass
class Args:
    """The parsed command line; :func:`parse_args` describes each option."""

    config: Path
    env_config: Path | None
    seed: int | None
    total_timesteps: int | None
    run_dir: Path | None
    resume: Path | None


def parse_args(argv: list[str] | None = None) -> Args:
    """Read the command line; ``--total-timesteps`` below 1 exits with status 2.

    :param argv: the arguments after the program name (None: ``sys.argv[1:]``).
    :return: the options.
    """
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument(
        "--config",
        type=Path,
        default=Path("configs/ppo.yaml"),
        metavar="YAML",
        help="the PPO config (rl-baselines3-zoo conventions); ignored with --resume "
        "(default: %(default)s)",
    )
    p.add_argument(
        "--env-config",
        type=Path,
        metavar="YAML",
        help="a cost scenario (env kwargs YAML, e.g. configs/scenarios/health-first.yaml) in "
        "place of the config's env_config; ignored with --resume (default: the config's)",
    )
    p.add_argument(
        "--seed",
        type=seed_arg,
        metavar="S",
        help="overrides the config's seed (default: the config's `seed`)",
    )
    p.add_argument(
        "--total-timesteps",
        type=int,
        metavar="N",
        help="overrides the config's n_timesteps; with --resume, the total to reach, steps "
        "already taken included (default: the config's `n_timesteps`)",
    )
    p.add_argument(
        "--run-dir",
        type=Path,
        metavar="DIR",
        help="where to write the run; ignored with --resume "
        "(default: runs/<config name>-<YYYYmmdd-HHMMSS>)",
    )
    p.add_argument(
        "--resume",
        type=Path,
        metavar="DIR",
        help="a run directory to continue from its last checkpoint, with its config.yaml and "
        "step counter (default: none, a new run)",
    )
    ns = p.parse_args(argv)
    if ns.total_timesteps is not None and ns.total_timesteps < 1:
        p.error(f"--total-timesteps must be at least 1, got {ns.total_timesteps}")
    return Args(ns.config, ns.env_config, ns.seed, ns.total_timesteps, ns.run_dir, ns.resume)


def load_config(args: Args) -> PPOConfig:
    """The run's config: ``--config`` (or the resumed run's config.yaml) with the overrides.

    :param args: the command line.
    :return: the validated config.
    :raises HisloInputError: a missing or unreadable file, or a wrong or unknown key.
    """
    from hislo.agents.ppo_config import load_ppo_config
    from hislo.sims.errors import HisloInputError

    if args.resume:
        cfg = load_ppo_config(args.resume / "config.yaml")
        # Before the run folder is touched: a run to resume has a checkpoint, and a new total
        # lies beyond the steps it has taken.
        try:
            taken = checkpoint_steps(latest_checkpoint(args.resume)[0])
        except FileNotFoundError as e:
            raise HisloInputError(f"--resume {e}") from None
        if args.total_timesteps is not None and args.total_timesteps <= taken:
            raise HisloInputError(
                f"--total-timesteps {args.total_timesteps}: {args.resume} has taken {taken} "
                "steps already; give a larger total to go on"
            )
    else:
        scenario = {"env_config": args.env_config} if args.env_config else {}
        cfg = load_ppo_config(args.config, scenario)
    if args.seed is not None:
        cfg.seed = args.seed
    if args.total_timesteps is not None:
        cfg.n_timesteps = args.total_timesteps
    check_env_kwargs(cfg)
    return cfg


def check_env_kwargs(cfg: PPOConfig) -> None:
    """Build one environment of the config, so a wrong ``env_id`` or ``env_kwargs`` key (at any
    depth) is an error naming it before the run directory exists.

    :raises HisloInputError: naming the key or the id.
    """
    from hislo.envs.config import EnvConfig
    from hislo.envs.ids import framing_of
    from hislo.sims.errors import HisloInputError

    try:
        framing = framing_of(cfg.env_id)
        env_config = EnvConfig.from_kwargs(cfg.env_kwargs, framing, "env_kwargs")
        EnvConfig.from_kwargs(cfg.training_env_kwargs(), framing, "train_env_kwargs")
    except (ValueError, TypeError) as e:
        raise HisloInputError(f"config: {e}") from e
    teacher_config = env_config
    if cfg.warm_start is not None and cfg.warm_start.teacher_env_kwargs:
        try:
            teacher_config = EnvConfig.from_kwargs(
                teacher_env_kwargs(cfg, cfg.env_kwargs), framing, "warm_start.teacher_env_kwargs"
            )
        except (ValueError, TypeError) as e:
            raise HisloInputError(f"config: `warm_start.teacher_env_kwargs`: {e}") from e
    _check_estimate_takes_the_model(cfg, env_config.ageing.effects, teacher_config.ageing.effects)
    if cfg.warm_start is not None:
        from hislo.agents.dp import NAMES
        from hislo.agents.policies import policy_names

        teachers = policy_names(cfg.env_id)
        if cfg.warm_start.teacher not in teachers:
            raise HisloInputError(
                f"config: `warm_start.teacher` {cfg.warm_start.teacher!r} is not a baseline of "
                f"{cfg.env_id}; use one of {', '.join(teachers)}"
            )
        if cfg.warm_start.regret_scale is not None and (
            cfg.warm_start.teacher not in NAMES or framing != "shift" or cfg.algo != "maskable_ppo"
        ):
            # The teacher prices every action; the regret term leaves out the ones the env
            # masks, which only MaskablePPO never takes.
            raise HisloInputError(
                "config: `warm_start.regret_scale` needs the teacher certainty-equivalent on "
                "hislo/StrutMaintenance-v0 with algo maskable_ppo; got teacher "
                f"{cfg.warm_start.teacher!r} on {cfg.env_id} with algo {cfg.algo}: remove "
                "regret_scale"
            )


def _check_estimate_takes_the_model(
    cfg: PPOConfig, effects: dict[str, Any], teacher_effects: dict[str, Any]
) -> None:
    """Refuse the certainty-equivalent estimate (a teacher, or the belief entries) on a model
    whose ageing has effects beyond the source's (a fitted log's): it follows the source's
    ageing path (docs/plan.md). The teacher's model is ``warm_start.teacher_env_kwargs``'s
    where given (``teacher_effects``), the belief entries' always env_kwargs'."""
    from hislo.agents.dp import NAMES
    from hislo.sims.errors import HisloInputError

    uses, names = [], set()
    if cfg.observe_belief and effects:
        uses.append("`observe_belief`")
        names |= set(effects)
    if cfg.warm_start is not None and cfg.warm_start.teacher in NAMES and teacher_effects:
        uses.append(f"`warm_start.teacher` {cfg.warm_start.teacher!r}")
        names |= set(teacher_effects)
    if uses:
        listed = ", ".join(f"`{k}`" for k in sorted(names))
        raise HisloInputError(
            f"config: {' and '.join(uses)} read the certainty-equivalent estimate, which follows "
            f"the source's ageing path; the model's ageing sets {listed} (a fitted log's "
            "effects): set observe_belief: false and warm_start: {teacher: dp-policy} (without "
            "regret_scale and dagger_rounds), solve the teacher on a model without them "
            "(warm_start.teacher_env_kwargs: {ageing: ...}), or warm_start: null"
        )


def teacher_env_kwargs(cfg: PPOConfig, env_kwargs: dict[str, Any]) -> dict[str, Any]:
    """The env arguments the warm start's teacher is solved on: ``env_kwargs`` (where it acts)
    updated by ``warm_start.teacher_env_kwargs``."""
    assert cfg.warm_start is not None
    return env_kwargs | (cfg.warm_start.teacher_env_kwargs or {})


def teacher_policy(cfg: PPOConfig, env_kwargs: dict[str, Any]) -> tuple[str, Any]:
    """The warm start's teacher, solved on its own model (:func:`teacher_env_kwargs`) and
    acting in the env of ``env_kwargs``; named ``"<teacher> (teacher's model)"`` where the
    two models differ. A teacher that reads its env's true state is given this env."""
    from hislo.agents.evaluate import make_env
    from hislo.agents.policies import load_policy

    assert cfg.warm_start is not None
    if not cfg.warm_start.teacher_env_kwargs:
        return load_policy(cfg.warm_start.teacher, env_kwargs, cfg.env_id)
    name, teacher = load_policy(
        cfg.warm_start.teacher, teacher_env_kwargs(cfg, env_kwargs), cfg.env_id
    )
    name = f"{name} (teacher's model)"
    if getattr(teacher, "needs_env", False):  # the DP policy: its table, this env's true state
        from hislo.agents.dp import DPPolicy

        teacher = DPPolicy(teacher.solution, make_env(env_kwargs, cfg.env_id), name)
    return name, teacher


def make_run_dir(args: Args, cfg: PPOConfig) -> Path:
    """Create the run directory, write ``config.yaml`` and add this command to ``command.txt``.

    :param args: the command line (``--resume`` or ``--run-dir`` name the directory).
    :param cfg: the config in force; its ``name`` names a new directory under ``runs/``.
    :return: the run directory.
    """
    import yaml

    run_dir = (
        args.resume or args.run_dir or Path("runs") / f"{cfg.name}-{time.strftime('%Y%m%d-%H%M%S')}"
    )
    run_dir.mkdir(parents=True, exist_ok=True)
    from hislo.sims.io import write_text

    dumped = yaml.safe_dump(cfg.model_dump(mode="json"), sort_keys=False)  # paths as text
    write_text(run_dir / "config.yaml", dumped)
    with open(run_dir / "command.txt", "a", encoding="utf-8") as fh:
        fh.write(shlex.join([sys.executable, *sys.argv]) + "\n")
    return run_dir


def seed_everything(seed: int) -> None:
    """Seed the global generators of random, numpy and torch, and keep torch to one thread.

    The environments and PPO take the seed themselves (:func:`make_envs`, :func:`make_model`).

    :param seed: the config's seed.
    """
    import numpy as np
    import torch

    random.seed(seed)
    np.random.seed(seed)  # noqa: NPY002 (libraries that still read the global state)
    torch.manual_seed(seed)
    torch.set_num_threads(1)  # small networks: threads only add overhead on 2 cores


def checkpoint_paths(run_dir: Path, steps: int) -> tuple[Path, Path]:
    """The model and VecNormalize files of the checkpoint at ``steps``.

    Named as SB3's CheckpointCallback names them with ``name_prefix="ppo"``, so that the
    checkpoints it writes and the one :func:`save` writes are found alike by --resume.

    :param run_dir: the run directory.
    :param steps: the model's step counter.
    :return: ``(model .zip, VecNormalize .pkl)``.
    """
    folder = run_dir / "checkpoints"
    return folder / f"ppo_{steps}_steps.zip", folder / f"ppo_vecnormalize_{steps}_steps.pkl"


def checkpoint_steps(model: Path) -> int:
    """The step counter a checkpoint's model file is named by (:func:`checkpoint_paths`)."""
    return int(model.stem.split("_")[-2])


def latest_checkpoint(run_dir: Path) -> tuple[Path, Path | None]:
    """The newest checkpoint in ``run_dir/checkpoints`` and its VecNormalize statistics.

    :param run_dir: the run directory to resume.
    :return: ``(model .zip, VecNormalize .pkl or None where the run has none)``.
    :raises FileNotFoundError: the run has no checkpoint.
    """
    steps = [checkpoint_steps(p) for p in (run_dir / "checkpoints").glob("ppo_*_steps.zip")]
    if not steps:
        raise FileNotFoundError(f"{run_dir}: no checkpoints to resume from")
    model, stats = checkpoint_paths(run_dir, max(steps))
    return model, stats if stats.exists() else None


def eval_seed(cfg: PPOConfig) -> int:
    """The seed of the evaluation episodes: not the training ones, nor the comparison's
    (:meth:`~hislo.agents.ppo_config.PPOConfig.seed_sets`)."""
    return cfg.eval_seed


def make_envs(
    cfg: PPOConfig, vecnormalize_stats: Path | None, observer: Any = None
) -> tuple[VecEnv, VecEnv]:
    """The ``cfg.n_envs`` training environments and the evaluation environments (one per
    evaluation episode, so an evaluation runs its episodes side by side).

    Training envs take ``env_kwargs`` with ``train_env_kwargs`` on top (random start ages, say);
    the evaluation env takes ``env_kwargs`` alone: the task the policy is judged on.

    With normalisation, the training envs are wrapped in VecNormalize (statistics loaded from
    ``vecnormalize_stats`` where given) and the evaluation env in a frozen VecNormalize of the
    observations only, whose statistics EvalCallback copies from training before each evaluation.

    :param cfg: the config.
    :param vecnormalize_stats: VecNormalize statistics to continue from (None: fresh ones).
    :param observer: appends the teacher's belief to both envs' observations
        (``observe_belief``), next to the env so every other wrapper sees it.
    :return: ``(env, eval_env)``.
    """
    from stable_baselines3.common.env_util import make_vec_env
    from stable_baselines3.common.vec_env import VecNormalize

    import hislo.envs  # noqa: F401  (registers the environments)

    if cfg.vec_env == "batched":
        from stable_baselines3.common.vec_env import VecMonitor

        from hislo.envs import make_sb3_vec_env

        # One numpy core for all trucks; truck i is seeded seed + i as make_vec_env seeds env i.
        # Both wrapped alike, so EvalCallback can copy the normalisation statistics across.
        env = VecMonitor(
            make_sb3_vec_env(cfg.env_id, cfg.n_envs, cfg.seed, **cfg.training_env_kwargs())
        )
        eval_env = VecMonitor(
            make_sb3_vec_env(cfg.env_id, cfg.eval_episodes, eval_seed(cfg), **cfg.env_kwargs)
        )
    else:
        env = make_vec_env(
            cfg.env_id, n_envs=cfg.n_envs, seed=cfg.seed, env_kwargs=cfg.training_env_kwargs()
        )
        eval_env = make_vec_env(
            cfg.env_id, n_envs=cfg.eval_episodes, seed=eval_seed(cfg), env_kwargs=cfg.env_kwargs
        )
    if observer is not None:
        from hislo.agents.belief_observation import BeliefObservationVecEnv

        env = BeliefObservationVecEnv(env, observer)
        eval_env = BeliefObservationVecEnv(eval_env, observer)
    if cfg.reward_scale is not None:
        from hislo.agents.reward_scale import ScaleReward

        # Outside VecMonitor, so the logged episode returns stay in the env's units; both
        # chains alike, so EvalCallback can copy the normalisation statistics across.
        env = ScaleReward(env, cfg.reward_scale)
        eval_env = ScaleReward(eval_env, cfg.reward_scale)
    norm = cfg.normalize_kwargs()
    if norm is None:
        return env, eval_env
    if vecnormalize_stats is not None:
        env = VecNormalize.load(str(vecnormalize_stats), env)
    else:
        env = VecNormalize(env, **norm)
    eval_env = VecNormalize(eval_env, norm_obs=norm["norm_obs"], norm_reward=False, training=False)
    return env, eval_env


def make_model(cfg: PPOConfig, env: VecEnv, run_dir: Path, checkpoint: Path | None) -> PPO:
    """A new PPO, or the one saved in ``checkpoint`` with its step counter.

    On the CPU: networks this small train faster there than on a GPU.

    :param cfg: the config (policy, seed and hyperparameters of a new model).
    :param env: the training environments.
    :param run_dir: the run directory, where TensorBoard writes.
    :param checkpoint: a checkpoint to continue from (None: a new model).
    :return: the model.
    """
    from hislo.agents.sb3_policy import algorithm_class

    algo = algorithm_class(cfg.algo)
    if checkpoint is not None:
        model = algo.load(checkpoint, env=env, device="cpu", tensorboard_log=str(run_dir))
        print(f"resuming from {checkpoint} at step {model.num_timesteps}")
        return model
    return algo(
        cfg.policy,
        env,
        seed=cfg.seed,
        device="cpu",
        verbose=0,
        tensorboard_log=str(run_dir),
        **cfg.ppo_kwargs(),
    )


def warm_start(cfg: PPOConfig, model: PPO, run_dir: Path, observer: Any = None) -> None:
    """Behaviour-clone ``cfg.warm_start.teacher`` into the new model before PPO trains, and save
    the clone as ``bc_model.zip`` (the comparison reports it beside the trained model).

    :param cfg: the config (teacher, episodes, epochs; the training env's kwargs and discount).
    :param model: the new model, changed in place.
    :param run_dir: the run directory.
    :param observer: the belief entries the model sees (``observe_belief``), or None.
    """
    from hislo.agents.dp import CARRIED, certainty_equivalent_policy, forget_action_costs
    from hislo.agents.evaluate import make_env
    from hislo.agents.warm_start import behaviour_clone, collect_demonstrations
    from hislo.sims.io import write_json

    ws = cfg.warm_start
    assert ws is not None
    t0 = time.perf_counter()
    # Loaded once for every round: the DP-based teachers solve the env's DP when loaded.
    costed = ws.regret_scale is not None
    if costed:  # the teacher that prices its actions (checked at load: per shift, the CE)
        teacher = certainty_equivalent_policy(
            make_env(teacher_env_kwargs(cfg, cfg.training_env_kwargs()), cfg.env_id),
            name=ws.teacher,
            keep_action_costs=True,
            carry_over=ws.teacher == CARRIED,
        )
    else:
        _, teacher = teacher_policy(cfg, cfg.training_env_kwargs())
    rounds = []
    demos = None
    # Round 0: the teacher acts. Then DAgger: the clone acts, the teacher labels where it went.
    for r in range(ws.dagger_rounds + 1):
        new = collect_demonstrations(
            teacher,
            cfg.env_id,
            cfg.training_env_kwargs(),
            ws.episodes,
            ws.seed + r * ws.episodes,
            cfg.gamma,
            cfg.reward_scale or 1.0,
            student=model if r > 0 else None,
            regrets=costed,
            observer=observer,
        )
        demos = new if demos is None else demos.merged(new)
        fit = behaviour_clone(
            model,
            demos,
            ws.epochs,
            learning_rate=ws.learning_rate,
            seed=cfg.seed + r,
            label_smoothing=ws.label_smoothing,
            class_weighting=ws.class_weighting,
            regret_scale=ws.regret_scale,
            regret_cap=ws.regret_cap,
        )
        acted = "teacher" if r == 0 else "clone"
        rounds.append(
            {
                "round": r,
                "acted": acted,
                "failures": new.failures,
                "mean_cost": new.mean_cost,
                "steps": len(demos.actions),
                **fit,
            }
        )
        print(f"warm start round {r} ({acted} acted): {json.dumps(rounds[-1])}")
    assert demos is not None
    if costed:  # the comparison needs the teacher's policy only, not its 1 GB of costs
        forget_action_costs()
    model.save(run_dir / "bc_model.zip")
    summary = {
        "teacher": ws.teacher,
        "episodes": demos.episodes,
        "steps": len(demos.actions),
        "teacher_failures": rounds[0]["failures"],
        **fit,
        "rounds": rounds,
        "seconds": round(time.perf_counter() - t0, 1),
    }
    write_json(run_dir / "warm_start.json", summary)
    print(f"warm start: {json.dumps(summary)}")


def make_callbacks(cfg: PPOConfig, eval_env: VecEnv, run_dir: Path) -> CallbackList:
    """Checkpoints (for --resume), evaluations (``best_model.zip``, ``eval/``), the maintenance
    scalars in TensorBoard, and after a warm start the critic's warm-up where configured.

    The config counts its frequencies in environment steps over all envs, SB3 in calls of the
    callback, each of which steps every env once: hence the division by ``n_envs``.

    :param cfg: the config.
    :param eval_env: the evaluation environment.
    :param run_dir: the run directory.
    :return: the callbacks, in one list.
    """
    from stable_baselines3.common.callbacks import CallbackList, CheckpointCallback

    from hislo.agents.callbacks import (
        CriticWarmup,
        HParamsLogger,
        MaintenanceLogger,
        PairedEvalCallback,
        SaveStatsWithBestModel,
    )

    per_env = max(1, cfg.n_envs)
    warmup = cfg.warm_start.critic_warmup_steps if cfg.warm_start is not None else 0
    return CallbackList(
        [
            *([CriticWarmup(warmup)] if warmup else []),
            CheckpointCallback(
                save_freq=max(1, cfg.checkpoint_freq // per_env),
                save_path=str(run_dir / "checkpoints"),
                name_prefix="ppo",  # as checkpoint_paths() names them
                save_vecnormalize=True,
            ),
            PairedEvalCallback(
                eval_env,
                eval_seed(cfg),
                best_model_save_path=str(run_dir),
                log_path=str(run_dir / "eval"),
                eval_freq=max(1, cfg.eval_freq // per_env),
                n_eval_episodes=cfg.eval_episodes,
                deterministic=True,
                # best_model.zip travels with the normalisation statistics of its moment.
                callback_on_new_best=SaveStatsWithBestModel(str(run_dir)),
            ),
            MaintenanceLogger(),
            HParamsLogger(flat_hparams(cfg)),
        ]
    )


def flat_hparams(cfg: PPOConfig) -> dict[str, float | int | str | bool]:
    """The config as flat TensorBoard hparams (nested values as ``a.b``, lists as text).

    :param cfg: the config.
    """
    out: dict[str, float | int | str | bool] = {}

    def walk(prefix: str, value: Any) -> None:
        if isinstance(value, dict):
            for k, v in value.items():
                walk(f"{prefix}.{k}" if prefix else str(k), v)
        elif isinstance(value, bool | int | float | str):
            out[prefix] = value
        else:
            out[prefix] = str(value)

    walk("", cfg.model_dump())
    return out


def train(model: PPO, callbacks: CallbackList, n_timesteps: int, resumed: bool) -> bool:
    """Train until the model's step counter reaches ``n_timesteps``, or Ctrl-C.

    :param model: the model, new or resumed.
    :param callbacks: from :func:`make_callbacks`.
    :param n_timesteps: the steps to reach in all, those of earlier invocations included.
    :param resumed: whether the model comes from a checkpoint (its step counter is then kept,
        and TensorBoard goes on in the run's latest ``ppo_<n>/`` folder).
    :return: whether Ctrl-C stopped the training.
    """
    try:
        model.learn(
            total_timesteps=max(0, n_timesteps - model.num_timesteps),
            callback=callbacks,
            progress_bar=True,
            reset_num_timesteps=not resumed,
            tb_log_name="ppo",
        )
    except KeyboardInterrupt:
        return True
    return False


def save(model: PPO, env: VecEnv, run_dir: Path) -> Path:
    """Save the model at its last step: a checkpoint, ``final_model.zip``, ``vecnormalize.pkl``
    (with normalisation), and ``best_model.zip`` where no evaluation has written one.

    :param model: the trained model.
    :param env: the training environments, whose VecNormalize statistics are saved.
    :param run_dir: the run directory.
    :return: the checkpoint's model file.
    """
    from stable_baselines3.common.vec_env import VecNormalize

    from hislo.agents.callbacks import BEST_STATS

    ckpt, stats = checkpoint_paths(run_dir, model.num_timesteps)
    ckpt.parent.mkdir(parents=True, exist_ok=True)
    model.save(ckpt)
    if isinstance(env, VecNormalize):
        env.save(str(stats))
        env.save(str(run_dir / "vecnormalize.pkl"))
    model.save(run_dir / "final_model.zip")
    if not (run_dir / "best_model.zip").exists():
        model.save(run_dir / "best_model.zip")
        if isinstance(env, VecNormalize):
            env.save(str(run_dir / BEST_STATS))
    return ckpt


def compare_with_baselines(
    cfg: PPOConfig, run_dir: Path, timesteps: int
) -> tuple[dict[str, Any], str]:
    """Run ``best_model.zip``, the env's baselines and the tuned fixed schedule on the same
    ``cfg.compare_episodes`` episodes (common random numbers), and write ``comparison/``.

    :param cfg: the config (environment, episodes and their first seed).
    :param run_dir: the run directory, whose best model and statistics are compared.
    :param timesteps: the model's step counter, recorded in the report.
    :return: the report and its Markdown table.
    """
    from hislo.agents.baselines import tune_fixed
    from hislo.agents.evaluate import evaluate, figures, markdown_table
    from hislo.agents.policies import baselines_for
    from hislo.agents.sb3_policy import load_sb3_policy
    from hislo.sims.io import save_figure, write_json, write_text

    tuned, grid = tune_fixed(cfg.env_kwargs, env_id=cfg.env_id)
    ppo_name, ppo = load_sb3_policy(run_dir)
    # tuned-fixed is listed by the schedule it chose, e.g. "tuned-fixed (SM 60 h)".
    tuned_name = getattr(tuned, "name", "tuned-fixed")
    policies = {**baselines_for(cfg.env_id, cfg.env_kwargs), tuned_name: tuned}
    if cfg.warm_start is not None:  # the teacher, beside its clone and PPO
        name, teacher = teacher_policy(cfg, cfg.env_kwargs)
        policies.setdefault(name, teacher)
    if (run_dir / "bc_model.zip").exists():  # the warm start, before PPO trained it
        policies["behaviour clone (before PPO)"] = load_sb3_policy(run_dir / "bc_model.zip")[1]
    policies[ppo_name] = ppo
    report, traces = evaluate(
        policies,
        cfg.compare_episodes,
        cfg.compare_seed,
        cfg.env_kwargs,
        env_id=cfg.env_id,
        progress=True,
    )
    report["tuned_fixed_grid"] = grid
    report["tuned_fixed"] = tuned_name
    report["timesteps"] = timesteps
    out = run_dir / "comparison"
    write_json(out / "report.json", report)
    table = markdown_table(report)
    write_text(out / "report.md", table)
    for name, fig in figures(report, traces):
        save_figure(out / name, fig)
    return report, table


def print_summary(report: dict[str, Any], table: str, episodes: int, run_dir: Path) -> None:
    """Print the comparison: its table, the run directory, and the paired total-cost
    differences from the fixed 40-hour schedule as JSON.

    :param report: from :func:`compare_with_baselines`.
    :param table: its Markdown table.
    :param episodes: the number of paired episodes.
    :param run_dir: the run directory.
    """
    print(
        f"\n{report['timesteps']} steps; {episodes} paired episodes "
        f"(tuned-fixed = {report['tuned_fixed']}):\n"
    )
    print(table)
    print(f"run directory: {run_dir}")
    evaluate = f"hislo evaluate --policy {run_dir} --baseline tuned-fixed --out {run_dir}/eval"
    print(f"re-evaluate:   {evaluate}")
    print(f"TensorBoard:   tensorboard --logdir {run_dir}")
    paired = report["paired_vs_fixed_sm_40"]
    print(json.dumps({name: diff["total_cost"] for name, diff in paired.items()}, indent=1))


def main(argv: list[str] | None = None) -> int:
    """Train, save, and compare with the fixed schedules.

    :param argv: the arguments after the program name (None: ``sys.argv[1:]``).
    :return: the exit status: 0, 2 for a bad config, 130 after Ctrl-C (saved: --resume goes on).
    """
    # -- 1. arguments
    args = parse_args(argv)

    # -- 2. config: a bad one is a message and exit status 2, not a traceback
    from hislo.sims.errors import HisloInputError

    try:
        cfg = load_config(args)
    except HisloInputError as e:
        print(f"train.py: error: {e}", file=sys.stderr)
        return 2

    # -- 3. run directory: config.yaml and command.txt first, so every run says how it was made
    run_dir = make_run_dir(args, cfg)

    # -- 4. seeding (random, numpy, torch)
    seed_everything(cfg.seed)

    # -- 5. environments; with --resume, normalised by the last checkpoint's statistics
    #    (with observe_belief, the observations carry the teacher's estimate: its DP solved)
    checkpoint, stats = latest_checkpoint(run_dir) if args.resume else (None, None)
    observer = None
    if cfg.observe_belief:
        from hislo.agents.belief_observation import (
            belief_observer,
            belief_teacher,
            check_belief_model,
            save_belief_model,
        )

        observer = belief_observer(cfg.env_id, cfg.env_kwargs, belief_teacher(cfg))
        if checkpoint is None:
            save_belief_model(observer, run_dir)
        else:
            check_belief_model(observer, run_dir)
    env, eval_env = make_envs(cfg, stats, observer)

    # -- 6. model: new, or the last checkpoint's; a new one may first clone a teacher
    model = make_model(cfg, env, run_dir, checkpoint)
    if cfg.warm_start is not None and checkpoint is None:
        warm_start(cfg, model, run_dir, observer)

    # -- 7. train (Ctrl-C stops it early; what was learned is still saved below)
    callbacks = make_callbacks(cfg, eval_env, run_dir)
    interrupted = train(model, callbacks, cfg.n_timesteps, resumed=checkpoint is not None)

    # -- 8. save (the TensorBoard events flushed too: the run's page reads them)
    ckpt = save(model, env, run_dir)
    model.logger.close()
    env.close()
    eval_env.close()
    if interrupted:
        print(
            f"interrupted at step {model.num_timesteps}: checkpoint {ckpt}; continue with "
            f"python train.py --resume {run_dir}"
        )
        return 130

    # -- 9. compare with the fixed schedules on common random numbers; the run's page
    report, table = compare_with_baselines(cfg, run_dir, model.num_timesteps)
    from hislo.agents.report import write_report_html

    page = write_report_html(run_dir)
    print_summary(report, table, cfg.compare_episodes, run_dir)
    print(f"report page:   {page} (hislo report {run_dir} rebuilds it)")
    return 0


if __name__ == "__main__":
    sys.exit(main())
