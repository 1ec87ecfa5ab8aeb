"""Baseline maintenance policies, reading only the observation (both framings).

Every policy here sees what an agent sees (the observation vector documented in the env), so a
comparison with a learned policy is fair. Observation indices and scales are the env's. The
registry (:mod:`hislo.agents.policies`) names them.
"""

from __future__ import annotations

import itertools
from dataclasses import dataclass
from typing import Any

import numpy as np

from hislo.agents.evaluate import run_policies
from hislo.agents.paired import TUNING_EPISODES, TUNING_SEED
from hislo.agents.policy import BatchPolicy
from hislo.envs.config import EnvConfig
from hislo.envs.ids import framing_of
from hislo.envs.observation import RMS_SCALE_M_S2, SM_SCALE_H, Obs
from hislo.sims.ageing.process import HOURS_PER_YEAR, STRUT_LIFE_H, Maintenance


@dataclass(frozen=True)
class RulePolicy(BatchPolicy):
    """SM on a clock, CM when a shock is pending, rebuild on a clock or a measured-RMS trigger.

    :param name: label in reports.
    :param sm_interval_h: SM when the hours since SM reach this; None: never.
    :param cm_on_shock: CM at the first epoch with a pending shock.
    :param rebuild_interval_h: rebuild when the hours since rebuild reach this; None: never.
    :param sm_rms_threshold_m_s2: condition-based: SM when the measured seat RMS exceeds this
        (and at least ``min_sm_gap_h`` since the last SM).
    """

    name: str
    sm_interval_h: float | None = 40
    cm_on_shock: bool = True
    rebuild_interval_h: float | None = None
    sm_rms_threshold_m_s2: float | None = None
    min_sm_gap_h: float = 8.0
    horizon_h: float = STRUT_LIFE_H
    """The env's horizon: the observation scales the hours since rebuild by it."""

    def action(self, obs: np.ndarray) -> int:
        """The action for one observation."""
        since_sm = obs[Obs.HOURS_SINCE_SM] * SM_SCALE_H
        since_rebuild = obs[Obs.HOURS_SINCE_REBUILD] * self.horizon_h
        if self.rebuild_interval_h is not None and since_rebuild >= self.rebuild_interval_h:
            return int(Maintenance.REBUILD)
        if self.cm_on_shock and obs[Obs.PENDING_SHOCKS] > 0:
            return int(Maintenance.CM)
        if self.sm_interval_h is not None and since_sm >= self.sm_interval_h:
            return int(Maintenance.SM)
        if (
            self.sm_rms_threshold_m_s2 is not None
            and since_sm >= self.min_sm_gap_h
            and obs[Obs.MEASURED_RMS] * RMS_SCALE_M_S2 > self.sm_rms_threshold_m_s2
        ):
            return int(Maintenance.SM)
        return int(Maintenance.OPERATE)

    def act(
        self, observations: np.ndarray, state: Any, episode_start: np.ndarray | None
    ) -> tuple[np.ndarray, None]:
        """:meth:`action` of each observation."""
        return np.array([self.action(o) for o in observations]), None


def fixed_sm_40() -> RulePolicy:
    """The source's regime: SM every 40 working hours, CM at each shock, no rebuild."""
    return RulePolicy("fixed-sm-40", sm_interval_h=40)


def do_nothing() -> RulePolicy:
    """Never maintain (until the struts fail)."""
    return RulePolicy("do-nothing", sm_interval_h=None, cm_on_shock=False)


def condition_based(threshold_m_s2: float = 3.0) -> RulePolicy:
    """CM at each shock, SM when the measured seat RMS crosses ``threshold_m_s2``."""
    return RulePolicy(
        f"condition-rms-{threshold_m_s2:g}",
        sm_interval_h=None,
        sm_rms_threshold_m_s2=threshold_m_s2,
    )


def tuned_fixed(
    sm_interval_h: float, rebuild_years: float | None, horizon_h: float = STRUT_LIFE_H
) -> RulePolicy:
    """A fixed schedule from the grid search (:func:`tune_fixed`).

    :param horizon_h: the env's horizon (its observation scales the hours since rebuild by it).
    """
    rebuild = None if rebuild_years is None else rebuild_years * HOURS_PER_YEAR
    when = "never" if rebuild_years is None else f"at {rebuild_years:g} y"
    label = f"tuned-fixed (SM {sm_interval_h:g} h, rebuild {when})"
    return RulePolicy(
        label, sm_interval_h=sm_interval_h, rebuild_interval_h=rebuild, horizon_h=horizon_h
    )


