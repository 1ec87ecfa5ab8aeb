"""Strut logs written apart from ``hislo.sims``: an hour-by-hour simulation of the source's
ageing model, for testing the closed loop on data its own code did not make.

Nothing here imports the project. The equations are the source's: power-law ageing
``a t^b`` since the last maintenance, each SM giving back ``csm``; a shock cycle losing
``c TC^d`` from the maintenance before its CM to the CM, each CM giving back ``ccm``, first
from the shock damage not yet repaired, then from the type I loss. They are stepped one
working hour at a time rather than replayed in closed form as ``sims/ageing/fit.py`` does, so
that a shared mistake would show as a disagreement.

The schedule: an SM every ``sm_interval_h`` hours after the last maintenance (a CM restarts the
clock); shocks a Poisson process of rate ``1 / mean_hours_between_shocks``; each shock's CM
``repair_delay_h`` after it (an SM in between leaves the shock in place). PI is measured, with
Gaussian noise, before every SM and CM and at an inspection every ``inspection_every_h``.

Effects that can be planted (all off by default, the null):

- ``temperature_ageing_per_c``: the type I ageing rate scales by
  ``exp(k (T - T_ref))`` with ``T`` the ambient temperature of that hour (a seasonal
  sinusoid with day-to-day noise, logged as ``ambient_temp_c``); Arrhenius-like, log-linear.
- ``temperature_sm_quality_per_c``: an SM gives back ``csm exp(k (T - T_ref))``, ``T`` the
  temperature of the hour it is done in (a service in the heat restores more, say);
- ``temperature_shock_rate_per_c``: the shock rate scales by ``exp(k (T - T_ref))`` (drawn
  hour by hour).
- ``sm_quality_drift_per_sm``: the k-th SM (k from 0) gives back ``csm max(1 + drift k, 0)``;
- ``shock_rate_age_exponent``: shocks a power-law process, expected ``(t / T)**beta T / m`` by
  hour ``t`` (``T`` the log's hours, ``m`` the mean hours between shocks: the same count over
  the log as the constant rate's), by inverting the cumulative intensity at exponential sums.

The log is written as the project's CSV (``t_h,event,pi,ambient_temp_c``).
"""

from __future__ import annotations

import csv
import math
from dataclasses import dataclass
from pathlib import Path

import numpy as np


@dataclass(frozen=True)
class Truth:
    """The generator's parameters (the source's solution No. 36 and a 170-hour shock rate)."""

    a: float = 2.20401e-7
    b: float = 2.425427407
    c: float = 4.61505e-6
    d: float = 2.192802
    csm: float = 0.001352
    ccm: float = 0.0023
    hours: int = 15_000
    sm_interval_h: int = 40
    mean_hours_between_shocks: float = 170.0
    repair_delay_h: int = 12
    inspection_every_h: int = 200
    noise: float = 1e-4
    temperature_mean_c: float = 15.0
    temperature_amplitude_c: float = 12.0
    season_h: float = 6_000.0
    """Working hours in one year of seasons (about 6,000 working hours a year)."""
    temperature_ageing_per_c: float = 0.0
    temperature_sm_quality_per_c: float = 0.0
    temperature_shock_rate_per_c: float = 0.0
    sm_quality_drift_per_sm: float = 0.0
    shock_rate_age_exponent: float = 1.0


@dataclass(frozen=True)
class Row:
    t_h: int
    event: str
    pi: float
    ambient_temp_c: float


def _temperatures(truth: Truth, rng: np.random.Generator) -> np.ndarray:
    """Ambient temperature of each working hour: a seasonal sinusoid plus a daily AR(1) noise."""
    hours = np.arange(truth.hours + 1)
    season = truth.temperature_mean_c + truth.temperature_amplitude_c * np.sin(
        2 * math.pi * hours / truth.season_h
    )
    daily = np.zeros(len(hours))
    for h in range(1, len(hours)):
        daily[h] = 0.995 * daily[h - 1] + 0.3 * rng.standard_normal()
    return np.asarray(season + daily)


