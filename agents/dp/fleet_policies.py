"""Fleet policies on the priced per-truck DP (:mod:`.fleet`): each truck's action from its
class's solution, the bays by a rule.

The state of each truck is estimated from its own observation as the certainty-equivalent
policy estimates it (:class:`~hislo.agents.dp.policies.CertaintyEquivalentPolicy`), or read
from the true state (``true_state=True``, a reference: it needs the core it acts in). Three
rules for the workshop:

- ``first-come``: each truck asks for its DP action, the queue first come, first served;
- ``urgency``: the same requests, a request's priority by its urgency (the DP's value gap between
  servicing now and waiting, ``Q(operate) - min Q(service)``);
- ``index``: the Lagrangian index policy: the bays go first to the requests whose service gains
  most per bay-hour it holds on the priced problem (the same gap at the relaxation's prices, over
  the job's bay-hours): the largest, as many as the workshop has bays, at the top level, the rest
  first come, first served.
"""

from __future__ import annotations

import functools
from typing import Any, Literal

import numpy as np

from hislo.agents.dp.fleet import FleetTruckSolution, Prices, cached_classes, class_width
from hislo.agents.dp.policies import Belief, CertaintyEquivalentPolicy
from hislo.agents.dp.problem import dp_loss_per_truck
from hislo.agents.fleet_baselines import FleetLayout
from hislo.agents.policy import BatchPolicy
from hislo.envs.config import FleetConfig
from hislo.sims.ageing.process import STRUT_LIFE_H, Maintenance

Rule = Literal["first-come", "urgency", "index"]
RULES: tuple[str, ...] = ("first-come", "urgency", "index")


