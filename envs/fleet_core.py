"""The fleet's decision logic, batched over fleets (no gymnasium): trucks sharing a workshop.

One :class:`FleetCore` steps ``n_fleets`` fleets of ``n_trucks`` trucks at once. Each truck is
a truck of the per-shift env (:class:`~hislo.envs.core.StrutMaintenanceCore`: its ageing,
strut model, physics, observation and action money), and what couples a fleet's trucks sits
between their shifts and their price: the workshop (:mod:`hislo.sims.workshop`) decides who is
in a bay and how many working hours each truck hauls, and the production plan prices the
truck-hours below it. Fleet ``k`` of a core reset with seed ``s`` is the fleet env reset with
seed ``s + k``, bit for bit.
"""

from __future__ import annotations

import functools
from collections.abc import Sequence
from typing import Any

import numpy as np
from gymnasium.utils import seeding

from hislo.envs.config import FleetConfig
from hislo.envs.core import StrutMaintenanceCore
from hislo.envs.reward import FINISH_ROWS, finish_epoch
from hislo.sims.ageing.process import HOURS_PER_DAY, Maintenance
from hislo.sims.maintenance import MAINTENANCE_LABELS, StepTotals
from hislo.sims.workshop import IN_BAY, QUEUED, WORKING, bay_hours_per_shift, run_shift

WORKSHOP_OBSERVATION: tuple[tuple[str, str, str], ...] = (
    ("waiting in the queue for a bay", "-", "0 or 1"),
    ("in a bay", "-", "0 or 1"),
    ("bay hours its job still needs", "h", "/ 48"),
)
"""(meaning, unit, scale) of the entries after each truck's own observation."""
FLEET_OBSERVATION: tuple[tuple[str, str, str], ...] = (
    ("bays busy", "-", "/ n_bays"),
    ("trucks waiting for a bay", "-", "/ n_trucks"),
    ("trucks hauling in the last working hour", "-", "/ n_trucks"),
    ("the production plan, trucks hauling", "-", "/ n_trucks"),
    ("the episode's working hours so far", "h", "/ horizon_h"),
)
"""(meaning, unit, scale) of the fleet's entries, after every truck's."""
JOB_SCALE_H = 48.0
"""Bay hours left are seen up to a rebuild's."""

FLEET_INFO_KEYS: tuple[str, ...] = (
    "reward_exposure",
    "reward_cost",
    *(f"cost_{label}" for label in MAINTENANCE_LABELS.values()),
    "cost_downtime",
    "cost_failure",
    "cost_shortfall",
    "cost_queueing",
    "exposure",
    "rms",
    "hours",
    "lost_h",
    "shortfall_h",
    "wait_bay_h",
    "busy_bay_h",
    "utilisation",
    *(f"n_{label}" for label in MAINTENANCE_LABELS.values()),
    "failures",
    "requests_ignored",
    "hauling",
    "pi_mean",
    "pi_min",
)
"""Every key of a fleet step's ``info`` (one number per fleet)."""
_FORCED_KEY = -(2**62)
"""Queue key of a failed truck's rebuild: ahead of every request."""


@functools.lru_cache(maxsize=16)
def _measured_plan(config_json: str) -> int:
    """The mean number of trucks hauling under fixed-sm-40 (first come first served), rounded
    down: the default production plan of a fleet's shape (two fleets, one episode)."""
    config = FleetConfig.model_validate_json(config_json)
    core = FleetCore(2, config.model_copy(update={"trucks_required": 0}))
    core.reset(np.arange(2), seed=9_999)
    hauled = steps = 0.0
    while True:
        *_, truncated, info = core.step(core.fixed_sm_40_actions())
        hauled += float(info["hauling"].sum())
        steps += 2
        if truncated.all():
            break
    return int(np.floor(hauled / steps))