def _shocks(truth: Truth, temps: np.ndarray, rng: np.random.Generator) -> list[int]:
    """The working hours in which a shock happens."""
    if truth.shock_rate_age_exponent != 1.0:  # a power law: the cumulative intensity inverted
        shocks, e = [], 0.0
        per_h = 1.0 / truth.mean_hours_between_shocks
        while True:
            e += rng.exponential()
            t = truth.hours * (e / (per_h * truth.hours)) ** (1.0 / truth.shock_rate_age_exponent)
            if t >= truth.hours:
                return shocks
            shocks.append(math.ceil(t))
    if truth.temperature_shock_rate_per_c == 0.0:  # exponential gaps
        shocks, t = [], 0.0
        while True:
            t += rng.exponential(truth.mean_hours_between_shocks)
            if t >= truth.hours:
                return shocks
            shocks.append(math.ceil(t))
    rate = np.exp(truth.temperature_shock_rate_per_c * (temps[1:] - truth.temperature_mean_c))
    p = 1.0 - np.exp(-rate / truth.mean_hours_between_shocks)
    return [int(h) + 1 for h in np.flatnonzero(rng.uniform(size=len(p)) < p)]


def _schedule(truth: Truth, temps: np.ndarray, rng: np.random.Generator) -> dict[int, str]:
    """The maintenance events by working hour: SMs on their clock, a CM after each shock."""
    shocks = _shocks(truth, temps, rng)
    events: dict[int, str] = {}
    last, pending = 0, list(shocks)
    while True:
        cm_at = pending[0] + truth.repair_delay_h if pending else math.inf
        sm_at = last + truth.sm_interval_h
        nxt = min(sm_at, cm_at)
        if nxt > truth.hours:
            return events
        if cm_at <= sm_at:
            events[int(cm_at)] = "cm"
            pending = [s for s in pending if s > pending[0]]
        else:
            events[int(sm_at)] = "sm"
        last = int(nxt)


def simulate(truth: Truth, seed: int) -> list[Row]:
    """One strut's log, hour by hour.

    :param truth: the parameters and the planted effects.
    :param seed: the random seed (shocks, temperatures, noise).
    :return: the log's rows in time order.
    """
    rng = np.random.default_rng(seed)
    temps = _temperatures(truth, rng)
    events = _schedule(truth, temps, rng)
    event_hours = sorted(events)
    upcoming = 0  # index of the next maintenance in event_hours
    ageing = 0.0  # type I loss
    shock_left = 0.0  # shock loss that repairs have not given back
    since = 0  # hours since the last maintenance
    n_sm = 0  # SMs so far
    rows: list[Row] = []
    for h in range(1, truth.hours + 1):
        rate = math.exp(truth.temperature_ageing_per_c * (temps[h] - truth.temperature_mean_c))
        ageing += truth.a * ((since + 1) ** truth.b - since**truth.b) * rate
        since += 1
        # This hour lies in a shock cycle when the next maintenance is a CM.
        while upcoming < len(event_hours) and event_hours[upcoming] < h:
            upcoming += 1
        in_cycle = upcoming < len(event_hours) and events[event_hours[upcoming]] == "cm"
        shock_now = truth.c * since**truth.d if in_cycle else 0.0
        pi = max(1.0 - ageing - shock_left - shock_now, 0.0)
        event = events.get(h)
        if event is None and h % truth.inspection_every_h == 0:
            event = "inspect"
        if event is not None:
            measured = pi + truth.noise * rng.standard_normal()
            rows.append(Row(h, event, round(measured, 8), round(float(temps[h]), 3)))
        if event == "sm":
            dt = temps[h] - truth.temperature_mean_c
            drift = max(1.0 + truth.sm_quality_drift_per_sm * n_sm, 0.0)
            given = truth.csm * drift * math.exp(truth.temperature_sm_quality_per_c * dt)
            ageing = max(ageing - given, 0.0)
            n_sm += 1
            since = 0
        elif event == "cm":
            # The repair gives back shock damage first, this cycle's and any left unrepaired.
            shock_total = shock_left + shock_now
            from_shock = min(truth.ccm, shock_total)
            shock_left = shock_total - from_shock
            ageing = max(ageing - (truth.ccm - from_shock), 0.0)
            since = 0
    return rows


def write_csv(rows: list[Row], path: Path) -> Path:
    """Write the rows in the project's strut-log format."""
    with path.open("w", newline="", encoding="utf-8") as f:
        out = csv.writer(f)
        out.writerow(["t_h", "event", "pi", "ambient_temp_c"])
        out.writerows((r.t_h, r.event, f"{r.pi:.8f}", f"{r.ambient_temp_c:.3f}") for r in rows)
    return path
