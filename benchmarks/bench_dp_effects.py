"""What each effect a fitted log may add costs the per-shift DP, side by side in one process.

Solves ``hislo/StrutMaintenance-v0`` (default env, default grid) on the default ageing process,
then on it with one effect at a time (the sizes a strut log gives: ``docs/plan.md``):

- ``drift``: ``sm_quality_drift_per_sm`` -1e-3 (solved three times, at its policy's SM counts);
- ``power_law``: ``shock_rate_age_exponent`` 1.5 over ``shock_rate_reference_h`` 10,000 h;
- ``season``: a yearly season of 1.4 sd driving the ageing rate by 0.3 per sd.

Each row: wall time and peak memory of the solve, work operators built (and their costly
parts, the bases: steps alike but for a power law's shock probability share one), their ratios
to the plain solve of the same run, the DP's lives (a power law: approximation 9) and the DP
value. The process's peak memory only grows, so the
peak column is the largest so far (the plain solve runs first). The report is JSON
(``--out``), read by ``docs/gen_plan.py``.

    python benchmarks/bench_dp_effects.py --out docs/reports/plan/dp-effects.json
    python benchmarks/bench_dp_effects.py --horizon-h 400 --strut-model linear   # a smoke run
"""

from __future__ import annotations

import argparse
import os
import platform
import time
from typing import Any

os.environ.setdefault("OMP_NUM_THREADS", "1")

import gymnasium as gym

from hislo.agents.dp import DPGrid, ShiftSolution
from hislo.agents.dp.problem import StrutProblem
from hislo.agents.dp.shift import solve_shift
from hislo.sims.ageing.config import TRUCK_YEAR_H, AgeingConfig
from hislo.sims.io import write_json

CASES: dict[str, dict[str, Any]] = {
    "plain": {},
    "drift": {"sm_quality_drift_per_sm": -1e-3},
    "power_law": {"shock_rate_age_exponent": 1.5, "shock_rate_reference_h": 10_000.0},
    "season": {
        "covariate": {
            "mean": 0.0,
            "amplitude": 1.4,
            "period_h": TRUCK_YEAR_H,
            "ageing_rate_per_sd": 0.3,
        }
    },
}


def solve_case(effects: dict[str, Any], env_kwargs: dict[str, Any]) -> tuple[ShiftSolution, float]:
    ageing = AgeingConfig().model_dump() | effects
    env = gym.make("hislo.envs:hislo/StrutMaintenance-v0", ageing=ageing, **env_kwargs)
    problem = StrutProblem.from_env(env)
    t0 = time.perf_counter()
    solution = solve_shift(problem, env.unwrapped.config.decision_hours, DPGrid())
    return solution, time.perf_counter() - t0


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    parser.add_argument("--out", help="write the report as JSON here")
    parser.add_argument("--horizon-h", type=int, help="a shorter episode (a smoke run)")
    parser.add_argument("--strut-model", default="hydropneumatic", help="the env's strut model")
    args = parser.parse_args()
    env_kwargs: dict[str, Any] = {"strut_model": args.strut_model}
    if args.horizon_h is not None:
        env_kwargs["horizon_h"] = args.horizon_h
    rows: dict[str, dict[str, Any]] = {}
    for name, effects in CASES.items():
        solution, wall = solve_case(effects, env_kwargs)
        rows[name] = {
            "effects": effects,
            "wall_s": wall,
            "peak_memory_mb": solution.memory_mb,
            "work_operators_built": solution.work_operators_built,
            "work_bases_built": solution.work_bases_built,
            "lives": 1 if solution.lives is None else len(solution.lives.starts),
            "value_start": solution.value_start,
            "sm_count_change": solution.sm_count_change,
        }
        plain = rows["plain"]
        rows[name]["wall_ratio"] = wall / plain["wall_s"]
        rows[name]["operators_ratio"] = (
            solution.work_operators_built / plain["work_operators_built"]
        )
        print(
            f"{name:>10}: {wall:6.1f} s ({rows[name]['wall_ratio']:.2f}x), "
            f"{solution.work_operators_built:4d} operators "
            f"({rows[name]['operators_ratio']:.2f}x; {solution.work_bases_built} bases), "
            f"{rows[name]['lives']} lives, peak {solution.memory_mb:,.0f} MB, "
            f"value {solution.value_start:,.0f}",
            flush=True,
        )
    if args.out:
        write_json(
            args.out,
            {
                "what": "per-shift DP solve of the default env, one effect at a time",
                "machine": f"{platform.machine()}, {os.cpu_count()} cores",
                "grid": DPGrid().__dict__,
                "env_kwargs": env_kwargs,
                "cases": rows,
            },
        )


if __name__ == "__main__":
    main()
