"""The decision logic of the strut-maintenance environments, batched over trucks (no gymnasium).

One :class:`StrutMaintenanceCore` steps ``n`` trucks at once in numpy: maintenance, working
hours, rewards, observations. The single environments (:mod:`.strut_maintenance`) are a core of
one truck; the native vector environments (:mod:`.vector`) are a core of ``n``. Every truck has
its own generator (its observation noise, and the ageing streams spawned from it), so truck
``i`` of a batch seeded ``s + i`` follows the single environment seeded ``s + i`` bit for bit.

Two framings:

- ``"shift"`` (``hislo/StrutMaintenance-v0``): each step, one action per truck (operate, SM, CM,
  rebuild) then ``decision_hours`` working hours;
- ``"interval"`` (``hislo/StrutMaintenanceInterval-v0``): each step, the hours to the next SM;
  CM ``cm_delay_h`` after each shock and a rebuild below ``rebuild_pi`` are rules, then the SM.
"""

from __future__ import annotations

from collections.abc import Sequence
from typing import Any

import numpy as np

from hislo.envs.config import EnvConfig
from hislo.envs.ids import Framing
from hislo.envs.observation import (
    ObservedTrend,
    encode,
    measure,
    observation_size,
    season_columns,
)
from hislo.envs.reward import finish_epoch
from hislo.sims.ageing.process import Maintenance
from hislo.sims.maintenance import (
    MAINTENANCE_LABELS,
    EpochCost,
    MaintenanceSim,
    StepTotals,
    as_actions,
    whole_numbers,
)

NOISE_BLOCK = 256
"""Observation-noise draws taken from a truck's generator at a time (one call, not 256)."""

INFO_KEYS: tuple[str, ...] = (
    "rms",
    "aw",
    "exposure",
    "reward_exposure",
    "reward_cost",
    *(f"cost_{label}" for label in MAINTENANCE_LABELS.values()),
    "cost_downtime",
    "cost_failure",
    "downtime_h",
    "hours",
    "days",
    "a8_sum",
    "vdv_sum",
    "days_a8_above_action",
    "days_vdv_above_action",
    "a8_excess",
    "vdv_excess",
    *(f"n_{label}" for label in MAINTENANCE_LABELS.values()),
    "pi",
    "shocks",
    "age_h",
)
"""Every key of a step's ``info``, in order (each is one number per truck)."""
INT_INFO_KEYS = frozenset(
    {"hours", "days", "days_a8_above_action", "days_vdv_above_action", "shocks", "age_h"}
    | {f"n_{label}" for label in MAINTENANCE_LABELS.values()}
)


