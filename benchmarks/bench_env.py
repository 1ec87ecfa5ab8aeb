"""Environment speed, side by side in one process on one core: the single env, the batched env
at several sizes, and the bare ageing process those trucks run on.

Every run steps ``hislo/StrutMaintenance-v0`` trucks with the same rule (SM every fifth 8-hour
step, CM when a shock is pending), surrogate physics. The bare process advances the same number
of trucks the same hours with per-truck random streams and the same SMs (no seat metrics,
costs, rewards or observations), once with those SMs only and once with the rule's CMs too,
the ageing the env's trucks actually run. Prints truck-steps per second and the ratios: medians
of ``--rounds`` rounds, the env and the bare process in turn within each (the machine is
noisy).

    python benchmarks/bench_env.py [--truck-steps 40000] [--sizes 1 16 64 256 1024] [--rounds 3]
"""

from __future__ import annotations

import argparse
import os
import time
from collections.abc import Callable

os.environ.setdefault("OMP_NUM_THREADS", "1")  # one core, as the issue asks

import gymnasium as gym
import numpy as np

import hislo.envs  # noqa: F401  (registers the ids)
from hislo.envs.observation import Obs
from hislo.envs.vector import StrutMaintenanceVectorEnv
from hislo.sims.ageing.config import AgeingConfig
from hislo.sims.ageing.process import AgeingProcess, Maintenance


def rule(obs: np.ndarray, step: int) -> np.ndarray:
    """SM every fifth step, CM where a shock is pending (trucks rarely fail)."""
    return np.where(obs[:, Obs.PENDING_SHOCKS] > 0, 2, 1 if step % 5 == 0 else 0)


def single_env_rate(truck_steps: int, strut_model: str) -> float:
    env = gym.make("hislo.envs:hislo/StrutMaintenance-v0", strut_model=strut_model).unwrapped
    obs, _ = env.reset(seed=0)
    t0 = time.perf_counter()
    for i in range(truck_steps):
        obs, _, term, trunc, _ = env.step(int(rule(obs[None], i)[0]))
        if term or trunc:
            obs, _ = env.reset()
    return truck_steps / (time.perf_counter() - t0)


def batched_env_rate(n: int, truck_steps: int, strut_model: str) -> float:
    env = StrutMaintenanceVectorEnv(n, strut_model=strut_model)
    obs, _ = env.reset(seed=0)
    steps = max(10, truck_steps // n)
    t0 = time.perf_counter()
    for i in range(steps):
        obs, *_ = env.step(rule(obs, i))
    return steps * n / (time.perf_counter() - t0)


def bare_process_rate(n: int, truck_steps: int, with_cm: bool = False) -> float:
    """The ageing process alone: SM every fifth step (and, ``with_cm``, the rule's CMs where
    a shock is pending, as the env's trucks get them), 8 hours a step."""
    rngs = [np.random.default_rng(i) for i in range(n)]
    process = AgeingProcess(AgeingConfig(), rngs)
    state = process.new_state(n)
    steps = max(10, truck_steps // n)
    sm = np.full(n, int(Maintenance.SM))
    operate = np.zeros(n, dtype=np.int64)
    t0 = time.perf_counter()
    for i in range(steps):
        if with_cm:
            scheduled = sm if i % 5 == 0 else operate
            process.apply(state, np.where(state.pending_shocks.max(axis=1) > 0, 2, scheduled))
        elif i % 5 == 0:
            process.apply(state, sm)
        process.advance(state, 8, path=True)
    return steps * n / (time.perf_counter() - t0)


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--truck-steps", type=int, default=40_000)
    parser.add_argument("--sizes", type=int, nargs="+", default=[1, 16, 64, 256, 1024])
    parser.add_argument(
        "--strut-model", default="hydropneumatic", choices=("linear", "hydropneumatic")
    )
    parser.add_argument("--rounds", type=int, default=3)
    args = parser.parse_args()

    def median(rate: Callable[[], float]) -> float:
        return float(np.median([rate() for _ in range(args.rounds)]))

    single = median(lambda: single_env_rate(min(args.truck_steps, 5_000), args.strut_model))
    print(f"single env ({args.strut_model}): {single:,.0f} steps/s")
    print(
        "| N | batched env steps/s | bare process steps/s | env / bare cost | "
        "bare with the CMs too | env / that | vs single env |"
    )
    print("|---|---|---|---|---|---|---|")
    for n in args.sizes:
        env_rates, bare_rates, cm_rates = [], [], []
        for _ in range(args.rounds):
            env_rates.append(batched_env_rate(n, args.truck_steps, args.strut_model))
            bare_rates.append(bare_process_rate(n, args.truck_steps))
            cm_rates.append(bare_process_rate(n, args.truck_steps, with_cm=True))
        env_rate, bare = float(np.median(env_rates)), float(np.median(bare_rates))
        bare_cm = float(np.median(cm_rates))
        print(
            f"| {n} | {env_rate:,.0f} | {bare:,.0f} | {bare / env_rate:.2f}x | "
            f"{bare_cm:,.0f} | {bare_cm / env_rate:.2f}x | {env_rate / single:.1f}x |"
        )


if __name__ == "__main__":
    main()