class FleetCore:
    """``n_fleets`` fleets of one fleet config, stepped together.

    :param n_fleets: number of fleets.
    :param config: the fleet's settings (:class:`~hislo.envs.config.FleetConfig`).
    """

    def __init__(self, n_fleets: int, config: FleetConfig) -> None:
        self.config = config
        self.n_fleets = int(n_fleets)
        self.n_trucks = config.n_trucks
        self.n = self.n_fleets * self.n_trucks
        self.trucks = StrutMaintenanceCore(self.n, config.truck_config())
        self.sim = self.trucks.sim
        self.working_h = config.decision_hours
        self.status = np.zeros(self.n, dtype=np.int64)
        self.job_left_h = np.zeros(self.n)
        self.job_action = np.zeros(self.n, dtype=np.int64)
        self.queue_key = np.zeros(self.n, dtype=np.int64)
        self.bay_truck = np.full((self.n_fleets, config.n_bays), -1, dtype=np.int64)
        self.forced = np.zeros(self.n, dtype=bool)
        self.t_h = np.zeros(self.n_fleets, dtype=np.int64)
        self.last_hauling = np.zeros(self.n_fleets, dtype=np.int64)
        # The last shift's workshop, per truck, for reports: whose job started, after how
        # many clock bay-hours of the shift, and every truck's PI at the shift's end.
        self.last_started = np.zeros(self.n, dtype=bool)
        self.last_wait_h = np.zeros(self.n)
        self.last_pi = np.ones(self.n)
        self._seq = 0
        costs = config.costs
        self._job_bay_h = np.array(
            [0.0, costs.downtime_h_sm, costs.downtime_h_cm, costs.downtime_h_rebuild]
        )
        self.n_actions = len(Maintenance)
        self.truck_obs = self.trucks.n_obs + len(WORKSHOP_OBSERVATION)
        self.n_obs = self.n_trucks * self.truck_obs + len(FLEET_OBSERVATION)
        self._required: int | None = config.trucks_required

    def job_bay_h(self, action: int) -> float:
        """Bay-hours (clock) a job of ``action`` takes: the action's downtime hours."""
        return float(self._job_bay_h[action])

    @property
    def trucks_required(self) -> int:
        """The production plan: trucks that should haul every working hour."""
        if self._required is None:
            self._required = _measured_plan(self.config.model_dump_json())
        return self._required

    def _rows(self, fleets: np.ndarray) -> np.ndarray:
        """The truck indices of ``fleets``, fleet by fleet."""
        return (fleets[:, None] * self.n_trucks + np.arange(self.n_trucks)).reshape(-1)

    # -- fleets ----------------------------------------------------------------------------------
    def reset(
        self,
        fleets: Sequence[int] | np.ndarray,
        seed: int | Sequence[int] | None = None,
        rngs: Sequence[np.random.Generator] | None = None,
    ) -> tuple[np.ndarray, dict[str, np.ndarray]]:
        """New fleets at ``fleets``: fleet ``k`` seeded ``seed + k`` (or from ``rngs[k]``), its
        trucks at ages drawn from it, each with a generator spawned from it.

        :return: the fleets' observations and ``{"age_h"}`` of their trucks.
        """
        index = np.asarray(fleets, dtype=np.int64)
        if rngs is None:
            seeds: list[int | None]
            if seed is None or isinstance(seed, int | np.integer):
                seeds = [None if seed is None else int(seed) + int(k) for k in range(len(index))]
            else:
                seeds = list(seed)
            rngs = [seeding.np_random(s)[0] for s in seeds]
        truck_rngs: list[np.random.Generator] = []
        ages: list[int] = []
        top = self.config.start_age_max_h
        for g in rngs:
            ages += [int(a) for a in g.integers(0, top, size=self.n_trucks, endpoint=True)]
            truck_rngs += g.spawn(self.n_trucks)
        rows = self._rows(index)
        self.trucks.reset(rows, truck_rngs, np.array(ages))
        self.status[rows] = WORKING
        self.job_left_h[rows] = 0.0
        self.forced[rows] = False
        self.bay_truck[index] = -1
        self.t_h[index] = 0
        self.last_hauling[index] = self.n_trucks
        return self.observation(index), {"age_h": self.trucks.age_h[rows].reshape(len(index), -1)}

    # -- one step --------------------------------------------------------------------------------
    def check_actions(self, actions: np.ndarray | Sequence[Any]) -> tuple[np.ndarray, np.ndarray]:
        """Each truck's choice and priority level, from ``(n_fleets, n_trucks, 2)`` or the
        flat ``(n_fleets, 2 * n_trucks)`` of the MultiDiscrete space; a ``ValueError`` names
        the valid ranges."""
        a = np.asarray(actions)
        shape = (self.n_fleets, self.n_trucks, 2)
        whole = np.issubdtype(a.dtype, np.integer) or (
            np.issubdtype(a.dtype, np.floating) and bool(np.all(a % 1 == 0))
        )
        if a.size != self.n * 2 or not whole:
            raise ValueError(
                f"expected whole-number actions of shape {shape} (choice, priority per truck) "
                f"or ({self.n_fleets}, {2 * self.n_trucks}), got {a.shape} {a.dtype}"
            )
        a = a.astype(np.int64).reshape(shape)
        choice, priority = a[..., 0].reshape(-1), a[..., 1].reshape(-1)
        if choice.min() < 0 or choice.max() >= self.n_actions:
            raise ValueError(f"a truck's choice must be 0..{self.n_actions - 1}, got {choice}")
        if priority.min() < 0 or priority.max() >= self.config.n_priorities:
            raise ValueError(
                f"a truck's priority must be 0..{self.config.n_priorities - 1}, got {priority}"
            )
        return choice, priority

    def step(
        self, actions: np.ndarray | Sequence[Any]
    ) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray, dict[str, np.ndarray]]:
        """One shift of every fleet: observations, rewards, terminated (never), truncated (at
        the horizon) and info (one number per fleet for each :data:`FLEET_INFO_KEYS` entry)."""
        if self.sim.state is None:
            raise RuntimeError("step() before reset(): call reset() first")
        choice, priority = self.check_actions(actions)
        # Working hours of each fleet's shift (its last may be shorter), and of each truck's.
        hours = np.maximum(np.minimum(self.working_h, self.config.horizon_h - self.t_h), 1)
        truck_hours = np.repeat(hours, self.n_trucks)
        ignored = self._send(choice, priority)
        out = StepTotals(self.n)
        worked, wait_h, busy_h = self._run_workshop(hours, out)
        self.sim.work(worked, out, self.trucks.config.exposure_metric)
        failed = out.failed.copy()
        # Downtime is physical: every working hour a truck does not haul, queued or in a bay.
        out.downtime_h[:] = truck_hours - worked
        cost = self.sim.epoch_cost(out, self.trucks.config.horizon_h)
        self._send_failed_to_rebuild(failed)
        return self._finish(out, cost, hours, worked, wait_h, busy_h, ignored, failed)

    def _send(self, choice: np.ndarray, priority: np.ndarray) -> np.ndarray:
        """Queue the working trucks whose choice is a job (a truck away ignores its choice);
        returns, per fleet, the choices ignored."""
        working = self.status == WORKING
        sent = working & (choice != int(Maintenance.OPERATE))
        top = self.config.n_priorities - 1
        # Higher priority first, then first come (this shift: truck order).
        order = np.cumsum(sent) + self._seq
        self._seq = int(order[-1]) if len(order) else self._seq
        self.queue_key[sent] = (top - priority[sent]) * 2**40 + order[sent]
        self.job_action[sent] = choice[sent]
        self.job_left_h[sent] = self._job_bay_h[choice[sent]]
        self.status[sent] = QUEUED
        ignored = ~working & (choice != int(Maintenance.OPERATE))
        return ignored.reshape(self.n_fleets, -1).sum(axis=1)

    def _run_workshop(
        self, hours: np.ndarray, out: StepTotals
    ) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """The shift in the workshop: jobs start (their maintenance is done, their money
        charged), trucks come back; the working hours each hauls."""
        worked = np.zeros(self.n, dtype=np.int64)
        started = np.zeros(self.n, dtype=bool)
        wait_h = np.zeros(self.n)
        busy_h = np.zeros(self.n_fleets)
        run_shift(
            self.status,
            self.job_left_h,
            self.queue_key,
            self.bay_truck,
            self.n_trucks,
            bay_hours_per_shift(hours, self.config.workshop_hours_per_day).astype(np.float64),
            hours.astype(np.int64),
            worked,
            started,
            wait_h,
            busy_h,
        )
        if started.any():
            self.sim.maintain(self.job_action, out, where=started)
            self.forced[started] = False
        self.last_started, self.last_wait_h = started, wait_h
        return worked, wait_h, busy_h

    def _send_failed_to_rebuild(self, failed: np.ndarray) -> None:
        """A failed truck is recovered and rebuilt: it joins the queue ahead of every request."""
        new = failed & (self.status == WORKING)
        self.status[new] = QUEUED
        self.job_action[new] = int(Maintenance.REBUILD)
        self.job_left_h[new] = self._job_bay_h[int(Maintenance.REBUILD)]
        self.queue_key[new] = _FORCED_KEY + np.flatnonzero(new)
        self.forced[new] = True

    def _finish(
        self,
        out: StepTotals,
        cost: Any,
        hours: np.ndarray,
        worked: np.ndarray,
        wait_h: np.ndarray,
        busy_h: np.ndarray,
        ignored: np.ndarray,
        failed: np.ndarray,
    ) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray, dict[str, np.ndarray]]:
        state = self.sim.state
        assert state is not None
        values, _, _ = finish_epoch(
            cost.money,
            failed,
            cost.exposure,
            out.rms_sum,
            out.aw_sum,
            out.hours,
            out.last_rms_m_s2,
            state.age_h,
            state.loss_ageing,
            state.loss_shock,
            self.trucks.config.horizon_h,
            self.config.w_wbv,
            self.config.cost_scale,
            self.trucks.last_rms_m_s2,
        )
        terms = dict(zip(FINISH_ROWS, values, strict=True))
        per_fleet = (self.n_fleets, self.n_trucks)
        hauling = self._hauling_by_hour(worked, hours)
        counted = hauling >= 0
        shortfall_h = np.where(counted, np.maximum(self.trucks_required - hauling, 0), 0).sum(
            axis=1
        )
        cost_shortfall = self.config.shortfall_cost_per_h * shortfall_h
        reward = (
            terms["reward"].reshape(per_fleet).sum(axis=1) - cost_shortfall / self.config.cost_scale
        )
        self.t_h += hours
        self.last_hauling = hauling[np.arange(self.n_fleets), hours - 1]
        bays = self.config.n_bays * bay_hours_per_shift(hours, self.config.workshop_hours_per_day)
        info: dict[str, np.ndarray] = {
            "reward_exposure": terms["reward_exposure"].reshape(per_fleet).sum(axis=1),
            "reward_cost": terms["reward_cost"].reshape(per_fleet).sum(axis=1)
            - cost_shortfall / self.config.cost_scale,
        }
        info |= {
            f"cost_{label}": out.cost[label].reshape(per_fleet).sum(axis=1)
            for label in MAINTENANCE_LABELS.values()
        }
        info |= {
            "cost_downtime": cost.downtime.reshape(per_fleet).sum(axis=1),
            "cost_failure": cost.failure.reshape(per_fleet).sum(axis=1),
            "cost_shortfall": cost_shortfall,
            # The part of cost_downtime lost in the queue: the working hours that pass while a
            # truck waits (its clock bay-hours of waiting at the trucks' pace), at the
            # downtime price; the rest of cost_downtime is time in a bay.
            "cost_queueing": self.config.costs.downtime_cost_per_h
            * wait_h.reshape(per_fleet).sum(axis=1)
            * (HOURS_PER_DAY / self.config.workshop_hours_per_day),
            "exposure": cost.exposure.reshape(per_fleet).sum(axis=1),
            "rms": out.rms_sum.reshape(per_fleet).sum(axis=1),
            "hours": out.hours.reshape(per_fleet).sum(axis=1),
            "lost_h": (hours[:, None] - worked.reshape(per_fleet)).sum(axis=1).astype(np.float64),
            "shortfall_h": shortfall_h.astype(np.float64),
            "wait_bay_h": wait_h.reshape(per_fleet).sum(axis=1),
            "busy_bay_h": busy_h,
            "utilisation": busy_h / bays,
        }
        info |= {
            f"n_{label}": out.count[label].reshape(per_fleet).sum(axis=1)
            for label in MAINTENANCE_LABELS.values()
        }
        self.last_pi = terms["pi"]
        pi = terms["pi"].reshape(per_fleet)
        info |= {
            "failures": failed.reshape(per_fleet).sum(axis=1),
            "requests_ignored": ignored,
            "hauling": np.where(counted, hauling, 0).sum(axis=1) / hours,
            "pi_mean": pi.mean(axis=1),
            "pi_min": pi.min(axis=1),
        }
        truncated = self.t_h >= self.config.horizon_h
        terminated = np.zeros(self.n_fleets, dtype=bool)
        obs = self.observation(np.arange(self.n_fleets), terms["pi"])
        return obs, reward, terminated, truncated, info

    def _hauling_by_hour(self, worked: np.ndarray, hours: np.ndarray) -> np.ndarray:
        """Trucks hauling in each working hour of each fleet's shift, ``(n_fleets,
        max hours)`` (-1 past a fleet's shorter last shift): a truck back from the workshop
        hauls the shift's last ``worked`` hours."""
        w = worked.reshape(self.n_fleets, self.n_trucks)
        k = np.arange(int(hours.max()))
        late = hours[:, None] - 1 - k[None, :]  # hour k counts trucks with worked > hours-1-k
        counts = (w[:, :, None] > late[:, None, :]).sum(axis=1)
        return np.where(k[None, :] < hours[:, None], counts, -1)

    # -- observation -----------------------------------------------------------------------------
    def observation(self, fleets: np.ndarray, pi: np.ndarray | None = None) -> np.ndarray:
        """Observations of ``fleets``: each truck's own entries and its workshop entries, then
        the fleet's (:data:`WORKSHOP_OBSERVATION`, :data:`FLEET_OBSERVATION`)."""
        rows = self._rows(np.asarray(fleets))
        own = self.trucks.observation(rows, None if pi is None else pi[rows])
        status = self.status[rows]
        workshop = np.column_stack(
            [
                status == QUEUED,
                status == IN_BAY,
                np.minimum(self.job_left_h[rows] / JOB_SCALE_H, 1.0),
            ]
        ).astype(np.float32)
        per_truck = np.concatenate([own, workshop], axis=1).reshape(len(fleets), -1)
        k = len(fleets)
        busy = (self.bay_truck[fleets] >= 0).sum(axis=1) / self.config.n_bays
        queued = (status == QUEUED).reshape(k, -1).mean(axis=1)
        fleet = np.column_stack(
            [
                busy,
                queued,
                self.last_hauling[fleets] / self.n_trucks,
                np.full(k, self.trucks_required / self.n_trucks),
                np.minimum(self.t_h[fleets] / self.config.horizon_h, 1.0),
            ]
        ).astype(np.float32)
        return np.concatenate([per_truck, fleet], axis=1)

    def action_masks(self) -> np.ndarray:
        """Which (choice, priority) entries do something, per fleet, flat as sb3-contrib's
        MaskablePPO reads a MultiDiscrete mask: per truck the 4 choices (a truck away: only
        operate; CM only with a pending shock), then its priority levels (all)."""
        choice = self.trucks.action_masks()  # (n, 4), CM with a pending shock
        away = self.status != WORKING
        choice[away] = False
        choice[away, int(Maintenance.OPERATE)] = True
        levels = np.ones((self.n, self.config.n_priorities), dtype=bool)
        return np.concatenate([choice, levels], axis=1).reshape(self.n_fleets, -1)

    def fixed_sm_40_actions(self) -> np.ndarray:
        """fixed-sm-40 for every truck, first come first served (what the default plan is
        measured under): SM at 40 h since the last SM or CM, CM at a pending shock."""
        state = self.sim.state
        assert state is not None
        choice = np.where(state.hours_since_sm >= 40, int(Maintenance.SM), 0)
        choice = np.where(state.pending_shocks.max(axis=1) > 0, int(Maintenance.CM), choice)
        return np.stack([choice, np.zeros_like(choice)], axis=1).reshape(
            self.n_fleets, self.n_trucks, 2
        )
