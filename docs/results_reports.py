"""Run the comparisons ``docs/results.md`` is generated from and write them as small JSON files
in ``docs/reports/results/`` (per-episode costs and seat RMS, the run's facts); ``python
docs/gen_results.py`` reads only those files and computes nothing else.

    python docs/results_reports.py baselines [--only default-shift]
    python docs/results_reports.py ppo --cell default-shift RUN_DIR [RUN_DIR ...]

``baselines``: for every cost scenario (``configs/scenarios/``) and framing, fixed-sm-40,
tuned-fixed, the DP policy and the certainty-equivalent policy (per shift also with its
estimate carried), on the development episodes (seeds 1000-1029) and on the untouched test
episodes (seeds 900000-900099): ``baselines/<scenario>-<framing>.json``.

``ppo``: for each train.py run of a cell (one training seed each), its own comparison on the
development episodes (``comparison/report.json``, what the run chose nothing on) and its trained
policy and its clone on the test episodes beside fixed-sm-40, all run here:
``ppo/<cell>/s<seed>.json``. A run is recorded with its config, its commit if the folder says,
and its step count.
"""

from __future__ import annotations

import argparse
import json
import subprocess
import sys
import time
from pathlib import Path
from typing import Any

REPO = Path(__file__).resolve().parents[1]
REPORTS = REPO / "docs" / "reports" / "results"
SCENARIOS = ("default", "production-first", "health-first")
FRAMINGS = {
    "shift": "hislo.envs:hislo/StrutMaintenance-v0",
    "interval": "hislo.envs:hislo/StrutMaintenanceInterval-v0",
}
BASELINES = {
    "shift": ("fixed-sm-40", "tuned-fixed", "dp-policy", "certainty-equivalent",
              "certainty-equivalent-carried"),
    "interval": ("fixed-sm-40", "tuned-fixed", "dp-policy", "certainty-equivalent"),
}  # fmt: skip
KEPT = ("total_cost", "mean_rms", "failed", "n_sm", "n_cm", "n_rebuild")
"""Per episode, what a report keeps of each policy's episodes."""


def _episodes(report: dict[str, Any]) -> dict[str, dict[str, list[Any]]]:
    """Each policy's per-episode columns (:data:`KEPT`) of an evaluation report."""
    return {
        name: {k: [e[k] for e in eps] for k in KEPT} for name, eps in report["per_episode"].items()
    }


def _evaluate(names: list[str], env_id: str, kwargs: dict[str, Any], test: bool) -> dict:
    from hislo.agents.evaluate import evaluate
    from hislo.agents.paired import (
        DEVELOPMENT_EPISODES,
        DEVELOPMENT_SEED,
        TEST_EPISODES,
        TEST_SEED,
    )
    from hislo.agents.policies import load_policy

    seed, n = (TEST_SEED, TEST_EPISODES) if test else (DEVELOPMENT_SEED, DEVELOPMENT_EPISODES)
    policies = dict(load_policy(name, kwargs, env_id) for name in names)
    report, _ = evaluate(policies, n, seed, kwargs, env_id)
    return {"seed": seed, "episodes": n, "per_episode": _episodes(report)}


def _write(path: Path, report: dict[str, Any]) -> None:
    from hislo.sims.io import write_text

    write_text(path, json.dumps(report, separators=(",", ":")) + "\n")
    print(f"wrote {path.relative_to(REPO)}", flush=True)


def _commit() -> str:
    out = subprocess.run(
        ["git", "-C", str(REPO), "rev-parse", "--short", "HEAD"], capture_output=True, text=True
    )
    return out.stdout.strip() or "unknown"


def baselines(only: str | None) -> None:
    from hislo.sims.io import read_yaml_mapping

    for scenario in SCENARIOS:
        kwargs = read_yaml_mapping(REPO / "configs" / "scenarios" / f"{scenario}.yaml")
        for framing, env_id in FRAMINGS.items():
            cell = f"{scenario}-{framing}"
            if only is not None and cell != only:
                continue
            t0 = time.perf_counter()
            names = list(BASELINES[framing])
            report = {
                "cell": cell,
                "env_id": env_id,
                "env_kwargs": kwargs,
                "commit": _commit(),
                "development": _evaluate(names, env_id, kwargs, test=False),
                "test": _evaluate(names, env_id, kwargs, test=True),
            }
            report["seconds"] = round(time.perf_counter() - t0, 1)
            _write(REPORTS / "baselines" / f"{cell}.json", report)


def ppo(cell: str, runs: list[Path]) -> None:
    import yaml

    from hislo.agents.paired import REFERENCE
    from hislo.agents.sb3_policy import load_sb3_policy

    for run in runs:
        config = yaml.safe_load((run / "config.yaml").read_text(encoding="utf-8"))
        comparison = json.loads((run / "comparison" / "report.json").read_text(encoding="utf-8"))
        env_id, kwargs = config["env_id"], config.get("env_kwargs") or {}
        t0 = time.perf_counter()
        ppo_name, trained = load_sb3_policy(run)
        policies: dict[str, Any] = {REFERENCE: None, ppo_name: trained}
        if (run / "bc_model.zip").exists():
            policies["behaviour clone (before PPO)"] = load_sb3_policy(run / "bc_model.zip")[1]
        from hislo.agents.evaluate import evaluate
        from hislo.agents.paired import TEST_EPISODES, TEST_SEED
        from hislo.agents.policies import load_policy

        policies[REFERENCE] = load_policy(REFERENCE, kwargs, env_id)[1]
        test, _ = evaluate(policies, TEST_EPISODES, TEST_SEED, kwargs, env_id)
        steps = sorted(int(p.stem.split("_")[1]) for p in (run / "checkpoints").glob("ppo_*.zip"))
        report = {
            "cell": cell,
            "run": run.name,
            "training_seed": config["seed"],
            "config": config,
            "command": (run / "command.txt").read_text(encoding="utf-8").strip()
            if (run / "command.txt").exists()
            else None,
            "timesteps": comparison.get("timesteps", steps[-1] if steps else None),
            "ppo": ppo_name,
            "tuned_fixed": comparison.get("tuned_fixed"),
            "development": {
                "seed": comparison["seed"],
                "episodes": comparison["episodes"],
                "per_episode": _episodes(comparison),
            },
            "test": {"seed": TEST_SEED, "episodes": TEST_EPISODES, "per_episode": _episodes(test)},
            "seconds": round(time.perf_counter() - t0, 1),
        }
        _write(REPORTS / "ppo" / cell / f"s{config['seed']}.json", report)


def main() -> int:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    sub = p.add_subparsers(dest="what", required=True)
    b = sub.add_parser("baselines")
    b.add_argument("--only", metavar="CELL", help="one cell, e.g. default-shift")
    r = sub.add_parser("ppo")
    r.add_argument("--cell", required=True, help="the cell the runs belong to, e.g. default-shift")
    r.add_argument("runs", nargs="+", type=Path, metavar="RUN_DIR")
    args = p.parse_args()
    sys.path.insert(0, str(REPO))
    if args.what == "baselines":
        baselines(args.only)
    else:
        ppo(args.cell, args.runs)
    return 0


if __name__ == "__main__":
    sys.exit(main())
