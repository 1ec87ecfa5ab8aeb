"""Ageing-process throughput: vectorised fleet vs the same arithmetic one truck at a time.

Prints trucks*hours per second for both, measured in one run, and their ratio (the machine is
noisy; only the ratio is comparable between machines).

    python benchmarks/bench_ageing.py [--trucks 1000] [--hours 34650] [--loop-trucks 10]
"""

from __future__ import annotations

import argparse
import time

import numpy as np

from hislo.sims.ageing.config import AgeingConfig
from hislo.sims.ageing.process import BASELINE_POLICY, STRUT_LIFE_H, AgeingProcess, simulate_fleet


def per_truck_loop(n_trucks: int, hours: int, seed: int) -> float:
    """The same process, one truck at a time (state arrays of one row): the plain numpy loop."""
    config = AgeingConfig()
    rng = np.random.default_rng(seed)
    pi_sum = 0.0
    for _ in range(n_trucks):
        process = AgeingProcess(config, rng)
        state = process.new_state(1)
        for _h in range(hours):
            process.advance_hour(state)
            process.apply(state, BASELINE_POLICY(state))
        pi_sum += float(state.pi.mean())
    return pi_sum / n_trucks


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--trucks", type=int, default=1000)
    parser.add_argument("--hours", type=int, default=STRUT_LIFE_H)
    parser.add_argument("--loop-trucks", type=int, default=10)
    args = parser.parse_args()

    t0 = time.perf_counter()
    history = simulate_fleet(args.trucks, args.hours, rng=0, record_every_h=args.hours)
    vec_s = time.perf_counter() - t0
    vec_rate = args.trucks * args.hours / vec_s

    t0 = time.perf_counter()
    loop_pi = per_truck_loop(args.loop_trucks, args.hours, seed=0)
    loop_s = time.perf_counter() - t0
    loop_rate = args.loop_trucks * args.hours / loop_s

    print(
        f"vectorised: {args.trucks} trucks x {args.hours} h in {vec_s:.2f} s = "
        f"{vec_rate:,.0f} truck-hours/s (mean PI at end {history.mean_pi()[-1]:.4f})"
    )
    print(
        f"per-truck loop: {args.loop_trucks} trucks x {args.hours} h in {loop_s:.2f} s = "
        f"{loop_rate:,.0f} truck-hours/s (mean PI at end {loop_pi:.4f})"
    )
    print(f"ratio vectorised / per-truck loop: {vec_rate / loop_rate:.1f}x")


if __name__ == "__main__":
    main()
