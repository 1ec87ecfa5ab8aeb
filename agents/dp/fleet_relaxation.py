"""The fleet's weakly coupled relaxation: the workshop and the plan priced, each truck alone.

The fleet's cost ``sum_i C_i + c_s SF`` couples its trucks through the bays (at most ``B`` busy
at any clock hour) and the plan (``SF``, the truck-hours below ``R``). Price them: a bay-hour at
``pi >= 0`` (the capacity constraint's multiplier) and the plan by ``mu`` in ``[0, 1]``, since
``SF = sum_h max(0, R - n_h) >= mu sum_h (R - n_h)``. For any such prices, and any policy,

    cost >= sum_i [C_i + pi * bay_i + c_s mu * lost_i] - pi B T + c_s mu (R - N) H

(``bay_i``: truck i's bay-hours, ``lost_i``: its working hours not hauled, ``T``: the episode's
bay-hours of one bay, ``H`` its working hours, ``N`` trucks), and the right side is smallest when
each truck minimises its own bracket, the queue gone (waiting only adds lost hours). So the
best prices' sum of per-truck optima bounds the fleet's optimum from below (Hawkins 2003;
Adelman & Mersereau 2008). Here each per-truck optimum is the priced DP's value
(:func:`~hislo.agents.dp.fleet.solve_fleet_truck`), a DP on a discretised model, not a proven
lower bound of the truck's problem: the result is a **relaxation estimate**, not a bound.

Per-truck solutions are shared by age class (``n_classes`` classes over the start ages, each
solved at its middle age); a truck's value is its class's at its own start state.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Any

import numpy as np

from hislo.agents.dp.fleet import (
    FleetTruckSolution,
    Prices,
    cached_classes,
    class_width,
    solve_classes,
)
from hislo.agents.dp.problem import DPGrid, dp_loss_per_truck
from hislo.envs.config import FleetConfig
from hislo.envs.fleet_core import FleetCore
from hislo.sims.workshop import bay_hours_per_shift

BAY_PRICES: tuple[float, ...] = (0.0, 50.0, 150.0, 400.0)
"""$ per bay-hour tried (the dual is concave in the prices: a few iterates, kept in the report)."""
PLAN_SHARES: tuple[float, ...] = (0.0,)
"""``mu`` tried: with a plan below the trucks' hauling the plan's price helps nothing (the
estimate only falls with ``mu`` when the priced trucks haul more than ``R``)."""


@dataclass
class Relaxation:
    """The relaxation estimate on a set of episodes and the prices that gave it."""

    prices: Prices
    classes: list[FleetTruckSolution] = field(repr=False)
    per_episode: list[float]
    """The estimate of each episode (its trucks' start states), $ over the episode."""
    iterates: list[dict[str, float]]
    """Every price tried and its mean estimate."""
    n_classes: int
    seconds: float = 0.0


def start_values(core: FleetCore, classes: list[FleetTruckSolution]) -> np.ndarray:
    """Each truck's class value at its start state, ``(n_fleets, n_trucks)`` (the core just
    reset: every truck at step 0)."""
    state = core.sim.state
    assert state is not None
    rows = np.arange(core.n)
    h = core.config.decision_hours
    width = class_width(core.config, len(classes))
    klass = np.minimum((state.age_h // width).astype(np.int64), len(classes) - 1)
    ages = np.sort(state.shock_age_h.reshape(core.n, -1), axis=1)[:, ::-1]
    oldest = np.where(ages[:, 0] >= 0, ages[:, 0] // h, -1)
    second = (
        np.where(ages[:, 1] >= 0, ages[:, 1] // h, -1)
        if ages.shape[1] > 1
        else -np.ones(core.n, dtype=np.int64)
    )
    loss = dp_loss_per_truck(state, rows)
    out = np.empty(core.n)
    for k, sol in enumerate(classes):
        sub = np.flatnonzero(klass == k)
        if not len(sub):
            continue
        # Linear in L between the nodes below and above (the value rises with the loss).
        grid = sol.states.L
        hi = np.minimum(np.searchsorted(grid, loss[sub]), len(grid) - 1)
        lo = np.maximum(hi - 1, 0)
        w = np.where(hi > lo, (loss[sub] - grid[lo]) / (grid[hi] - grid[lo] + 1e-300), 0.0)
        values = []
        for node_l in (lo, hi):
            nodes = sol.nodes_of(grid[node_l], state.hours_since_sm[sub], oldest[sub], second[sub])
            values.append(sol.value[0][nodes].astype(np.float64))
        out[sub] = (1 - np.clip(w, 0, 1)) * values[0] + np.clip(w, 0, 1) * values[1]
    return out.reshape(core.n_fleets, core.n_trucks)


def constant_terms(config: FleetConfig, prices: Prices, required: int) -> float:
    """The relaxation's price terms that no truck controls: the bays' priced capacity and the
    plan's priced hours."""
    hours = config.horizon_h
    capacity = float(config.n_bays * bay_hours_per_shift(hours, config.workshop_hours_per_day))
    mu = prices.lost_per_h / config.shortfall_cost_per_h if config.shortfall_cost_per_h else 0.0
    plan = config.shortfall_cost_per_h * mu * (required - config.n_trucks) * hours
    return -prices.bay_per_h * capacity + plan


def relaxation(
    config: FleetConfig,
    seeds: list[int],
    n_classes: int = 4,
    grid: DPGrid | None = None,
    bay_prices: tuple[float, ...] = BAY_PRICES,
    plan_shares: tuple[float, ...] = PLAN_SHARES,
) -> Relaxation:
    """The relaxation estimate of the fleets reset with ``seeds``, its prices the best of
    ``bay_prices`` x ``plan_shares`` (the largest mean estimate)."""
    import time

    t0 = time.perf_counter()
    core = FleetCore(len(seeds), config)
    core.reset(np.arange(len(seeds)), seed=seeds)
    required = core.trucks_required
    best: tuple[float, Prices, list[FleetTruckSolution], np.ndarray] | None = None
    iterates = []
    for share in plan_shares:
        for bay in bay_prices:
            prices = Prices(bay_per_h=bay, lost_per_h=share * config.shortfall_cost_per_h)
            if grid is None:
                classes = cached_classes(
                    config.model_dump_json(), prices.bay_per_h, prices.lost_per_h, n_classes
                )
            else:
                classes = solve_classes(core, prices, n_classes, grid)
            per_episode = start_values(core, classes).sum(axis=1) + constant_terms(
                config, prices, required
            )
            mean = float(per_episode.mean())
            iterates.append({"bay_per_h": bay, "lost_per_h": prices.lost_per_h, "mean": mean})
            if best is None or mean > best[0]:
                best = (mean, prices, classes, per_episode)
    assert best is not None
    return Relaxation(
        prices=best[1],
        classes=best[2],
        per_episode=[float(v) for v in best[3]],
        iterates=iterates,
        n_classes=n_classes,
        seconds=time.perf_counter() - t0,
    )


def relaxation_on(env_kwargs: dict[str, Any] | None, seeds: list[int], **kw: Any) -> Relaxation:
    """:func:`relaxation` of the fleet env with ``env_kwargs``."""
    return relaxation(
        FleetConfig.from_kwargs(env_kwargs, "fleet", "hislo/FleetMaintenance-v0"), seeds, **kw
    )


def gaps_to_estimate(
    per_episode: dict[str, list[dict[str, Any]]], estimate: list[float]
) -> dict[str, dict[str, Any]]:
    """Each policy's paired gap to the relaxation estimate on the same episodes: the mean of
    its episode costs minus the estimate's, its 95 % interval, and the mean relative to the
    estimate's (an estimate, not a bound: the gap is not certified).

    :param per_episode: an evaluation report's ``per_episode`` (each episode's ``total_cost``).
    :param estimate: the estimate per episode, in the same order.
    """
    from hislo.agents.paired import ci95

    est = np.asarray(estimate, dtype=np.float64)
    gaps = {}
    for name, eps in per_episode.items():
        d = np.array([e["total_cost"] for e in eps]) - est
        gaps[name] = {
            "mean_gap": float(d.mean()),
            "ci95": ci95(d),
            "relative": float(d.mean() / est.mean()),
        }
    return gaps
