"""PPO training throughput (env + learner), side by side in one process: SB3's DummyVecEnv of
4 single envs (the old default) against the batched env, and where the time goes.

Each run trains PPO (MlpPolicy 64x64; fixed hyperparameters: a 2,048-step rollout, batch 256,
5 epochs, gamma 0.999) for the same number of steps on ``hislo/StrutMaintenance-v0``. Where
the time goes: a wrapper times the env's ``step`` calls, PPO's ``train`` (the gradient
updates) is timed, and the rest is the rollout's own work (the policy's forward passes and
the rollout buffer; also the set-up, callbacks and logging). Rates count the steps taken:
whole rollouts, so at least ``--timesteps``.

    python benchmarks/bench_ppo.py [--timesteps 60000] [--batched-envs 64]
"""

from __future__ import annotations

import argparse
import time
from typing import Any

import torch
from stable_baselines3 import PPO
from stable_baselines3.common.env_util import make_vec_env
from stable_baselines3.common.vec_env import VecEnvWrapper, VecMonitor

import hislo.envs  # noqa: F401  (registers the ids)
from hislo.envs import make_sb3_vec_env

ENV_ID = "hislo.envs:hislo/StrutMaintenance-v0"


class StepTimer(VecEnvWrapper):
    """Adds up the wall time spent inside the wrapped env's ``step``."""

    def __init__(self, venv: Any) -> None:
        super().__init__(venv)
        self.seconds = 0.0

    def reset(self) -> Any:
        return self.venv.reset()

    def step_wait(self) -> Any:
        t0 = time.perf_counter()
        out = self.venv.step_wait()
        self.seconds += time.perf_counter() - t0
        return out


class TimedPPO(PPO):
    """PPO that adds up the wall time of its updates (``train``: the epochs of minibatches)."""

    update_seconds = 0.0

    def train(self) -> None:
        t0 = time.perf_counter()
        super().train()
        self.update_seconds += time.perf_counter() - t0


def train(env: Any, n_envs: int, timesteps: int) -> tuple[int, float, float, float]:
    """Steps taken (whole rollouts: at least ``timesteps``) and the wall seconds of ``learn``:
    in all, inside the env's steps, inside the updates."""
    timer = StepTimer(env)
    n_steps = max(8, 2048 // n_envs)
    model = TimedPPO(
        "MlpPolicy",
        timer,
        n_steps=n_steps,
        batch_size=256,
        n_epochs=5,
        gamma=0.999,
        policy_kwargs={"net_arch": [64, 64]},
        seed=0,
        device="cpu",
        verbose=0,
    )
    t0 = time.perf_counter()
    model.learn(timesteps)
    return model.num_timesteps, time.perf_counter() - t0, timer.seconds, model.update_seconds


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--timesteps", type=int, default=60_000)
    parser.add_argument("--batched-envs", type=int, default=64)
    args = parser.parse_args()
    torch.set_num_threads(2)
    dummy = make_vec_env(ENV_ID, n_envs=4, seed=0)
    d_steps, d_total, d_env, d_update = train(dummy, 4, args.timesteps)
    batched = VecMonitor(make_sb3_vec_env(ENV_ID, args.batched_envs, seed=0))
    b_steps, b_total, b_env, b_update = train(batched, args.batched_envs, args.timesteps)
    print("| setup | steps/s | env | policy forward, rollout buffer and the rest | update |")
    print("|---|---|---|---|---|")
    rates = []
    for name, steps, total, env_s, update_s in (
        ("DummyVecEnv x 4", d_steps, d_total, d_env, d_update),
        (f"batched x {args.batched_envs}", b_steps, b_total, b_env, b_update),
    ):
        rest_s = total - env_s - update_s
        rates.append(steps / total)
        print(
            f"| {name} | {steps / total:,.0f} | {env_s / total:.0%} | "
            f"{rest_s / total:.0%} | {update_s / total:.0%} |"
        )
    print(f"speed-up: {rates[1] / rates[0]:.2f}x")


if __name__ == "__main__":
    main()