class StrutMaintenanceCore:
    """``n`` trucks of one strut-maintenance environment, stepped together.

    :param n: number of trucks.
    :param config: the environment's settings (:class:`~hislo.envs.config.EnvConfig`: its
        ``framing`` and every keyword argument of the envs).
    """

    def __init__(self, n: int, config: EnvConfig) -> None:
        self.n = int(n)
        self.config = config
        self.framing: Framing = config.framing
        self._interval_choices_h = np.array(config.sm_intervals_h)  # indexed by the action
        self.sim = MaintenanceSim(
            config.ageing,
            config.truck,
            config.physics,
            config.costs,
            config.pi_floor,
            self.n,
            config.background_aw_m_s2,
        )
        self.n_actions = (
            len(Maintenance) if self.framing == "shift" else len(self.config.sm_intervals_h)
        )
        self.n_obs = observation_size(
            self.config.observe_pi, self.config.observe_trend, self.config.observe_season
        )
        self.last_rms_m_s2 = np.zeros(self.n)
        self.trend = ObservedTrend(self.n)
        # Interval framing: every step ends with an SM, so hours since SM would always read 0;
        # the agent sees the hours from the last SM or CM to that closing SM: the interval it
        # chose, or the hours since a CM that fell within it (a CM includes an SM).
        self.last_interval_h = np.zeros(self.n, dtype=np.int64)
        self._rngs: list[np.random.Generator] = []
        self._noise = np.zeros((self.n, NOISE_BLOCK))
        self._noise_at = np.full(self.n, NOISE_BLOCK)
        self._all_trucks = np.arange(self.n)

    @classmethod
    def from_kwargs(
        cls, n: int, framing: Framing = "shift", env: str = "env_kwargs", **kwargs: Any
    ) -> StrutMaintenanceCore:
        """A core of ``n`` trucks from an env's keyword arguments (checked by
        :meth:`~hislo.envs.config.EnvConfig.from_kwargs`, naming ``env``)."""
        return cls(n, EnvConfig.from_kwargs(kwargs, framing, env))

    # -- trucks -----------------------------------------------------------------------------------
    def reset(
        self,
        trucks: Sequence[int] | np.ndarray,
        rngs: Sequence[np.random.Generator],
        age_h: int | Sequence[int] | np.ndarray | None = None,
    ) -> tuple[np.ndarray, dict[str, np.ndarray]]:
        """New trucks at ``trucks`` (a truck aged ``age_h`` hours under the 40-hour schedule).

        :param rngs: one generator per truck: its noise, and its ageing streams' parent.
        :param age_h: hours of prior life (None: drawn from each truck's generator up to
            ``start_age_max_h``, or 0 without it).
        :return: the observations and ``{"pi", "age_h"}`` of the trucks reset.
        """
        index = np.asarray(trucks, dtype=int)
        if age_h is None:
            age_h = [
                int(g.integers(0, self.config.start_age_max_h, endpoint=True))
                if self.config.start_age_max_h
                else 0
                for g in rngs
            ]
        ages = np.broadcast_to(np.asarray(age_h, dtype=np.int64), (len(index),))
        if np.any(ages < 0) or np.any(ages >= self.config.horizon_h):
            raise ValueError(
                f"options['age_h'] must lie in [0, {self.config.horizon_h}), got {age_h}"
            )
        if not self._rngs:
            self._rngs = list(rngs) if len(index) == self.n else []
            if not self._rngs:
                raise ValueError("the first reset must reset every truck")
        for i, gen in zip(index, rngs, strict=True):
            self._rngs[i] = gen
        self._noise_at[index] = NOISE_BLOCK  # fresh noise from the (new) generators
        self.sim.reset(list(rngs), ages, index)
        assert self.sim.state is not None
        self.last_interval_h[index] = self.sim.state.hours_since_sm[index]
        # The seat of each truck as it stands, at its worst strut's PI.
        self.last_rms_m_s2[index] = self.sim.seat_metrics_now(index)["rms_vertical"]
        self.trend.restart(index)
        obs = self.observation(index)
        return obs, {"pi": self.pi[index], "age_h": self.age_h[index]}

    @property
    def pi(self) -> np.ndarray:
        """PI of each truck's worst strut, (n,)."""
        assert self.sim.state is not None
        return self.sim.state.pi.min(axis=1)

    @property
    def age_h(self) -> np.ndarray:
        """Working hours of each truck, (n,)."""
        assert self.sim.state is not None
        return self.sim.state.age_h

    def action_masks(self) -> np.ndarray:
        """Which actions do something, per truck, ``(n, n_actions)`` bool: in the shift framing
        CM only with a pending shock (:func:`~hislo.envs.observation.maintenance_action_masks`,
        which reads the same from an observation); every interval is always valid."""
        masks = np.ones((self.n, self.n_actions), dtype=bool)
        if self.framing == "shift":
            assert self.sim.state is not None
            masks[:, int(Maintenance.CM)] = self.sim.state.pending_shocks.max(axis=1) > 0
        return masks

    # -- one step ---------------------------------------------------------------------------------
    def check_actions(self, actions: np.ndarray | Sequence[int]) -> np.ndarray:
        """Actions as ``int64`` (n,), or a ``ValueError`` naming the valid range."""
        a = whole_numbers(actions, self.n, scalar=False)
        if self.framing == "shift":
            return as_actions(a, self.n)
        if np.any((a < 0) | (a >= self.n_actions)):
            raise ValueError(f"action must be 0..{self.n_actions - 1}, got {actions!r}")
        return a

    def step(
        self, actions: np.ndarray | Sequence[int]
    ) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray, dict[str, np.ndarray]]:
        """One decision epoch for every truck: observations, rewards, terminated, truncated,
        info (one array per :data:`INFO_KEYS` entry)."""
        if self.sim.state is None:
            raise RuntimeError("step() before reset(): call reset() first")
        a = self.check_actions(actions)
        out = StepTotals(self.n)
        # Each truck on its own: its maintenance and working hours, then their money. What
        # couples trucks (a shared workshop, a production plan) would sit between the two:
        # it sets each truck's hours and adds money of its own to the epoch's.
        self._work_epoch(a, out)
        cost = self.sim.epoch_cost(out, self.config.horizon_h)
        return self._finish(out, cost)

    def _work_epoch(self, actions: np.ndarray, out: StepTotals) -> None:
        """One epoch of every truck by the framing's rules, its totals into ``out``."""
        if self.framing == "shift":
            self.sim.maintain(actions, out)
            hours = np.maximum(
                np.minimum(self.config.decision_hours, self.config.horizon_h - self.age_h), 1
            )
            self.sim.work(hours, out, self.config.exposure_metric)
        else:
            self._interval_step(self._interval_choices_h[actions], out)

    def _interval_step(self, interval_h: np.ndarray, out: StepTotals) -> None:
        state = self.sim.state
        assert state is not None
        worked = np.zeros(self.n, dtype=np.int64)
        cm = np.full(self.n, int(Maintenance.CM))
        rebuild = np.full(self.n, int(Maintenance.REBUILD))
        while True:
            going = (worked < interval_h) & (self.age_h < self.config.horizon_h) & ~out.failed
            if not going.any():
                break
            # Work up to the next rule-based event: the CM of a pending shock, or of the next
            # shock to arrive (the world knows when it will; the agent does not).
            pending = state.oldest_pending_shock_h
            arrival = np.ceil(state.next_shock_h.min(axis=1)) - self.age_h
            to_next = np.maximum(1.0, np.minimum(arrival + self.config.cm_delay_h, 1e9)).astype(
                np.int64
            )
            hours = np.where(pending >= 0, np.maximum(1, self.config.cm_delay_h - pending), to_next)
            hours = np.minimum(
                np.minimum(hours, interval_h - worked), self.config.horizon_h - self.age_h
            )
            hours = np.where(going, hours, 0)
            self.sim.work(hours, out, self.config.exposure_metric)
            worked += hours
            self.sim.maintain(
                cm, out, where=going & (state.oldest_pending_shock_h >= self.config.cm_delay_h)
            )
            self.sim.maintain(rebuild, out, where=going & (self.pi < self.config.rebuild_pi))
        sm = np.full(self.n, int(Maintenance.SM))
        self.last_interval_h = state.hours_since_sm.copy()
        self.sim.maintain(sm, out, where=~out.failed & (self.age_h < self.config.horizon_h))

    def _finish(
        self, out: StepTotals, cost: EpochCost
    ) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray, dict[str, np.ndarray]]:
        # The reward and its terms, as the env docstrings state them (envs/reward.py).
        state = self.sim.state
        assert state is not None
        values, terminated, truncated = finish_epoch(
            cost.money,
            out.failed,
            cost.exposure,
            out.rms_sum,
            out.aw_sum,
            out.hours,
            out.last_rms_m_s2,
            state.age_h,
            state.loss_ageing,
            state.loss_shock,
            self.config.horizon_h,
            self.config.w_wbv,
            self.config.cost_scale,
            self.last_rms_m_s2,
        )
        rms, aw, reward_exposure, reward_cost, cost_downtime, cost_failure, reward, pi = values
        info: dict[str, np.ndarray] = {
            "rms": rms,
            "aw": aw,
            "exposure": out.exposure,
            "reward_exposure": reward_exposure,
            "reward_cost": reward_cost,
        }
        info |= {f"cost_{label}": out.cost[label] for label in MAINTENANCE_LABELS.values()}
        info |= {
            "cost_downtime": cost_downtime,
            "cost_failure": cost_failure,
            "downtime_h": out.downtime_h,
            "hours": out.hours,
            "days": out.days,
            "a8_sum": out.a8_sum,
            "vdv_sum": out.vdv_sum,
            "days_a8_above_action": out.days_a8_above_action,
            "days_vdv_above_action": out.days_vdv_above_action,
            "a8_excess": out.a8_excess,
            "vdv_excess": out.vdv_excess,
        }
        info |= {f"n_{label}": out.count[label] for label in MAINTENANCE_LABELS.values()}
        info |= {"pi": pi, "shocks": out.shocks, "age_h": state.age_h.copy()}
        obs = self.observation(self._all_trucks, pi)
        return obs, reward, terminated, truncated, info

    # -- observation ------------------------------------------------------------------------------
    def _refill_noise(self, trucks: np.ndarray) -> None:
        """A new block of noise draws from each truck's own generator where its block is used
        up (:data:`NOISE_BLOCK` draws in one call, not one call a step)."""
        for i in trucks[self._noise_at[trucks] >= NOISE_BLOCK]:
            self._noise[i] = self._rngs[i].standard_normal(NOISE_BLOCK)
            self._noise_at[i] = 0

    def observation(self, trucks: np.ndarray, pi: np.ndarray | None = None) -> np.ndarray:
        """Observations of ``trucks`` (``pi``: their worst strut's PI, if known already)."""
        s = self.sim.state
        assert s is not None
        self._refill_noise(trucks)
        measured, pending = measure(
            trucks,
            s.shock_age_h,
            self.last_rms_m_s2,
            self._noise,
            self._noise_at,
            self.config.rms_noise_m_s2,
        )
        since_sm = self.last_interval_h if self.framing == "interval" else s.hours_since_sm
        rows = slice(None) if trucks is self._all_trucks else trucks  # a view, not a copy
        trend = None
        if self.config.observe_trend:
            self.trend.update(trucks, since_sm[rows], pending, measured, self.config.decision_hours)
            trend = self.trend.columns(trucks, self.config.decision_hours)
        if self.config.observe_pi and pi is None:
            pi = self.pi[trucks]
        season = None
        if self.config.observe_season:
            assert self.config.ageing.covariate is not None
            season = season_columns(self.config.ageing.covariate, s.age_h[rows])
        return encode(
            since_sm[rows],
            s.hours_since_cm[rows],
            s.hours_since_rebuild[rows],
            pending,
            measured,
            s.age_h[rows],
            horizon_h=self.config.horizon_h,
            max_pending_shocks=self.sim.ageing.max_pending_shocks,
            pi=pi if self.config.observe_pi else None,
            trend=trend,
            season=season,
        )


def info_row(info: dict[str, np.ndarray], i: int) -> dict[str, Any]:
    """Truck ``i``'s info as plain Python numbers (``int`` for :data:`INT_INFO_KEYS`, ``float``
    for the others: the arrays' own types, int64 and float64)."""
    return {k: v.item(i) for k, v in info.items()}


def info_rows(info: dict[str, np.ndarray]) -> list[dict[str, Any]]:
    """Every truck's :func:`info_row`, in truck order (one ``tolist`` per key, not one
    conversion per number)."""
    keys = list(info)
    columns = [v.tolist() for v in info.values()]
    return [dict(zip(keys, row, strict=True)) for row in zip(*columns, strict=True)]
