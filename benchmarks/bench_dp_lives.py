"""A shock rate rising with the hours since the rebuild: the per-shift DP with and without its
lives (approximation 9 of ``agents/dp/problem.py``), side by side on one truth's paired episodes.

The truth is ``bench_model_error.py``'s ``shock_rate_age`` (the independent generator's
declared model with ``shock_rate_age_exponent`` 2 over the log's hours). Three DPs are solved
on the env of that truth and their policies run on the same episodes (seeds 1000, ...):

- ``lives``: the DP as it is (a life per ``rebuild_block_h``: a rebuild restarts the clock);
- ``one_life``: the same DP in one life (``rebuild_block_h`` beyond the horizon: after a
  rebuild the DP's power law runs on from the truck's age, as before lives were built);
- ``constant_rate``: the DP that assumes the declared constant rate;
- with ``--refine H ...``: the lives at other ``rebuild_block_h`` (the default is 800 h).

Each row: solve time and its ratio to ``one_life``'s, lives, peak memory, the DP's value,
the mean simulated cost with its 95 % interval, value over cost; then each DP minus
``lives``, paired episode by episode, with its interval (Student's t). The report is JSON
(``--out``), read by ``docs/gen_plan.py``.

    python benchmarks/bench_dp_lives.py --refine 400 1600 --out docs/reports/plan/dp-lives.json
    python benchmarks/bench_dp_lives.py --horizon-h 400 --episodes 2 --strut-model linear
"""

from __future__ import annotations

import argparse
import os
import platform
import sys
import time
from dataclasses import replace
from pathlib import Path
from typing import Any

os.environ.setdefault("OMP_NUM_THREADS", "1")

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parent))
sys.path.insert(0, str(Path(__file__).resolve().parents[1]))

from bench_model_error import TRUTHS, truth_ageing

from hislo.agents.dp import DPGrid, DPPolicy, ShiftSolution, solve
from hislo.agents.evaluate import ENV_ID, make_env, run_episode
from hislo.agents.paired import ci95
from hislo.sims.io import write_json
from tests.independent_strut_log import Truth

ONE_LIFE_H = 10**9
"""``rebuild_block_h`` beyond any horizon: one life."""


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    parser.add_argument("--out", help="write the report as JSON here")
    parser.add_argument("--episodes", type=int, default=30, help="paired episodes")
    parser.add_argument("--horizon-h", type=int, default=9_900, help="episode working hours")
    parser.add_argument("--strut-model", default="hydropneumatic")
    parser.add_argument(
        "--refine",
        type=int,
        nargs="*",
        default=[],
        metavar="H",
        help="also the lives at these rebuild_block_h (the grid's refinement)",
    )
    args = parser.parse_args()
    truth = replace(Truth(), **TRUTHS["shock_rate_age"])
    base = {"horizon_h": args.horizon_h, "strut_model": args.strut_model}
    truth_kwargs = {**base, "ageing": truth_ageing(truth).model_dump(mode="json")}
    declared_kwargs = {**base, "ageing": truth_ageing(truth, False).model_dump(mode="json")}
    env = make_env(truth_kwargs, ENV_ID)
    seeds = list(range(1000, 1000 + args.episodes))
    planners = {
        "lives": (truth_kwargs, DPGrid()),
        "one_life": (truth_kwargs, DPGrid(rebuild_block_h=ONE_LIFE_H)),
        "constant_rate": (declared_kwargs, DPGrid()),
        **{f"lives {h} h": (truth_kwargs, DPGrid(rebuild_block_h=h)) for h in args.refine},
    }
    rows: dict[str, dict[str, Any]] = {}
    costs: dict[str, np.ndarray] = {}
    for name, (kwargs, grid) in planners.items():
        t0 = time.perf_counter()
        solution = solve(make_env(kwargs, ENV_ID), grid)
        wall = time.perf_counter() - t0
        assert isinstance(solution, ShiftSolution)
        policy = DPPolicy(solution, env)
        runs = [run_episode(env, policy, s) for s in seeds]
        costs[name] = np.array([r.total_cost for r in runs])
        mean = float(costs[name].mean())
        low, high = ci95(costs[name])
        rows[name] = {
            "solve_s": wall,
            "lives": 1 if solution.lives is None else len(solution.lives.starts),
            "peak_memory_mb": solution.memory_mb,
            "value_start": solution.value_start,
            "cost_mean": mean,
            "cost_ci95": [low, high],
            "value_over_cost": solution.value_start / mean,
            "rebuilds_per_episode": float(np.mean([r.n_rebuild for r in runs])),
        }
        print(
            f"{name:>13}: solve {wall:6.1f} s, {rows[name]['lives']:2d} lives, "
            f"value {solution.value_start:,.0f} $, cost {mean:,.0f} $ "
            f"[{low:,.0f}, {high:,.0f}], value/cost {rows[name]['value_over_cost']:.3f}, "
            f"{rows[name]['rebuilds_per_episode']:.2f} rebuilds an episode",
            flush=True,
        )
    for name, row in rows.items():
        row["solve_ratio"] = row["solve_s"] / rows["one_life"]["solve_s"]
        if name == "lives":
            continue
        diff = costs[name] - costs["lives"]
        mean = float(diff.mean())
        low, high = ci95(diff)
        row["minus_lives"] = {"mean": mean, "ci95": [low, high]}
        print(
            f"{name:>13} - lives: {mean:+,.0f} $ [{low:+,.0f}, {high:+,.0f}] paired; solve "
            f"{row['solve_ratio']:.2f}x one_life's",
            flush=True,
        )
    if args.out:
        write_json(
            args.out,
            {
                "what": "per-shift DP in lives, in one life, and at the constant rate, on the "
                "shock_rate_age truth of bench_model_error.py",
                "machine": f"{platform.machine()}, {os.cpu_count()} cores",
                "truth": TRUTHS["shock_rate_age"] | {"shock_rate_reference_h": truth.hours},
                "env_kwargs": base,
                "seeds": seeds,
                "grid": DPGrid().__dict__,
                "planners": rows,
            },
        )


if __name__ == "__main__":
    main()
