"""Paired statistics of episodes and the evaluation report's schema: numpy and scipy only (no
gymnasium), so a report can be read and drawn where the environments are not installed."""

from __future__ import annotations

from typing import Any

import numpy as np
from scipy import stats

METRICS = (  # the fields of evaluate.Episode a summary reports
    "total_cost",
    "money_cost",
    "mean_rms",
    "mean_aw",
    "mean_a8",
    "mean_vdv",
    "days_vdv_above_action",
    "n_sm",
    "n_cm",
    "n_rebuild",
    "downtime_h",
    "failed",
    *(f"cost_{part}" for part in ("sm", "cm", "rebuild", "downtime", "failure", "exposure")),
)
REFERENCE = "fixed-sm-40"
DEVELOPMENT_SEED, DEVELOPMENT_EPISODES = 1000, 30
"""The development episodes (seeds 1000-1029): every comparison the docs report, and every
choice made so far (configs, network width, learning rate, the CE's fixes) was made on them."""
TUNING_SEED, TUNING_EPISODES = 100_000, 32
"""The episodes tuned-fixed chooses its schedule on (seeds 100000-100031)."""
TEST_SEED, TEST_EPISODES = 900_000, 100
"""The untouched test episodes (seeds 900000-900099): evaluation only. No config, no
hyperparameter, no fix is chosen on them; they are reported beside the development episodes
(``hislo evaluate --episode-set test``). Every config's own seed sets stay clear of them
(:meth:`hislo.agents.ppo_config.PPOConfig.seed_sets`, tested)."""
COST_PARTS: dict[str, str] = {
    "cost_sm": "SM",
    "cost_cm": "CM",
    "cost_rebuild": "rebuild",
    "cost_downtime": "downtime",
    "cost_failure": "failure",
    "cost_exposure": "exposure (WBV price)",
}
"""The parts of a truck's ``total_cost`` ($, summing to it) and how a report names them."""
SCHEMA = "hislo-evaluation"
SCHEMA_VERSION = 2
"""Version of ``report.json`` (:func:`hislo.agents.evaluate.evaluate`): 2 added the cost parts,
the saved traces of each policy's first episode and this field; :mod:`hislo.agents.report`
refuses an older one."""
FLEET_COST_PARTS: dict[str, str] = {
    "cost_sm": "SM",
    "cost_cm": "CM",
    "cost_rebuild": "rebuild",
    "cost_downtime": "downtime in a bay",
    "cost_queueing": "downtime in the queue",
    "cost_failure": "failure",
    "cost_shortfall": "shortfall",
    "cost_exposure": "exposure (WBV price)",
}
"""The parts of a fleet's ``total_cost`` ($, summing to it) and how a report names them."""


def ci95(x: np.ndarray) -> list[float]:
    """95 % confidence interval (Student's t) of the mean of ``x``; a constant gives a point."""
    if len(x) < 2 or np.allclose(x, x[0]):
        return [float(x.mean()), float(x.mean())]
    lo, hi = stats.t.interval(0.95, len(x) - 1, loc=x.mean(), scale=stats.sem(x))
    return [float(lo), float(hi)]


def summarise(episodes: list[Any], metrics: tuple[str, ...] = METRICS) -> dict[str, dict[str, Any]]:
    """Mean and 95 % confidence interval (t) of every metric."""
    out = {}
    for m in metrics:
        x = np.array([float(getattr(e, m)) for e in episodes])
        out[m] = {"mean": float(x.mean()), "ci95": ci95(x)}
    return out


def paired(
    episodes: list[Any], reference: list[Any], metrics: tuple[str, ...] = METRICS
) -> dict[str, dict[str, Any]]:
    """Paired (episode by episode) differences to the reference policy, with 95 % intervals."""
    out = {}
    for m in metrics:
        d = np.array(
            [
                float(getattr(a, m)) - float(getattr(b, m))
                for a, b in zip(episodes, reference, strict=True)
            ]
        )
        ref = np.mean([float(getattr(b, m)) for b in reference])
        out[m] = {
            "mean_difference": float(d.mean()),
            "ci95": ci95(d),
            "ratio_of_means": float((ref + d.mean()) / ref) if ref else None,
        }
    return out


def compact(value: Any) -> Any:
    """``value`` (numbers in lists and dicts) for a JSON report: whole numbers as ints, the
    others to 6 significant digits (a trace is a few thousand steps per policy)."""
    if isinstance(value, dict):
        return {k: compact(v) for k, v in value.items()}
    if isinstance(value, list | tuple):
        return [compact(v) for v in value]
    if isinstance(value, float | np.floating):
        v = float(value)
        return int(v) if v.is_integer() and abs(v) < 2**53 else float(f"{v:.6g}")
    if isinstance(value, np.integer):
        return int(value)
    return value
