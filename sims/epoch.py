"""One decision epoch of the maintenance simulation, per truck, as compiled loops: the PI and
seat-table points of its working hours, its totals, and its money.

:meth:`~hislo.sims.maintenance.MaintenanceSim.work` turns the hour-by-hour PI path of each
truck into the PI its seat model reads and into the epoch's totals;
:meth:`~hislo.sims.maintenance.MaintenanceSim.maintain` prices the actions
(:func:`price_actions`) and :meth:`~hislo.sims.maintenance.MaintenanceSim.epoch_cost` the
epoch (:func:`price_epoch`). Done in numpy that was
some forty array operations per step on a few hundred numbers, where numpy's cost per call was
the time (:mod:`hislo.sims.compiled`); these loops do the same operations, in the same order,
so the same bits: a mean over struts summed strut after strut (numpy's order for fewer than
eight, and a truck has one or four), sums over hours from the first hour on (``cumsum``'s).
"""

from __future__ import annotations

import numpy as np

from hislo.sims.compiled import entry_point, jit

RMS, AW = 0, 1
"""Exposure metrics summed per HISLO event (:data:`~hislo.sims.maintenance.EXPOSURE_METRICS`
codes); the others are the operator days' excesses."""
A8_EXCESS, VDV_EXCESS = 2, 3


@jit
def _clip(x: float, low: float, high: float) -> float:
    """numpy's ``clip`` of a float (a NaN comes through)."""
    return np.minimum(np.maximum(x, low), high)


@jit
def _hour_pi(pi_path: np.ndarray, k: int, t: int, pi_floor: float, failed: np.ndarray) -> float:
    """Truck ``t``'s mean PI over struts at hour ``k`` (``failed[t]`` set where a strut is
    below ``pi_floor``; numpy's ``minimum``: a NaN is not below)."""
    total = pi_path[k, t, 0]
    lowest = total
    for s in range(1, pi_path.shape[2]):
        x = pi_path[k, t, s]
        total += x
        lowest = np.minimum(lowest, x)
    if lowest < pi_floor:
        failed[t] = True
    return total / pi_path.shape[2]


@entry_point
def hour_pi(
    pi_path: np.ndarray,
    hours: np.ndarray,
    rows: np.ndarray,
    pi_floor: float,
    failed: np.ndarray,
) -> np.ndarray:
    """The truck-level PI of every working hour of trucks ``rows``, and which failed.

    :param pi_path: PI at the end of each hour, ``(H, n, S)`` (``AgeingProcess.advance``).
    :param hours: hours each truck worked, ``(n,)``; ``rows`` lists those with some.
    :param failed: per truck, set where a strut's PI fell below ``pi_floor`` in a worked hour.
    :return: the mean PI over struts, ``(len(rows), H)``, 1.0 after a truck's last hour.
    """
    out = np.ones((rows.shape[0], pi_path.shape[0]))
    for r in range(rows.shape[0]):
        t = rows[r]
        for k in range(hours[t]):
            out[r, k] = _hour_pi(pi_path, k, t, pi_floor, failed)
    return out


