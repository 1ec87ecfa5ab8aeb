"""Train PPO to plan strut maintenance, then compare it with the fixed 40-hour schedule.

    python train.py --config configs/ppo.yaml [--seed S] [--total-timesteps N]
                    [--run-dir DIR] [--resume DIR]

Read top to bottom: arguments, config, run directory, seeding, environments, model, callbacks,
training, saving, and the comparison with the baselines on common random numbers.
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


@dataclass
class Args:
    """Command-line arguments."""

    config: Path
    """The PPO config (YAML, rl-baselines3-zoo conventions; configs/ppo.yaml)."""
    seed: int | None
    """Overrides the config's seed."""
    total_timesteps: int | None
    """Overrides the config's n_timesteps."""
    run_dir: Path | None
    """Where to write the run (default runs/<name>-<timestamp>)."""
    resume: Path | None
    """A run directory to continue from its last checkpoint (step counter kept)."""


def parse_args(argv: list[str] | None = None) -> Args:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--config", type=Path, default=Path("configs/ppo.yaml"))
    p.add_argument("--seed", type=int)
    p.add_argument("--total-timesteps", type=int)
    p.add_argument("--run-dir", type=Path)
    p.add_argument("--resume", type=Path)
    ns = p.parse_args(argv)
    if ns.total_timesteps is not None and ns.total_timesteps < 1:
        p.error(f"--total-timesteps must be at least 1, got {ns.total_timesteps}")
    return Args(ns.config, ns.seed, ns.total_timesteps, ns.run_dir, ns.resume)


def latest_checkpoint(run_dir: Path) -> tuple[Path, Path | None]:
    """The newest checkpoint zip in ``run_dir/checkpoints`` and its VecNormalize statistics."""
    zips = sorted(
        (run_dir / "checkpoints").glob("ppo_*_steps.zip"), key=lambda p: int(p.stem.split("_")[-2])
    )
    if not zips:
        raise FileNotFoundError(f"{run_dir}: no checkpoints to resume from")
    stats = zips[-1].with_name(
        zips[-1].name.replace("ppo_", "ppo_vecnormalize_").replace(".zip", ".pkl")
    )
    return zips[-1], stats if stats.exists() else None


