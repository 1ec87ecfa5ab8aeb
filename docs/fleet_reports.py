"""Run the fleet's comparisons and write the reports ``docs/fleet.md`` is generated from.

For each scenario (``configs/scenarios/fleet-*.yaml``) and each shape (16 and 64 trucks, scarce
and ample bays, :data:`SHAPES`): every fleet baseline of the policy registry on the same paired
episodes (seeds from ``--seed``), and the relaxation estimate on those episodes. Each report is a
small JSON file in ``docs/reports/fleet/`` (summaries and per-episode costs); ``python
docs/gen_fleet.py`` reads them and computes nothing.

    python docs/fleet_reports.py [--episodes 20] [--seed 1000] [--only default-16x1]

The index policies' prices come from the relaxation on their own episodes (seeds 300000 on),
none of these; a comparison takes about 10 minutes a 16-truck shape on 2 cores, more at 64.
"""

from __future__ import annotations

import argparse
import sys
import time
from pathlib import Path
from typing import Any

import numpy as np

REPO = Path(__file__).resolve().parents[1]
REPORTS = REPO / "docs" / "reports" / "fleet"
SCENARIOS = ("default", "production-first")
SHAPES: dict[str, dict[str, int]] = {
    "16x1": {"n_trucks": 16, "n_bays": 1},
    "16x2": {"n_trucks": 16, "n_bays": 2},
    "64x5": {"n_trucks": 64, "n_bays": 5},
    "64x7": {"n_trucks": 64, "n_bays": 7},
}
"""Scarce and ample bays at 16 and 64 trucks (a 16-hour workshop day): fixed-sm-40 keeps them
about 89 % and 54 % busy at 16 trucks, 85 % and 63 % at 64 (measured, docs/fleet.md)."""
POLICIES = (
    "fixed-sm-40",
    "staggered-fixed",
    "certainty-equivalent",
    "certainty-equivalent-urgency",
    "lagrangian-index",
    "lagrangian-index-true-state",
)


def env_kwargs(scenario: str, shape: str) -> dict[str, Any]:
    """A cell's fleet kwargs: the scenario's file with the shape's trucks and bays."""
    from hislo.sims.io import read_yaml_mapping

    base = read_yaml_mapping(REPO / "configs" / "scenarios" / f"fleet-{scenario}.yaml")
    return {**base, **SHAPES[shape]}


def cell_report(scenario: str, shape: str, episodes: int, seed: int) -> dict[str, Any]:
    """One cell's comparison and relaxation estimate."""
    from hislo.agents.dp.fleet_relaxation import gaps_to_estimate, relaxation_on
    from hislo.agents.evaluate import ci95, evaluate
    from hislo.agents.policies import load_policy

    kwargs = env_kwargs(scenario, shape)
    env_id = "hislo/FleetMaintenance-v0"
    t0 = time.perf_counter()
    seeds = [seed + i for i in range(episodes)]
    rel = relaxation_on(kwargs, seeds)
    policies = dict(load_policy(name, kwargs, env_id) for name in POLICIES)
    report, _ = evaluate(policies, episodes, seed, kwargs, f"hislo.envs:{env_id}")
    estimate = np.array(rel.per_episode)
    gaps = gaps_to_estimate(report["per_episode"], rel.per_episode)
    from hislo.envs.config import FleetConfig
    from hislo.envs.fleet_core import FleetCore

    required = FleetCore(1, FleetConfig.from_kwargs(kwargs, "fleet")).trucks_required
    return {
        "scenario": scenario,
        "shape": shape,
        "env_kwargs": kwargs,
        "episodes": episodes,
        "seed": seed,
        "trucks_required": required,
        "policies": report["policies"],
        "paired_vs_fixed_sm_40": {
            name: {"total_cost": d["total_cost"]}
            for name, d in report["paired_vs_fixed_sm_40"].items()
        },
        "per_episode_total_cost": {
            name: [e["total_cost"] for e in eps] for name, eps in report["per_episode"].items()
        },
        "relaxation_estimate": {
            "per_episode": rel.per_episode,
            "mean": float(estimate.mean()),
            "ci95": ci95(estimate),
            "prices": {"bay_per_h": rel.prices.bay_per_h, "lost_per_h": rel.prices.lost_per_h},
            "iterates": rel.iterates,
            "n_classes": rel.n_classes,
        },
        "gap_to_relaxation_estimate": gaps,
        "seconds": round(time.perf_counter() - t0, 1),
    }


def main(argv: list[str] | None = None) -> int:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--episodes", type=int, default=20)
    p.add_argument("--seed", type=int, default=1000)
    p.add_argument("--only", nargs="*", metavar="SCENARIO-SHAPE", help="e.g. default-16x1")
    args = p.parse_args(argv)
    from hislo.sims.io import write_json

    for scenario in SCENARIOS:
        for shape in SHAPES:
            cell = f"{scenario}-{shape}"
            if args.only and cell not in args.only:
                continue
            report = cell_report(scenario, shape, args.episodes, args.seed)
            write_json(REPORTS / f"{cell}.json", report)
            print(f"{cell}: {report['seconds']} s", flush=True)
    return 0


if __name__ == "__main__":
    sys.exit(main())
