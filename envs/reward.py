"""The reward of a strut-maintenance step and its episode ends, as a compiled loop.

The money of the epoch is the simulation's (:meth:`~hislo.sims.maintenance.MaintenanceSim.
epoch_cost`); the reward is that money over ``cost_scale`` plus ``w_wbv`` times the exposure, as
the docstring of :class:`~hislo.envs.strut_maintenance.StrutMaintenanceEnv` states it. Done in
numpy it was dozens of calls on a few numbers per truck, where numpy's cost per call is the time
(:mod:`hislo.sims.compiled`); the loop does the same arithmetic in the same order.
"""

from __future__ import annotations

import numpy as np

from hislo.sims.compiled import entry_point, jit

FINISH_ROWS: tuple[str, ...] = (
    "rms",
    "aw",
    "reward_exposure",
    "reward_cost",
    "cost_downtime",
    "cost_failure",
    "reward",
    "pi",
)
"""Rows of :func:`finish`'s float block, in order."""


@jit
def _performance_index(loss_ageing: float, loss_shock: float) -> float:
    """:func:`hislo.sims.ageing.pi.performance_index` of one strut (its copy in this file)."""
    return np.maximum(1.0 - loss_ageing - loss_shock, 0.0)


@entry_point
def finish_epoch(
    money: np.ndarray,
    failed: np.ndarray,
    exposure: np.ndarray,
    rms_sum: np.ndarray,
    aw_sum: np.ndarray,
    hours: np.ndarray,
    epoch_last_rms_m_s2: np.ndarray,
    age_h: np.ndarray,
    loss_ageing: np.ndarray,
    loss_shock: np.ndarray,
    horizon_h: int,
    w_wbv: float,
    cost_scale: float,
    last_rms_m_s2: np.ndarray,
) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Each truck's reward terms, episode end and worst strut's PI after an epoch.

    :param money: the epoch's money per truck, the rows of
        :data:`hislo.sims.epoch.COST_ROWS` (maintenance, downtime, failure).
    :param last_rms_m_s2: each truck's last seat RMS, updated in place where it worked
        (``epoch_last_rms_m_s2`` not NaN).
    :return: ``(values, terminated, truncated)``: the :data:`FINISH_ROWS` per truck,
        ``(rows, n)``, and two bool arrays.
    """
    n = age_h.shape[0]
    values = np.empty((len(FINISH_ROWS), n))
    terminated = np.empty(n, dtype=np.bool_)
    truncated = np.empty(n, dtype=np.bool_)
    for t in range(n):
        cost = money[0, t] + money[1, t]  # maintenance and downtime, then the failure
        exposure_term = w_wbv * exposure[t]
        per_hour = max(hours[t], 1)
        values[0, t] = rms_sum[t] / per_hour
        values[1, t] = aw_sum[t] / per_hour
        values[2, t] = -exposure_term
        values[3, t] = -(cost + money[2, t]) / cost_scale
        values[4, t] = money[1, t]
        values[5, t] = money[2, t]
        values[6, t] = -exposure_term - (cost + money[2, t]) / cost_scale
        pi = np.inf  # the worst strut: numpy's min over struts
        for s in range(loss_ageing.shape[1]):
            pi = np.minimum(pi, _performance_index(loss_ageing[t, s], loss_shock[t, s]))
        values[7, t] = pi
        if epoch_last_rms_m_s2[t] == epoch_last_rms_m_s2[t]:  # not NaN: the truck worked
            last_rms_m_s2[t] = epoch_last_rms_m_s2[t]
        terminated[t] = failed[t]
        truncated[t] = not failed[t] and age_h[t] >= horizon_h
    return values, terminated, truncated
