"""Baseline maintenance policies for ``hislo/StrutMaintenance-v0``, reading only the observation.

Every policy here sees what an agent sees (the observation vector documented in the env), so a
comparison with a learned policy is fair. Observation indices and scales are the env's.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Protocol

import numpy as np

from hislo.envs.observation import RMS_SCALE_M_S2, SM_SCALE_H, Obs
from hislo.sims.ageing.process import HOURS_PER_YEAR, STRUT_LIFE_H, Maintenance


class MaintenancePolicy(Protocol):
    """Anything with SB3's ``predict`` signature (a trained model qualifies)."""

    def predict(
        self,
        observation: np.ndarray,
        state: object = None,
        episode_start: object = None,
        deterministic: bool = True,
    ) -> tuple[np.ndarray, object]: ...


@dataclass(frozen=True)
class RulePolicy:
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

    def act(self, obs: np.ndarray) -> int:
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

    def predict(
        self,
        observation: np.ndarray,
        state: object = None,
        episode_start: object = None,
        deterministic: bool = True,
    ) -> tuple[np.ndarray, object]:
        """SB3-style: a batch of observations (or one) to actions."""
        obs = np.asarray(observation)
        if obs.ndim == 1:
            return np.array(self.act(obs)), None
        return np.array([self.act(o) for o in obs]), None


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
    """A fixed schedule from the grid search (``hislo.agents.evaluate.tune_fixed``).

    :param horizon_h: the env's horizon (its observation scales the hours since rebuild by it).
    """
    rebuild = None if rebuild_years is None else rebuild_years * HOURS_PER_YEAR
    when = "never" if rebuild_years is None else f"at {rebuild_years:g} y"
    label = f"tuned-fixed (SM {sm_interval_h:g} h, rebuild {when})"
    return RulePolicy(
        label, sm_interval_h=sm_interval_h, rebuild_interval_h=rebuild, horizon_h=horizon_h
    )


@dataclass(frozen=True)
class IntervalPolicy:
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

    def predict(
        self,
        observation: np.ndarray,
        state: object = None,
        episode_start: object = None,
        deterministic: bool = True,
    ) -> tuple[np.ndarray, object]:
        """The index of ``interval_h`` for every observation."""
        a = self.intervals_h.index(self.interval_h)
        obs = np.asarray(observation)
        return (np.array(a) if obs.ndim == 1 else np.full(len(obs), a)), None


BASELINES = {
    "fixed-sm-40": fixed_sm_40,
    "do-nothing": do_nothing,
    "condition-based": condition_based,
}

__all__ = [
    "BASELINES",
    "RulePolicy",
    "condition_based",
    "do_nothing",
    "fixed_sm_40",
    "tuned_fixed",
]
