"""The end of a strut-maintenance step as compiled loops: money, rewards, episode ends, and
the observation's numbers.

:meth:`~hislo.envs.core.StrutMaintenanceCore.step` ends with some sixty numpy calls on a few
numbers per truck, where numpy's cost per call is the time (:mod:`hislo.sims.compiled`). These
loops do the same arithmetic in the same order (each formula is written as the docstring of
:class:`~hislo.envs.strut_maintenance.StrutMaintenanceEnv` states it), so the same bits.
"""

from __future__ import annotations

import numpy as np

from hislo.sims.compiled import entry_point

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


@entry_point
def finish(
    cost_by_label: np.ndarray,
    downtime_h: np.ndarray,
    failed: np.ndarray,
    exposure: np.ndarray,
    rms_sum: np.ndarray,
    aw_sum: np.ndarray,
    hours: np.ndarray,
    epoch_last_rms_m_s2: np.ndarray,
    age_h: np.ndarray,
    loss_ageing: np.ndarray,
    loss_shock: np.ndarray,
    prices: np.ndarray,
    horizon_h: int,
    w_wbv: float,
    cost_scale: float,
    last_rms_m_s2: np.ndarray,
) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Each truck's reward terms, episode end and worst strut's PI after an epoch.

    :param cost_by_label: maintenance money per action label and truck, ``(labels, n)``.
    :param prices: ``downtime_cost_per_h``, ``failure_cost``, ``failure_cost_per_remaining_h``.
    :param last_rms_m_s2: each truck's last seat RMS, updated in place where it worked
        (``epoch_last_rms_m_s2`` not NaN).
    :return: ``(values, terminated, truncated)``: the :data:`FINISH_ROWS` per truck,
        ``(rows, n)``, and two bool arrays.
    """
    n = age_h.shape[0]
    values = np.empty((len(FINISH_ROWS), n))
    terminated = np.empty(n, dtype=np.bool_)
    truncated = np.empty(n, dtype=np.bool_)
    per_h, failure_cost, per_remaining_h = prices[0], prices[1], prices[2]
    for t in range(n):
        downtime_cost = downtime_h[t] * per_h
        maintenance = 0.0  # the labels' money summed in their order
        for row in range(cost_by_label.shape[0]):
            maintenance += cost_by_label[row, t]
        money = maintenance + downtime_cost
        remaining_h = max(horizon_h - age_h[t], 0)
        failure = failure_cost + per_remaining_h * remaining_h if failed[t] else 0.0
        exposure_term = w_wbv * exposure[t]
        per_hour = max(hours[t], 1)
        values[0, t] = rms_sum[t] / per_hour
        values[1, t] = aw_sum[t] / per_hour
        values[2, t] = -exposure_term
        values[3, t] = -(money + failure) / cost_scale
        values[4, t] = downtime_cost
        values[5, t] = failure
        values[6, t] = -exposure_term - (money + failure) / cost_scale
        pi = np.inf  # the worst strut: numpy's min of max(1 - ageing - shock, 0)
        for s in range(loss_ageing.shape[1]):
            pi = np.minimum(pi, np.maximum(1.0 - loss_ageing[t, s] - loss_shock[t, s], 0.0))
        values[7, t] = pi
        if epoch_last_rms_m_s2[t] == epoch_last_rms_m_s2[t]:  # not NaN: the truck worked
            last_rms_m_s2[t] = epoch_last_rms_m_s2[t]
        terminated[t] = failed[t]
        truncated[t] = not failed[t] and age_h[t] >= horizon_h
    return values, terminated, truncated


@entry_point
def measure(
    trucks: np.ndarray,
    shock_age_h: np.ndarray,
    last_rms_m_s2: np.ndarray,
    noise: np.ndarray,
    noise_at: np.ndarray,
    rms_noise_m_s2: float,
) -> tuple[np.ndarray, np.ndarray]:
    """What the operator reads of trucks ``trucks``: the seat RMS with its sensor noise (the
    next draw of each truck's noise block, which must hold one) and the pending shocks.

    :param shock_age_h: shock slots per truck, strut and slot, ``(n, S, K)`` (-1: empty).
    :return: ``(measured_rms_m_s2, pending)``: ``max(0, rms + sd * z)``, and the most
        unrepaired shocks on any strut.
    """
    m = trucks.shape[0]
    measured = np.empty(m)
    pending = np.empty(m, dtype=np.int64)
    for r in range(m):
        t = trucks[r]
        z = noise[t, noise_at[t]]
        noise_at[t] += 1
        measured[r] = np.maximum(0.0, last_rms_m_s2[t] + rms_noise_m_s2 * z)
        most = 0
        for s in range(shock_age_h.shape[1]):
            count = 0
            for k in range(shock_age_h.shape[2]):
                count += shock_age_h[t, s, k] != -1
            most = max(most, count)
        pending[r] = most
    return measured, pending


@entry_point
def encode_columns(columns: np.ndarray, scales: np.ndarray) -> np.ndarray:
    """Observations ``(n, C)``: each column divided by its scale (1: none), as float32,
    clipped to ``[0, 1]``.

    :param columns: the physical values, ``(C, n)`` float64.
    """
    n_columns, n = columns.shape
    out = np.empty((n, n_columns), dtype=np.float32)
    for c in range(n_columns):
        for t in range(n):
            v = np.float32(columns[c, t] / scales[c])
            out[t, c] = np.minimum(np.maximum(v, np.float32(0.0)), np.float32(1.0))
    return out
