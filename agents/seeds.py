"""Statistics over training seeds, as rliable reports them: the interquartile mean (IQM) of
each seed's cost ratio to fixed-sm-40 and the interval of rliable's stratified bootstrap over
seeds, from five seeds on (below, the mean and a t-interval: :func:`over_seeds`).

Each train.py run directory holds ``comparison/report.json``: its PPO against the baselines on
the same paired episodes. One number per seed is taken from it (the ratio of mean costs, PPO
over fixed-sm-40, on those episodes); the IQM over seeds is the mean of the middle half
(``scipy.stats.trim_mean(x, 0.25)``, rliable's definition), robust to one seed that failed, and
its 95 % interval is a percentile bootstrap over seeds. With few seeds the interval is wide:
it is reported, not hidden; below four seeds ``trim_mean`` trims nothing and the IQM is the
plain mean.
"""

from __future__ import annotations

import json
from pathlib import Path
from typing import Any

import numpy as np
from scipy import stats

from hislo.sims.errors import HisloInputError


def iqm(values: np.ndarray) -> float:
    """Interquartile mean (rliable's aggregate_iqm)."""
    return float(stats.trim_mean(np.asarray(values, dtype=float), proportiontocut=0.25))


REFERENCE = "fixed-sm-40"


def _training_seed(run: Path) -> int | None:
    import yaml

    try:
        cfg = yaml.safe_load((run / "config.yaml").read_text(encoding="utf-8")) or {}
    except OSError:
        return None
    seed = cfg.get("seed")
    return int(seed) if seed is not None else None


def seed_ratios(run_dirs: list[Path]) -> dict[str, dict[str, Any]]:
    """Per run: PPO's and each baseline's ratio of mean cost to fixed-sm-40, with PPO's paired
    difference to it (mean and 95 % CI), from ``comparison/report.json``, and the run's
    training seed (from its ``config.yaml``)."""
    rows: dict[str, dict[str, Any]] = {}
    for run in map(Path, run_dirs):
        if str(run) in rows:
            raise HisloInputError(f"{run}: given twice; one run is one training seed")
        path = run / "comparison" / "report.json"
        try:
            report = json.loads(path.read_text(encoding="utf-8"))
            mean = {name: s["total_cost"]["mean"] for name, s in report["policies"].items()}
            ppo = [n for n in mean if n.startswith("ppo:")]
            if len(ppo) != 1 or REFERENCE not in mean:
                raise HisloInputError(f"{path}: expected one ppo:* policy and {REFERENCE}")
            paired = report["paired_vs_fixed_sm_40"][ppo[0]]["total_cost"]
            lo, hi = paired["ci95"]
            difference = paired["mean_difference"]
        except (OSError, json.JSONDecodeError, KeyError, TypeError, ValueError) as e:
            if isinstance(e, HisloInputError):
                raise
            raise HisloInputError(f"{path}: not a readable train.py comparison ({e!r})") from e
        rows[str(run)] = {
            "ratio": {n: m / mean[REFERENCE] for n, m in mean.items()},
            "ppo": ppo[0],
            "paired_difference": difference,
            "paired_ci95": [lo, hi],
            "ci_excludes_zero": hi < 0 or lo > 0,
            "training_seed": _training_seed(run),
        }
    return rows


MIN_SEEDS_FOR_IQM = 5
"""Below five seeds the IQM trims nothing worth the name (four: the mean of the middle two) and
a bootstrap over seeds is [min, max]: the plain mean with a t-interval is reported instead."""


def over_seeds(values: np.ndarray, reps: int = 10_000, seed: int = 0) -> dict[str, Any]:
    """One number per training seed, aggregated: from :data:`MIN_SEEDS_FOR_IQM` seeds on, the
    IQM with the 95 % interval of rliable's stratified bootstrap (one task: a percentile
    bootstrap over seeds); below, the mean with a Student-t 95 % interval over seeds.

    :return: ``statistic`` ("IQM" or "mean"), ``value``, ``ci95``, ``seeds``, ``values``.
    """
    x = np.asarray(values, dtype=np.float64)
    if len(x) < 2:
        raise HisloInputError("an interval over seeds needs at least two runs")
    if len(x) < MIN_SEEDS_FOR_IQM:
        from hislo.agents.paired import ci95

        return {
            "statistic": "mean",
            "value": float(x.mean()),
            "ci95": ci95(x),
            "seeds": len(x),
            "values": x.tolist(),
        }
    # rliable's interval for one task: its stratified bootstrap resamples runs within each
    # task, here the seeds, so it is the percentile bootstrap of the IQM over seeds. Computed
    # here: rliable 1.2 pins arch<8, whose 7.x does not import under pandas 3.
    rng = np.random.default_rng(seed)
    boot = np.array([iqm(rng.choice(x, len(x))) for _ in range(reps)])
    return {
        "statistic": "IQM",
        "value": iqm(x),
        "ci95": [float(np.percentile(boot, 2.5)), float(np.percentile(boot, 97.5))],
        "seeds": len(x),
        "values": x.tolist(),
    }


def seed_summary(run_dirs: list[Path], reps: int = 10_000, seed: int = 0) -> dict[str, Any]:
    """PPO's cost ratio to fixed-sm-40 over seeds (:func:`over_seeds`: the IQM from five seeds,
    else the mean), and how many seeds beat it with a paired interval that excludes zero."""
    rows = seed_ratios(run_dirs)
    ratios = np.array([r["ratio"][r["ppo"]] for r in rows.values()])
    summary = over_seeds(ratios, reps, seed)
    better = sum(r["ci_excludes_zero"] and r["paired_difference"] < 0 for r in rows.values())
    return {
        "seeds": len(ratios),
        "ratios": ratios.tolist(),
        "statistic": summary["statistic"],
        "iqm": summary["value"],
        "iqm_ci95": summary["ci95"],
        "mean": float(ratios.mean()),
        "seeds_cheaper_with_ci": int(better),
        "runs": rows,
    }


__all__ = ["MIN_SEEDS_FOR_IQM", "iqm", "over_seeds", "seed_ratios", "seed_summary"]