@dataclass(frozen=True)
class IntervalPolicy(BatchPolicy):
    """For ``hislo/StrutMaintenanceInterval-v0``: always the same SM interval.

    :param name: label in reports.
    :param interval_h: the interval to choose (must be one of the env's ``sm_intervals_h``).
    :param intervals_h: the env's interval set, in action order.
    """

    name: str
    interval_h: float
    intervals_h: tuple[float, ...] = (20, 30, 40, 60, 80)

    def __post_init__(self) -> None:
        if self.interval_h not in self.intervals_h:
            raise ValueError(
                f"interval {self.interval_h} h is not in the env's set {self.intervals_h}"
            )

    def act(
        self, observations: np.ndarray, state: Any, episode_start: np.ndarray | None
    ) -> tuple[np.ndarray, None]:
        """The index of ``interval_h`` for every observation."""
        return np.full(len(observations), self.intervals_h.index(self.interval_h)), None


SHIFT_ENV_ID = "hislo.envs:hislo/StrutMaintenance-v0"


def tune_fixed(
    env_kwargs: dict[str, Any] | None = None,
    episodes: int = TUNING_EPISODES,
    seed: int = TUNING_SEED,
    sm_grid_h: tuple[float, ...] = (24, 32, 40, 48, 56, 64, 80, 96, 120, 160),
    rebuild_grid_y: tuple[float | None, ...] = (None, 4.0, 5.5),
    env_id: str = SHIFT_ENV_ID,
) -> tuple[RulePolicy | IntervalPolicy, list[dict[str, Any]]]:
    """The best fixed schedule (SM interval x rebuild age) by mean total cost in simulation.

    Uses seeds from ``seed`` upward, apart from the evaluation seeds, so the choice is not fitted
    to the episodes it is judged on: 32 of them (all schedules in one batched core, about ten
    seconds), where 4 once chose a per-shift schedule that failed in 3 % of the comparison's
    episodes.
    """
    seeds = [seed + i for i in range(episodes)]
    table: list[dict[str, Any]] = []
    config = EnvConfig.from_kwargs(env_kwargs, framing_of(env_id), env_id)
    if config.framing == "interval":
        # The interval framing rebuilds by rule: the grid is the interval set itself.
        intervals = tuple(float(i) for i in config.sm_intervals_h)
        grid = {
            str(sm): IntervalPolicy(f"tuned-fixed (SM {sm:g} h)", sm, intervals) for sm in intervals
        }
        runs = run_policies(env_id, env_kwargs, grid, seeds)
        for sm in intervals:
            costs = [e.total_cost for e in runs[str(sm)]]
            table.append({"sm_interval_h": sm, "mean_total_cost": float(np.mean(costs))})
        best = min(table, key=lambda r: float(r["mean_total_cost"]))
        return IntervalPolicy(
            f"tuned-fixed (SM {best['sm_interval_h']:g} h)", best["sm_interval_h"], intervals
        ), table
    horizon_h = float(config.horizon_h)
    schedules = list(itertools.product(sm_grid_h, rebuild_grid_y))
    runs = run_policies(
        env_id, env_kwargs, {str(k): tuned_fixed(*k, horizon_h) for k in schedules}, seeds
    )
    for sm, rb in schedules:
        costs = [e.total_cost for e in runs[str((sm, rb))]]
        table.append(
            {"sm_interval_h": sm, "rebuild_years": rb, "mean_total_cost": float(np.mean(costs))}
        )
    best = min(table, key=lambda r: float(r["mean_total_cost"]))
    return tuned_fixed(best["sm_interval_h"], best["rebuild_years"], horizon_h), table


# -- registry factories (:mod:`hislo.agents.policies`): an env id and its kwargs to a policy -----
def _interval_set(env_id: str, env_kwargs: dict[str, Any]) -> tuple[float, ...]:
    config = EnvConfig.from_kwargs(env_kwargs, framing_of(env_id), env_id)
    return tuple(float(i) for i in config.sm_intervals_h)


def fixed_sm_40_for(env_id: str, env_kwargs: dict[str, Any]) -> RulePolicy | IntervalPolicy:
    """fixed-sm-40 in ``env_id``'s action terms (the interval env's 40-hour choice)."""
    if framing_of(env_id) == "interval":
        return IntervalPolicy("fixed-sm-40", 40.0, _interval_set(env_id, env_kwargs))
    return fixed_sm_40()


def do_nothing_for(env_id: str, env_kwargs: dict[str, Any]) -> RulePolicy:
    """:func:`do_nothing` (per-shift env)."""
    return do_nothing()


def condition_based_for(env_id: str, env_kwargs: dict[str, Any]) -> RulePolicy:
    """:func:`condition_based` at its default threshold (per-shift env)."""
    return condition_based()


def longest_interval_for(env_id: str, env_kwargs: dict[str, Any]) -> IntervalPolicy:
    """The longest SM interval of the interval env's set, every time."""
    intervals = _interval_set(env_id, env_kwargs)
    return IntervalPolicy(f"fixed-sm-{max(intervals):g}", max(intervals), intervals)


def tuned_fixed_for(env_id: str, env_kwargs: dict[str, Any]) -> RulePolicy | IntervalPolicy:
    """:func:`tune_fixed`'s schedule for the env (named by the schedule it chose)."""
    return tune_fixed(env_kwargs, env_id=env_id)[0]