def main(argv: list[str] | None = None) -> int:
    args = parse_args(argv)

    # -- config --------------------------------------------------------------------------------
    from hislo.agents.ppo_config import load_ppo_config
    from hislo.sims.errors import HisloInputError

    config_path = args.resume / "config.yaml" if args.resume else args.config
    try:
        cfg = load_ppo_config(config_path)
    except HisloInputError as e:
        print(f"train.py: error: {e}", file=sys.stderr)
        return 2
    if args.seed is not None:
        cfg.seed = args.seed
    if args.total_timesteps is not None:
        cfg.n_timesteps = args.total_timesteps

    # -- run directory -------------------------------------------------------------------------
    import yaml

    run_dir = (
        args.resume or args.run_dir or Path("runs") / f"{cfg.name}-{time.strftime('%Y%m%d-%H%M%S')}"
    )
    run_dir.mkdir(parents=True, exist_ok=True)
    (run_dir / "config.yaml").write_text(yaml.safe_dump(cfg.model_dump(), sort_keys=False))
    with open(run_dir / "command.txt", "a", encoding="utf-8") as fh:
        fh.write(shlex.join([sys.executable, *sys.argv]) + "\n")

    # -- seeding -------------------------------------------------------------------------------
    import numpy as np
    import torch

    random.seed(cfg.seed)
    np.random.seed(cfg.seed)  # noqa: NPY002 (libraries that still read the global state)
    torch.manual_seed(cfg.seed)
    torch.set_num_threads(1)  # small networks: threads only add overhead on 2 cores

    # -- environments --------------------------------------------------------------------------
    from stable_baselines3 import PPO
    from stable_baselines3.common.callbacks import CallbackList, CheckpointCallback, EvalCallback
    from stable_baselines3.common.env_util import make_vec_env
    from stable_baselines3.common.vec_env import VecNormalize

    import hislo.envs  # noqa: F401  (registers the environments)

    env = make_vec_env(cfg.env_id, n_envs=cfg.n_envs, seed=cfg.seed, env_kwargs=cfg.env_kwargs)
    eval_env = make_vec_env(cfg.env_id, n_envs=1, seed=cfg.seed + 10_000, env_kwargs=cfg.env_kwargs)
    norm = cfg.normalize_kwargs()
    resume_from, resume_stats = latest_checkpoint(run_dir) if args.resume else (None, None)
    if norm is not None:
        if resume_stats is not None:
            env = VecNormalize.load(str(resume_stats), env)
        else:
            env = VecNormalize(env, **norm)
        eval_env = VecNormalize(
            eval_env, norm_obs=norm["norm_obs"], norm_reward=False, training=False
        )

    # -- model ---------------------------------------------------------------------------------
    if resume_from is not None:
        model = PPO.load(resume_from, env=env, device="cpu", tensorboard_log=str(run_dir))
        print(f"resuming from {resume_from} at step {model.num_timesteps}")
    else:
        model = PPO(
            cfg.policy,
            env,
            seed=cfg.seed,
            device="cpu",
            verbose=0,
            tensorboard_log=str(run_dir),
            **cfg.ppo_kwargs(),
        )

    # -- callbacks -----------------------------------------------------------------------------
    from hislo.agents.callbacks import MaintenanceLogger

    per_env = max(1, cfg.n_envs)
    callbacks = CallbackList(
        [
            CheckpointCallback(
                save_freq=max(1, cfg.checkpoint_freq // per_env),
                save_path=str(run_dir / "checkpoints"),
                name_prefix="ppo",
                save_vecnormalize=True,
            ),
            EvalCallback(
                eval_env,
                best_model_save_path=str(run_dir),
                log_path=str(run_dir / "eval"),
                eval_freq=max(1, cfg.eval_freq // per_env),
                n_eval_episodes=cfg.eval_episodes,
                deterministic=True,
            ),
            MaintenanceLogger(),
        ]
    )

    # -- training (Ctrl-C saves a checkpoint) --------------------------------------------------
    remaining = max(0, cfg.n_timesteps - model.num_timesteps)
    interrupted = False
    try:
        model.learn(
            total_timesteps=remaining,
            callback=callbacks,
            progress_bar=True,
            reset_num_timesteps=resume_from is None,
            tb_log_name="ppo",
        )
    except KeyboardInterrupt:
        interrupted = True
    ckpt = run_dir / "checkpoints" / f"ppo_{model.num_timesteps}_steps.zip"
    ckpt.parent.mkdir(parents=True, exist_ok=True)
    model.save(ckpt)
    if isinstance(env, VecNormalize):
        env.save(str(ckpt.with_name(f"ppo_vecnormalize_{model.num_timesteps}_steps.pkl")))
        env.save(str(run_dir / "vecnormalize.pkl"))
    model.save(run_dir / "final_model.zip")
    if not (run_dir / "best_model.zip").exists():
        model.save(run_dir / "best_model.zip")
    env.close()
    eval_env.close()
    if interrupted:
        print(
            f"interrupted at step {model.num_timesteps}: checkpoint {ckpt}; continue with "
            f"python train.py --resume {run_dir}"
        )
        return 130

    # -- comparison with the baselines (common random numbers) -------------------------------
    from hislo.agents.evaluate import baselines_for, evaluate, figures, markdown_table, tune_fixed
    from hislo.agents.sb3_policy import load_sb3_policy
    from hislo.sims.io import save_figure, write_json, write_text

    tuned, grid = tune_fixed(cfg.env_kwargs, env_id=cfg.env_id)
    ppo_name, ppo = load_sb3_policy(run_dir)
    policies = {**baselines_for(cfg.env_id, cfg.env_kwargs), "tuned-fixed": tuned, ppo_name: ppo}
    report, traces = evaluate(
        policies, cfg.compare_episodes, cfg.compare_seed, cfg.env_kwargs, env_id=cfg.env_id
    )
    report["tuned_fixed_grid"] = grid
    report["tuned_fixed"] = getattr(tuned, "name", "tuned-fixed")
    report["timesteps"] = model.num_timesteps
    out = run_dir / "comparison"
    write_json(out / "report.json", report)
    table = markdown_table(report)
    write_text(out / "report.md", table)
    for name, fig in figures(report, traces):
        save_figure(out / name, fig)
    print(
        f"\n{model.num_timesteps} steps; {cfg.compare_episodes} paired episodes "
        f"(tuned-fixed = {report['tuned_fixed']}):\n"
    )
    print(table)
    print(f"run directory: {run_dir}")
    print(
        json.dumps(
            {
                k: report["paired_vs_fixed_sm_40"][k]["total_cost"]
                for k in report["paired_vs_fixed_sm_40"]
            },
            indent=1,
        )
    )
    return 0


if __name__ == "__main__":
    sys.exit(main())