class FleetDPPolicy(BatchPolicy):
    """Each truck's priced DP action, the workshop by ``rule`` (see the module docstring).

    :param name: label in reports.
    :param classes: the priced problem per age class (``solve_classes``), in age order.
    :param layout: the fleet's layout.
    :param rule: ``first-come``, ``urgency`` or ``index``.
    :param max_pending_shocks: the observation's pending-shock scale.
    :param rms_noise_m_s2: the seat sensor's noise (the estimate weighs readings by it).
    :param n_bays: the workshop's bays (the index rule puts that many requests first).
    :param true_state: read each truck's true state from the core (:meth:`attach`).
    """

    def __init__(
        self,
        name: str,
        classes: list[FleetTruckSolution],
        layout: FleetLayout,
        rule: Rule,
        max_pending_shocks: float,
        rms_noise_m_s2: float,
        n_bays: int,
        true_state: bool = False,
    ) -> None:
        super().__init__(name)
        if rule not in RULES:
            raise ValueError(f"`rule` must be one of {', '.join(RULES)}, got {rule!r}")
        self.classes = classes
        self.layout = layout
        self.rule = rule
        self.n_bays = n_bays
        self.true_state = true_state
        # The estimate reads a solution's model and grid only: any class's serves.
        self.estimator = CertaintyEquivalentPolicy(
            classes[0],
            max_pending_shocks,
            name,
            rms_noise_m_s2=max(rms_noise_m_s2, 1e-9),
            observation_horizon_h=STRUT_LIFE_H,
        )
        self._width = class_width(layout, len(classes))
        c = classes[0].problem.costs
        # Bay-hours of each action's job (operate: 1, never divided by as it never asks).
        self.job_bay_h = np.array([1.0, c.downtime_h_sm, c.downtime_h_cm, c.downtime_h_rebuild])
        self._core: Any = None
        self._rows: np.ndarray | None = None
        self.needs_state = true_state

    def attach(self, core: Any, rows: np.ndarray) -> None:
        """The core this (true-state) policy acts in, and its trucks' rows there."""
        self._core, self._rows = core, np.asarray(rows)

    def _states(
        self, trucks: np.ndarray, memory: Belief | None, starts: np.ndarray | None
    ) -> tuple[tuple[np.ndarray, ...], Belief | None]:
        """Each truck's (age h, L, hours since SM, oldest and second pending shock in shifts)."""
        if not self.true_state:
            return self.estimator.estimate(trucks, memory, starts)
        assert self._core is not None and self._rows is not None, "attach() the core first"
        state = self._core.sim.state
        rows = self._rows
        h = self.layout.decision_hours
        ages = np.sort(state.shock_age_h[rows].reshape(len(rows), -1), axis=1)[:, ::-1]
        oldest = np.where(ages[:, 0] >= 0, ages[:, 0] // h, -1)
        second = np.full(len(rows), -1, dtype=np.int64)
        if ages.shape[1] > 1:
            second = np.where(ages[:, 1] >= 0, ages[:, 1] // h, -1)
        loss = dp_loss_per_truck(state, rows)
        return (state.age_h[rows], loss, state.hours_since_sm[rows], oldest, second), None

    def act(
        self, observations: np.ndarray, state: Any, episode_start: np.ndarray | None
    ) -> tuple[np.ndarray, Any]:
        fleets = len(observations)
        n = self.layout.n_trucks
        trucks = self.layout.trucks(observations).astype(np.float64)
        starts = None
        if episode_start is not None:
            starts = np.repeat(np.asarray(episode_start, dtype=bool), n)
        (age_h, loss, since_sm, oldest, second), memory = self._states(trucks, state, starts)
        shift = np.repeat(self.layout.shift(observations), n)
        fleet_h = shift * self.layout.decision_hours
        start_age = np.maximum(np.asarray(age_h, dtype=np.float64) - fleet_h, 0.0)
        klass = np.minimum((start_age // self._width).astype(np.int64), len(self.classes) - 1)
        q = np.empty((len(trucks), 4))
        for k, sol in enumerate(self.classes):
            rows = np.flatnonzero(klass == k)
            steps = np.minimum(shift[rows], sol.n_steps - 1)
            for t in np.unique(steps):
                sub = rows[steps == t]
                nodes = sol.nodes_of(loss[sub], since_sm[sub], oldest[sub], second[sub])
                q[sub] = sol.action_costs(int(t), nodes)
        pending = np.asarray(oldest) >= 0
        q[~pending, int(Maintenance.CM)] = np.inf  # CM with nothing pending: an SM's job dearer
        choice = np.argmin(q, axis=1).astype(np.int64)
        gain = q[:, int(Maintenance.OPERATE)] - np.min(q[:, 1:], axis=1)
        away = self.layout.away(observations)
        choice, level = self._workshop(choice, gain, away, observations, fleets)
        return self.layout.actions(choice, level, fleets), memory

    def _workshop(
        self,
        choice: np.ndarray,
        gain: np.ndarray,
        away: np.ndarray,
        observations: np.ndarray,
        fleets: int,
    ) -> tuple[np.ndarray, np.ndarray]:
        """The rule's requests and their priority levels."""
        n, top = self.layout.n_trucks, self.layout.n_priorities - 1
        level = np.zeros(len(choice), dtype=np.int64)
        if self.rule == "first-come":
            return choice, level
        asks = (choice != int(Maintenance.OPERATE)) & ~away
        if self.rule == "index":
            # Bays to the requests whose priced service gains most per bay-hour it holds (the
            # c-mu rule: a 2-hour SM ahead of a 12-hour CM of equal gain), as many as the
            # workshop has bays, at the top level; the rest first come, first served.
            rate = gain / self.job_bay_h[choice]
            for f in range(fleets):
                rows = np.arange(f * n, (f + 1) * n)
                mine = rows[asks[rows]]
                ranked = mine[np.argsort(-rate[mine], kind="stable")]
                level[ranked[: self.n_bays]] = top
            return choice, level
        # urgency: the most urgent half of a fleet's requests at the top level
        for f in range(fleets):
            rows = np.arange(f * n, (f + 1) * n)
            mine = rows[asks[rows]]
            if len(mine):
                cut = np.median(gain[mine])
                level[mine[gain[mine] >= cut]] = top
        return choice, level


# -- registry factories (:mod:`hislo.agents.policies`) ------------------------------------------
RELAXATION_SEEDS = tuple(range(300_000, 300_006))
"""The episodes whose relaxation prices the index policy (none of the evaluation's)."""


@functools.lru_cache(maxsize=4)
def _index_prices(config_json: str) -> Prices:
    from hislo.agents.dp.fleet_relaxation import relaxation

    return relaxation(FleetConfig.model_validate_json(config_json), list(RELAXATION_SEEDS)).prices


def _policy(
    env_kwargs: dict[str, Any], name: str, rule: Rule, priced: bool, true_state: bool = False
) -> FleetDPPolicy:
    config = FleetConfig.from_kwargs(env_kwargs, "fleet", "hislo/FleetMaintenance-v0")
    key = config.model_dump_json()
    prices = _index_prices(key) if priced else Prices()
    classes = cached_classes(key, prices.bay_per_h, prices.lost_per_h)
    return FleetDPPolicy(
        name,
        classes,
        FleetLayout(config),
        rule,
        config.ageing.max_pending_shocks,
        config.rms_noise_m_s2,
        config.n_bays,
        true_state=true_state,
    )


def fleet_ce_for(env_id: str, env_kwargs: dict[str, Any]) -> FleetDPPolicy:
    """Each truck's certainty-equivalent action (its priced DP at zero prices), first come
    first served."""
    return _policy(env_kwargs, "certainty-equivalent", "first-come", priced=False)


def fleet_ce_urgency_for(env_id: str, env_kwargs: dict[str, Any]) -> FleetDPPolicy:
    """The same, each request's priority by its urgency."""
    return _policy(env_kwargs, "certainty-equivalent-urgency", "urgency", priced=False)


def lagrangian_index_for(env_id: str, env_kwargs: dict[str, Any]) -> FleetDPPolicy:
    """The Lagrangian index policy at the relaxation's prices (on :data:`RELAXATION_SEEDS`),
    each truck's state estimated from its observation."""
    return _policy(env_kwargs, "lagrangian-index", "index", priced=True)


def lagrangian_index_true_state_for(env_id: str, env_kwargs: dict[str, Any]) -> FleetDPPolicy:
    """The same on each truck's true state (a reference, not an observation policy)."""
    return _policy(env_kwargs, "lagrangian-index-true-state", "index", priced=True, true_state=True)
