"""One fleet truck's priced problem: the per-shift DP with physical downtime and prices.

A truck of ``hislo/FleetMaintenance-v0`` on its own, with the two couplings of the fleet
replaced by prices (the weakly coupled relaxation, ``docs/fleet.md``): a bay-hour costs
``bay_per_h`` (instead of waiting for a free bay) and every working hour the truck does not
haul costs ``lost_per_h`` (its share of the production plan's shortfall) besides the downtime
cost. What differs from the single truck's DP (:mod:`.shift`, whose states, shocks and stages
it reuses):

- a job holds the truck for its downtime hours of bay time, at once (no queue): ``idle`` whole
  shifts without working, ageing or shocks, then ``worked`` hours of the shift it comes back in
  (as :func:`hislo.sims.workshop.run_shift` counts them with a free bay);
- a failure costs ``failure_cost`` and a rebuild at the next decision, and the truck goes on;
- the episode is the fleet's (``horizon_h``), and the truck's age at its start ``age_offset_h``
  moves the virtual age (a class of trucks of about that age shares one solution).

It is a DP on the discretised model, so its value is an estimate (not a bound) of the priced
truck's optimum; its policy is a heuristic.
"""

from __future__ import annotations

import functools
import time
from dataclasses import dataclass, field
from typing import Any

import numpy as np

from hislo.agents.dp.problem import FORBIDDEN, DPGrid, StrutProblem, peak_rss_mb
from hislo.agents.dp.shift import (
    ShiftStates,
    ShockTransitions,
    StageOperator,
    decision_stage,
    shock_transitions,
    work_stage,
)
from hislo.sims.ageing.process import Maintenance
from hislo.sims.workshop import bay_hours_per_shift

ACTIONS = (Maintenance.OPERATE, Maintenance.SM, Maintenance.CM, Maintenance.REBUILD)


@dataclass(frozen=True)
class Prices:
    """The fleet's couplings as prices.

    :param bay_per_h: $ per bay-hour of a job.
    :param lost_per_h: $ per working hour the truck does not haul (the plan's price).
    """

    bay_per_h: float = 0.0
    lost_per_h: float = 0.0


@dataclass(frozen=True)
class Job:
    """What one action does to the truck's shifts (a free bay at the shift's start)."""

    bay_h: float
    idle: int
    """Whole shifts without working before the one it comes back in."""
    worked: int
    """Working hours of the shift it comes back in."""
    lost_h: int
    """Working hours it does not haul in all."""


def job_of(bay_h: float, working_hours: int, workshop_hours_per_day: float) -> Job:
    """The shifts a job of ``bay_h`` bay-hours takes from a truck with a free bay."""
    capacity = float(bay_hours_per_shift(working_hours, workshop_hours_per_day))
    left, idle = float(bay_h), 0
    while left >= capacity - 1e-9 and left > 0:
        left -= capacity
        idle += 1
    left = max(left, 0.0)
    worked = int(np.floor((capacity - left) / capacity * working_hours + 1e-9))
    if bay_h == 0:
        worked = working_hours
    return Job(float(bay_h), idle, worked, idle * working_hours + working_hours - worked)


