"""Fleet speed, side by side in one process on one core: the batched truck core with a rotating
share of its trucks serviced every step, and the fleet env's core over the same trucks.

(a) The per-shift core at ``N`` trucks (``StrutMaintenanceVectorEnv``): the rule of
``bench_env.py`` (SM for every truck on every fifth step, CM at a pending shock) and a rotating
fifth (every step a fifth of the trucks gets an SM, CM at a pending shock): the maintenance path
every step. (b) ``FleetCore`` at 256 trucks x 1 fleet and 16 trucks x 64 fleets, one bay per 16
trucks, with the rotating rule, against (a)'s rotating rate at 256 trucks. Medians of
``--rounds`` rounds, the cases in turn within each.

    python benchmarks/bench_fleet.py [--truck-steps 100000] [--rounds 3]
"""

from __future__ import annotations

import argparse
import os
import time
from collections.abc import Callable

os.environ.setdefault("OMP_NUM_THREADS", "1")

import numpy as np

from hislo.envs.config import FleetConfig
from hislo.envs.fleet_core import FleetCore
from hislo.envs.observation import Obs
from hislo.envs.vector import StrutMaintenanceVectorEnv


def every_fifth(obs: np.ndarray, step: int) -> np.ndarray:
    """SM for every truck on every fifth step, CM where a shock is pending."""
    return np.where(obs[:, Obs.PENDING_SHOCKS] > 0, 2, 1 if step % 5 == 0 else 0)


def rotating(obs: np.ndarray, step: int) -> np.ndarray:
    """Every step an SM for a fifth of the trucks (in turn), CM where a shock is pending."""
    turn = (np.arange(len(obs)) % 5) == (step % 5)
    return np.where(obs[:, Obs.PENDING_SHOCKS] > 0, 2, np.where(turn, 1, 0))


def core_rate(n: int, truck_steps: int, rule: Callable[[np.ndarray, int], np.ndarray]) -> float:
    env = StrutMaintenanceVectorEnv(n)
    obs, _ = env.reset(seed=0)
    for i in range(5):
        obs, *_ = env.step(rule(obs, i))
    steps = max(10, truck_steps // n)
    t0 = time.perf_counter()
    for i in range(steps):
        obs, *_ = env.step(rule(obs, i))
    return steps * n / (time.perf_counter() - t0)


def fleet_rate(n_trucks: int, n_fleets: int, truck_steps: int) -> float:
    bays = max(1, n_trucks // 16)
    cfg = FleetConfig.from_kwargs(
        {"n_trucks": n_trucks, "n_bays": bays, "trucks_required": 0}, "fleet"
    )
    core = FleetCore(n_fleets, cfg)
    core.reset(np.arange(n_fleets), seed=0)
    n = n_fleets * n_trucks
    steps = max(10, truck_steps // n)
    size = core.trucks.n_obs
    obs = np.zeros((n, size), dtype=np.float32)  # no pending shock seen at the start
    t0 = time.perf_counter()
    for i in range(steps + 5):
        if i == 5:
            t0 = time.perf_counter()
        choice = rotating(obs, i)
        actions = np.stack([choice, np.zeros_like(choice)], axis=1).reshape(n_fleets, -1)
        fleet_obs, *_ = core.step(actions)
        block = fleet_obs[:, : n_trucks * core.truck_obs].reshape(n, core.truck_obs)
        obs = block[:, :size]
        if core.t_h.min() >= cfg.horizon_h - cfg.decision_hours:
            core.reset(np.arange(n_fleets), seed=i)
    return steps * n / (time.perf_counter() - t0)


def main() -> None:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--truck-steps", type=int, default=100_000)
    p.add_argument("--rounds", type=int, default=3)
    args = p.parse_args()
    cases: dict[str, Callable[[], float]] = {
        "core N=256, every fifth": lambda: core_rate(256, args.truck_steps, every_fifth),
        "core N=256, rotating fifth": lambda: core_rate(256, args.truck_steps, rotating),
        "fleet 256 trucks x 1": lambda: fleet_rate(256, 1, args.truck_steps),
        "fleet 16 trucks x 64": lambda: fleet_rate(16, 64, args.truck_steps),
    }
    rates: dict[str, list[float]] = {k: [] for k in cases}
    for _ in range(args.rounds):
        for name, run in cases.items():
            rates[name].append(run())
    med = {k: float(np.median(v)) for k, v in rates.items()}
    print(f"{'case':32s} truck-steps/s (median of {args.rounds})")
    for k, v in med.items():
        print(f"{k:32s} {v:>12,.0f}")
    base = med["core N=256, rotating fifth"]
    print(f"\nrotating / every fifth: {base / med['core N=256, every fifth']:.2f}")
    for k in ("fleet 256 trucks x 1", "fleet 16 trucks x 64"):
        print(f"core (rotating) / {k}: {base / med[k]:.2f}x (goal <= 1.5x)")


if __name__ == "__main__":
    main()
