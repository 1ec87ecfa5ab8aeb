"""Baseline policies of the fleet (``hislo/FleetMaintenance-v0``), reading only the observation.

A fleet observation is each truck's block (its single-env observation, then its workshop
entries) followed by the fleet's entries (:mod:`hislo.envs.fleet_core`); a fleet action is each
truck's ``(choice, priority)``. :class:`TruckwisePolicy` lifts a single-truck policy to the
fleet with a rule for the priorities; :class:`StaggeredSchedule` is the planner's habit.
"""

from __future__ import annotations

from collections.abc import Callable
from typing import Any

import numpy as np

from hislo.agents.baselines import fixed_sm_40
from hislo.agents.policy import BatchPolicy, MaintenancePolicy
from hislo.envs.config import FleetConfig
from hislo.envs.fleet_core import FLEET_OBSERVATION, WORKSHOP_OBSERVATION
from hislo.envs.observation import Obs, observation_size
from hislo.sims.ageing.process import Maintenance

Priority = Callable[[np.ndarray, np.ndarray, np.ndarray], np.ndarray]
"""``(truck observations (m, size), their choices (m,), fleet index of each (m,)) -> level``."""


class FleetLayout:
    """Where each truck's entries lie in a fleet observation (from the fleet's config)."""

    def __init__(self, config: FleetConfig) -> None:
        self.n_trucks = config.n_trucks
        self.n_priorities = config.n_priorities
        self.truck_size = observation_size(
            config.observe_pi, config.observe_trend, config.observe_season
        )
        self.block = self.truck_size + len(WORKSHOP_OBSERVATION)
        self.n_fleet_entries = len(FLEET_OBSERVATION)
        self.horizon_h = config.horizon_h
        self.decision_hours = config.decision_hours
        self.start_age_max_h = config.start_age_max_h

    def trucks(self, observations: np.ndarray) -> np.ndarray:
        """Every truck's single-env observation, ``(fleets * n_trucks, truck_size)``."""
        obs = np.asarray(observations)
        blocks = obs[:, : self.n_trucks * self.block].reshape(len(obs), self.n_trucks, self.block)
        return blocks[:, :, : self.truck_size].reshape(-1, self.truck_size)

    def away(self, observations: np.ndarray) -> np.ndarray:
        """Whether each truck is queued or in a bay, ``(fleets * n_trucks,)``."""
        obs = np.asarray(observations)
        blocks = obs[:, : self.n_trucks * self.block].reshape(len(obs), self.n_trucks, self.block)
        return (blocks[:, :, self.truck_size : self.truck_size + 2] > 0.5).any(axis=2).reshape(-1)

    def shift(self, observations: np.ndarray) -> np.ndarray:
        """Each fleet's shift index (its working hours so far over the decision hours)."""
        t = np.asarray(observations)[:, -1].astype(np.float64) * self.horizon_h
        return np.rint(t / self.decision_hours).astype(np.int64)

    def actions(self, choice: np.ndarray, priority: np.ndarray, fleets: int) -> np.ndarray:
        """``(fleets, 2 * n_trucks)``: each truck's choice and priority, interleaved."""
        a = np.stack([choice, priority], axis=1).reshape(fleets, -1)
        return a.astype(np.int64)


def first_come(truck_obs: np.ndarray, choice: np.ndarray, fleet: np.ndarray) -> np.ndarray:
    """Every request at the lowest level: the queue serves them first come, first served."""
    return np.zeros(len(choice), dtype=np.int64)


class TruckwisePolicy(BatchPolicy):
    """Each truck's action from a single-truck policy on its own observation, its request's
    priority from a rule (default: first come, first served).

    :param name: label in reports.
    :param truck_policy: a policy of ``hislo/StrutMaintenance-v0`` (a memory, if it has one,
        kept for every truck of every fleet).
    :param layout: the fleet's layout.
    :param priority: the rule for the priority levels.
    """

    def __init__(
        self,
        name: str,
        truck_policy: MaintenancePolicy,
        layout: FleetLayout,
        priority: Priority = first_come,
    ) -> None:
        super().__init__(name)
        self.truck_policy = truck_policy
        self.layout = layout
        self.priority = priority

    def act(
        self, observations: np.ndarray, state: Any, episode_start: np.ndarray | None
    ) -> tuple[np.ndarray, Any]:
        fleets = len(observations)
        trucks = self.layout.trucks(observations)
        starts = None
        if episode_start is not None:
            starts = np.repeat(np.asarray(episode_start, dtype=bool), self.layout.n_trucks)
        choice, memory = self.truck_policy.predict(trucks, state, starts, deterministic=True)
        choice = np.asarray(choice, dtype=np.int64).reshape(-1)
        fleet = np.repeat(np.arange(fleets), self.layout.n_trucks)
        level = self.priority(trucks, choice, fleet)
        return self.layout.actions(choice, level, fleets), memory


class StaggeredSchedule(BatchPolicy):
    """The planner's habit: each truck's SM every ``sm_interval_h`` working hours of the fleet
    clock, the trucks' SMs spread evenly over the shifts; CM at a pending shock; no rebuild but
    a failure's (first come, first served).

    :param name: label in reports.
    :param layout: the fleet's layout.
    :param sm_interval_h: working hours between a truck's SMs.
    """

    def __init__(self, name: str, layout: FleetLayout, sm_interval_h: int = 40) -> None:
        super().__init__(name)
        self.layout = layout
        self.period = max(1, round(sm_interval_h / layout.decision_hours))
        # Truck i's slot: spread over the period's shifts, as evenly as the counts allow.
        self.slot = (np.arange(layout.n_trucks) * self.period) // layout.n_trucks

    def act(
        self, observations: np.ndarray, state: Any, episode_start: np.ndarray | None
    ) -> tuple[np.ndarray, None]:
        fleets = len(observations)
        trucks = self.layout.trucks(observations)
        shift = np.repeat(self.layout.shift(observations), self.layout.n_trucks)
        due = (shift % self.period) == np.tile(self.slot, fleets)
        choice = np.where(due, int(Maintenance.SM), int(Maintenance.OPERATE))
        pending = trucks[:, Obs.PENDING_SHOCKS] > 0
        choice = np.where(pending, int(Maintenance.CM), choice)
        zeros = np.zeros(len(choice), dtype=np.int64)
        return self.layout.actions(choice, zeros, fleets), None


# -- registry factories (:mod:`hislo.agents.policies`) ------------------------------------------
def _layout(env_kwargs: dict[str, Any]) -> FleetLayout:
    return FleetLayout(FleetConfig.from_kwargs(env_kwargs, "fleet", "hislo/FleetMaintenance-v0"))


def fleet_fixed_sm_40_for(env_id: str, env_kwargs: dict[str, Any]) -> TruckwisePolicy:
    """fixed-sm-40 on every truck, first come first served."""
    return TruckwisePolicy("fixed-sm-40", fixed_sm_40(), _layout(env_kwargs))


def staggered_fixed_for(env_id: str, env_kwargs: dict[str, Any]) -> StaggeredSchedule:
    """:class:`StaggeredSchedule` at 40 hours."""
    return StaggeredSchedule("staggered-fixed", _layout(env_kwargs))


__all__ = [
    "FleetLayout",
    "StaggeredSchedule",
    "TruckwisePolicy",
    "first_come",
    "fleet_fixed_sm_40_for",
    "staggered_fixed_for",
]