@dataclass
class FleetTruckSolution:
    """The solved priced problem of one age class."""

    problem: StrutProblem
    grid: DPGrid
    states: ShiftStates
    prices: Prices
    age_offset_h: float
    jobs: tuple[Job, ...]
    action_price: np.ndarray
    """(4,) $ of each action: its money, lost hours (downtime cost and price) and bay hours."""
    decision: StageOperator
    works: dict[tuple[int, int], tuple[StageOperator, np.ndarray]] = field(repr=False)
    """(block, hours) -> the work stage and its failure probabilities."""
    block_of_step: np.ndarray = field(repr=False)
    value: np.ndarray = field(repr=False)
    """(steps + 1, states) float32 expected cost to the horizon at each decision."""
    rebuild_value: np.ndarray = field(repr=False)
    """(steps + 1,) the cost to the horizon of a rebuild decided at each step."""
    policy: np.ndarray = field(repr=False)
    """(steps, states) the DP's action."""
    wall_s: float = 0.0
    memory_mb: float = 0.0

    @property
    def n_steps(self) -> int:
        return len(self.policy)

    @property
    def decision_hours(self) -> int:
        return self.states.h

    def hours_of_step(self, t: int) -> int:
        """Working hours of step ``t`` (the last may be shorter)."""
        return int(min(self.states.h, self.problem.horizon_h - t * self.states.h))

    def work_value(self, t: int, hours: int, post: np.ndarray) -> np.ndarray:
        """The cost to the horizon of ``hours`` working hours at step ``t`` from post-decision
        states ``post`` (flat indices): exposure, then the next decision's value, or a
        failure's cost and forced rebuild."""
        if hours <= 0:
            return self.value[t + 1][post].astype(np.float64)
        op, p_fail = self.works[(int(self.block_of_step[t]), hours)]
        v = self.value[t + 1].astype(np.float64)
        failed = self.problem.costs.failure_cost + self.rebuild_value[t + 1]
        cost = op.cost[post] + np.einsum("sk,sk->s", op.weight[post], v[op.index[post]])
        return cost + p_fail[post] * failed

    def action_costs(self, t: int, nodes: np.ndarray) -> np.ndarray:
        """Each action's expected cost to the horizon, ``(len(nodes), 4)``, at step ``t`` and
        flat states ``nodes`` (``inf`` where the DP forbids an action)."""
        dec = self.decision
        out = np.empty((len(nodes), len(ACTIONS)))
        for a, job in enumerate(self.jobs):
            done = t + job.idle
            if a == int(Maintenance.REBUILD):
                out[:, a] = self.rebuild_value[t]
                continue
            base = np.full(len(nodes), self.action_price[a])
            if done < self.n_steps:
                hours = job.worked if job.idle else min(job.worked, self.hours_of_step(done))
                idx = dec.index[a, nodes]
                w = dec.weight[a, nodes]
                later = self.work_value(done, hours, idx.reshape(-1)).reshape(idx.shape)
                base = base + (w * later).sum(axis=1)
            out[:, a] = np.where(dec.cost[a, nodes] >= FORBIDDEN, np.inf, base)
        return out

    def nodes_of(
        self,
        loss: np.ndarray,
        hours_since_sm_h: np.ndarray,
        oldest_shifts: np.ndarray,
        second_shifts: np.ndarray,
    ) -> np.ndarray:
        """The flat state of each truck's (loss ``L``, hours since SM, pending shocks' ages in
        shifts; -1: none), the loss at the node at or above it (the safe side of the floor)."""
        s = self.states
        i = np.minimum(np.searchsorted(s.L, loss), s.nL - 1)
        tau = np.minimum(np.asarray(hours_since_sm_h, dtype=np.int64) // s.h, s.n_tau - 1)
        oldest = np.minimum(oldest_shifts, s.k_max)
        second = np.minimum(second_shifts, s.k_max)
        lookup = np.zeros((s.k_max + 2, s.k_max + 2), dtype=np.int64)
        for j, (k1, k2) in enumerate(s.pend):
            lookup[k1 + 1, k2 + 1] = j
        return s.flat(i, tau, lookup[oldest + 1, second + 1])


def _action_prices(problem: StrutProblem, jobs: tuple[Job, ...], prices: Prices) -> np.ndarray:
    c = problem.costs
    money = np.array([0.0, c.cost_sm, c.cost_cm, c.cost_rebuild])
    lost = np.array([j.lost_h for j in jobs], dtype=np.float64)
    bay = np.array([j.bay_h for j in jobs])
    return money + lost * (c.downtime_cost_per_h + prices.lost_per_h) + bay * prices.bay_per_h


def _work_stages(
    problem: StrutProblem,
    states: ShiftStates,
    shocks: ShockTransitions,
    hours_needed: set[int],
    age_offset_h: float,
    block_h: int,
) -> tuple[dict[tuple[int, int], tuple[StageOperator, np.ndarray]], np.ndarray]:
    """Work stages per block of steps (the virtual age held over each) and per hours needed."""
    n_steps = states.n_steps
    block_steps = max(block_h // states.h, 1)
    block_of_step = np.arange(n_steps) // block_steps
    works: dict[tuple[int, int], tuple[StageOperator, np.ndarray]] = {}
    for b in range(int(block_of_step.max()) + 1):
        mid = (b * block_steps + min((b + 1) * block_steps, n_steps) - 1) / 2 * states.h
        for hours in sorted(hours_needed):
            if hours > 0:
                works[(b, hours)] = work_stage(
                    problem, states, shocks, age_offset_h + mid, hours, shock_hours=hours
                )
    return works, block_of_step


def solve_fleet_truck(
    problem: StrutProblem,
    decision_hours: int,
    grid: DPGrid,
    prices: Prices,
    age_offset_h: float,
    workshop_hours_per_day: float,
) -> FleetTruckSolution:
    """Backward induction for one fleet truck (see the module docstring).

    :param problem: the truck's model, with the fleet's horizon (:meth:`StrutProblem.from_sim`).
    :param decision_hours: working hours per step.
    :param grid: the resolution.
    :param prices: the fleet's couplings as prices.
    :param age_offset_h: the truck's age at the episode's start.
    :param workshop_hours_per_day: the workshop's hours a day (a job's bay time in shifts).
    """
    t0 = time.perf_counter()
    states = ShiftStates(problem, decision_hours, grid)
    shocks = shock_transitions(problem, states)
    decision = decision_stage(problem, states, shocks, grid.n_ccm_nodes)
    c = problem.costs
    jobs = tuple(
        job_of(b, states.h, workshop_hours_per_day)
        for b in (0.0, c.downtime_h_sm, c.downtime_h_cm, c.downtime_h_rebuild)
    )
    last = problem.horizon_h - (states.n_steps - 1) * states.h
    needed = {j.worked for j in jobs} | {last}
    works, block_of_step = _work_stages(problem, states, shocks, needed, age_offset_h, grid.block_h)
    price = _action_prices(problem, jobs, prices)
    n, m = states.n_steps, states.n_states
    fresh = int(states.flat(np.array(0), np.array(0), np.array(states.pidx[(-1, -1)])))
    sol = FleetTruckSolution(
        problem=problem,
        grid=grid,
        states=states,
        prices=prices,
        age_offset_h=age_offset_h,
        jobs=jobs,
        action_price=price,
        decision=decision,
        works=works,
        block_of_step=block_of_step,
        value=np.zeros((n + 1, m), dtype=np.float32),
        rebuild_value=np.zeros(n + 1),
        policy=np.zeros((n, m), dtype=np.int8),
    )
    rebuild = jobs[int(Maintenance.REBUILD)]
    every = np.arange(m)
    cache: dict[tuple[int, int], np.ndarray] = {}  # (step, hours) -> its work value, every state
    longest = max(j.idle for j in jobs)
    for t in range(n - 1, -1, -1):
        done = t + rebuild.idle
        sol.rebuild_value[t] = price[int(Maintenance.REBUILD)] + (
            float(sol.work_value(done, rebuild.worked, np.array([fresh]))[0]) if done < n else 0.0
        )
        q = _all_action_costs(sol, t, cache)
        sol.policy[t] = np.argmin(q, axis=1)
        sol.value[t] = q[every, sol.policy[t]]
        for key in [k for k in cache if k[0] > t + longest]:
            del cache[key]
    sol.wall_s = time.perf_counter() - t0
    sol.memory_mb = max((sol.value.nbytes + sol.policy.nbytes) / 2**20, peak_rss_mb())
    return sol


def _all_action_costs(
    sol: FleetTruckSolution, t: int, cache: dict[tuple[int, int], np.ndarray]
) -> np.ndarray:
    """:meth:`FleetTruckSolution.action_costs` at every state of step ``t``, each work value
    computed once for all states (``cache``: those of the steps ahead)."""
    dec, n = sol.decision, sol.n_steps
    m = sol.states.n_states
    out = np.empty((m, len(ACTIONS)))
    for a, job in enumerate(sol.jobs):
        if a == int(Maintenance.REBUILD):
            out[:, a] = sol.rebuild_value[t]
            continue
        done = t + job.idle
        base = np.full(m, sol.action_price[a])
        if done < n:
            hours = job.worked if job.idle else min(job.worked, sol.hours_of_step(done))
            if (done, hours) not in cache:
                cache[(done, hours)] = sol.work_value(done, hours, np.arange(m))
            later = cache[(done, hours)][dec.index[a]]
            base = base + np.einsum("sk,sk->s", dec.weight[a], later)
        out[:, a] = np.where(dec.cost[a] >= FORBIDDEN, np.inf, base)
    return out


def class_width(config: Any, n_classes: int) -> float:
    """Working hours of start age each age class covers (the classes split 0..start_age_max_h)."""
    return (config.start_age_max_h + 1) / n_classes


def fleet_truck_problem(core: Any) -> StrutProblem:
    """A fleet core's truck model with the fleet's horizon."""
    problem = StrutProblem.from_sim(core.sim, core.trucks.config, horizon_h=core.config.horizon_h)
    problem.check_effects("the fleet's per-truck DP")
    return problem


def solve_classes(
    core: Any, prices: Prices, n_classes: int = 4, grid: DPGrid | None = None
) -> list[FleetTruckSolution]:
    """The priced problem of ``n_classes`` age classes spread over the fleet's start ages (each
    solved at its class's middle age)."""
    config = core.config
    problem = fleet_truck_problem(core)
    width = class_width(config, n_classes)
    return [
        solve_fleet_truck(
            problem,
            config.decision_hours,
            grid or DPGrid(),
            prices,
            (k + 0.5) * width,
            config.workshop_hours_per_day,
        )
        for k in range(n_classes)
    ]


def cached_classes(
    config_json: str, bay_per_h: float, lost_per_h: float, n_classes: int = 4
) -> list[FleetTruckSolution]:
    """:func:`solve_classes` of a fleet config (as JSON), kept: the relaxation's price iterates,
    the policies at the chosen prices and the fleet's other shapes (a truck's problem knows
    nothing of the fleet's size, bays or plan) share them (about 180 MB a class)."""
    from hislo.envs.config import FleetConfig

    config = FleetConfig.model_validate_json(config_json)
    # A truck's own problem: the fleet's size, bays, plan and priorities set to one value.
    own = config.model_copy(
        update={"n_trucks": 1, "n_bays": 1, "trucks_required": 0, "n_priorities": 1}
    ).model_dump_json()
    return _classes_of(own, bay_per_h, lost_per_h, n_classes)


@functools.lru_cache(maxsize=8)
def _classes_of(
    own_json: str, bay_per_h: float, lost_per_h: float, n_classes: int
) -> list[FleetTruckSolution]:
    from hislo.envs.config import FleetConfig
    from hislo.envs.fleet_core import FleetCore

    core = FleetCore(1, FleetConfig.model_validate_json(own_json))
    return solve_classes(core, Prices(bay_per_h, lost_per_h), n_classes)


__all__ = [
    "FleetTruckSolution",
    "Job",
    "Prices",
    "cached_classes",
    "class_width",
    "fleet_truck_problem",
    "job_of",
    "solve_classes",
    "solve_fleet_truck",
]