@entry_point
def line_points(
    pi_path: np.ndarray,
    hours: np.ndarray,
    rows: np.ndarray,
    pi_floor: float,
    failed: np.ndarray,
    loss_shock: np.ndarray,
    bounds: np.ndarray,
    shock_gain: float,
    line_shock: np.ndarray,
) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Where each working hour of trucks ``rows`` reads the seat table's line, for a strut
    model with a :class:`~hislo.sims.struts.base.FirstAxis`: :func:`hour_pi`, then the steps
    of ``MaintenanceSim._states`` on the first axis (the PI clipped to the scored range, the
    model's first axis, the table's edge).

    :param loss_shock: shock loss per truck and strut, ``(n, S)``: a truck's is its mean.
    :param bounds: ``(3, 2)``: the scored PI range, the first axis's range, the table's.
    :param line_shock: the shock loss each truck's cached line was made for (NaN: none).
    :return: the first-axis value of every hour ``(len(rows), H)`` (at PI 1.0 after a truck's
        last hour), each truck's shock loss, and whether its line must be made anew.
    """
    n_struts = loss_shock.shape[1]
    h_max = pi_path.shape[0]
    first = np.empty((rows.shape[0], h_max))
    shock = np.empty(rows.shape[0])
    stale = np.empty(rows.shape[0], dtype=np.bool_)
    for r in range(rows.shape[0]):
        t = rows[r]
        total = loss_shock[t, 0]
        for s in range(1, n_struts):
            total += loss_shock[t, s]
        sh = total / n_struts
        shock[r] = sh
        stale[r] = line_shock[t] != sh  # NaN: no line yet
        for k in range(h_max):
            pi = _hour_pi(pi_path, k, t, pi_floor, failed) if k < hours[t] else 1.0
            x = _clip(pi, bounds[0, 0], bounds[0, 1]) + shock_gain * sh
            first[r, k] = _clip(_clip(x, bounds[1, 0], bounds[1, 1]), bounds[2, 0], bounds[2, 1])
    return first, shock, stale


@entry_point
def add_hours(
    rows: np.ndarray,
    hours: np.ndarray,
    hourly: np.ndarray,
    rms_column: int,
    aw_column: int,
    exposure_metric: int,
    n_shocks: np.ndarray,
    shocks_before: np.ndarray,
    hours_out: np.ndarray,
    rms_sum: np.ndarray,
    aw_sum: np.ndarray,
    exposure: np.ndarray,
    a8_excess: np.ndarray,
    vdv_excess: np.ndarray,
    shocks: np.ndarray,
    last_rms_m_s2: np.ndarray,
) -> None:
    """Add trucks ``rows``' working hours to the epoch's totals (indexed by truck), in place.

    :param hourly: each hour's seat metrics, ``(len(rows), H, M)``; the first ``hours[t]``
        hours of a row count.
    :param exposure_metric: :data:`RMS` or :data:`AW` add the epoch's sum to ``exposure``;
        :data:`A8_EXCESS` and :data:`VDV_EXCESS` set it to the days' total so far (the days
        must be tallied first).
    :param n_shocks: shocks so far per truck and strut, ``(n, S)``; ``shocks_before`` their
        per-truck sums before the hours.
    """
    for r in range(rows.shape[0]):
        t = rows[r]
        h = hours[t]
        rms, aw = hourly[r, 0, rms_column], hourly[r, 0, aw_column]
        for k in range(1, h):
            rms += hourly[r, k, rms_column]
            aw += hourly[r, k, aw_column]
        hours_out[t] += h
        rms_sum[t] += rms
        aw_sum[t] += aw
        if exposure_metric == RMS:
            exposure[t] += rms
        elif exposure_metric == AW:
            exposure[t] += aw
        elif exposure_metric == A8_EXCESS:
            exposure[t] = a8_excess[t]
        else:
            exposure[t] = vdv_excess[t]
        shocks[t] += n_shocks[t].sum() - shocks_before[t]
        last_rms_m_s2[t] = hourly[r, h - 1, rms_column]


@entry_point
def price_actions(
    actions: np.ndarray,
    money: np.ndarray,
    downtime_h: np.ndarray,
    label_actions: np.ndarray,
    downtime_out: np.ndarray,
    cost: np.ndarray,
    count: np.ndarray,
) -> None:
    """Add each truck's maintenance action to its money, downtime and counts, in place.

    :param actions: one ``Maintenance`` value per truck, ``(n,)``.
    :param money: price of each action, by value; ``downtime_h`` its downtime (operating: 0).
    :param label_actions: the action of each row of ``cost`` and ``count`` (``(labels, n)``).
    """
    for t in range(actions.shape[0]):
        act = actions[t]
        downtime_out[t] += downtime_h[act]
        for row in range(label_actions.shape[0]):
            if act == label_actions[row]:
                cost[row, t] += money[act]
                count[row, t] += 1


COST_ROWS: tuple[str, ...] = ("maintenance", "downtime", "failure")
"""Rows of :func:`price_epoch`'s block, in order."""


@entry_point
def price_epoch(
    cost_by_label: np.ndarray,
    downtime_h: np.ndarray,
    failed: np.ndarray,
    age_h: np.ndarray,
    prices: np.ndarray,
    horizon_h: int,
) -> np.ndarray:
    """Each truck's money of an epoch, ``(len(COST_ROWS), n)``: its actions' (the labels
    summed in their order), its downtime's, and its failure's (a fixed cost plus a cost per
    working hour left to the horizon).

    :param cost_by_label: maintenance money per action label and truck, ``(labels, n)``.
    :param prices: ``downtime_cost_per_h``, ``failure_cost``, ``failure_cost_per_remaining_h``.
    """
    n = age_h.shape[0]
    money = np.empty((len(COST_ROWS), n))
    per_h, failure_cost, per_remaining_h = prices[0], prices[1], prices[2]
    for t in range(n):
        maintenance = 0.0
        for row in range(cost_by_label.shape[0]):
            maintenance += cost_by_label[row, t]
        remaining_h = max(horizon_h - age_h[t], 0)
        money[0, t] = maintenance
        money[1, t] = downtime_h[t] * per_h
        money[2, t] = failure_cost + per_remaining_h * remaining_h if failed[t] else 0.0
    return money
