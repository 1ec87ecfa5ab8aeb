"""Environment speed: env steps per second (surrogate physics) against the bare ageing process.

Both run on one core in this process, side by side: the env stepping ``StrutMaintenance-v0``
(decision epochs of 8 h, SM every fifth step), and the ageing process alone advancing the same
hours with the same maintenance. Prints both rates and their ratio.

    python benchmarks/bench_env.py [--steps 20000] [--strut-model hydropneumatic]
"""

from __future__ import annotations

import argparse
import time

import gymnasium as gym
import numpy as np

import hislo.envs  # noqa: F401  (registers the ids)
from hislo.sims.ageing.config import AgeingConfig
from hislo.sims.ageing.process import AgeingProcess, Maintenance


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--steps", type=int, default=20_000)
    parser.add_argument(
        "--strut-model", default="hydropneumatic", choices=("linear", "hydropneumatic")
    )
    args = parser.parse_args()
    env = gym.make("hislo.envs:hislo/StrutMaintenance-v0", strut_model=args.strut_model).unwrapped
    env.reset(seed=0)
    t0 = time.perf_counter()
    for i in range(args.steps):
        _, _, term, trunc, _ = env.step(1 if i % 5 == 0 else 0)
        if term or trunc:
            env.reset()
    env_s = time.perf_counter() - t0

    process = AgeingProcess(AgeingConfig(), np.random.default_rng(0))
    state = process.new_state(1)
    t0 = time.perf_counter()
    for i in range(args.steps):
        if i % 5 == 0:
            process.apply(state, np.array([Maintenance.SM]))
        process.advance(state, 8, path=True)
    bare_s = time.perf_counter() - t0
    print(
        f"env ({args.strut_model}, surrogate): {args.steps / env_s:,.0f} steps/s; bare ageing "
        f"process, same hours: {args.steps / bare_s:,.0f} steps/s; the env costs "
        f"{env_s / bare_s:.2f}x the bare process"
    )


if __name__ == "__main__":
    main()
