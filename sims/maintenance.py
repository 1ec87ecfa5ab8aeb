"""The maintenance simulation of one truck, without Gymnasium: ageing, actions, costs, seat
metrics per working hour.

The environments (:mod:`hislo.envs`) frame it as decisions; a dynamic-programming solver, a
batched simulator or a worker process can use it as it is. One HISLO event per working hour
flows: ageing state (:mod:`hislo.sims.ageing.process`) -> strut state (the truck's strut model,
:mod:`hislo.sims.struts`) -> seat metrics (:mod:`hislo.sims.truck.surrogate`, or MuJoCo) ->
exposure and cost here.
"""

from __future__ import annotations

import functools
import operator
from collections.abc import Sequence
from dataclasses import dataclass, field
from typing import Literal

import numpy as np
from pydantic import ConfigDict, Field, ValidationInfo, field_validator

from hislo.sims import epoch
from hislo.sims.ageing.config import AgeingConfig
from hislo.sims.ageing.process import (
    AgeingProcess,
    AgeingState,
    FixedSchedule,
    Maintenance,
    hours_per_truck,
)
from hislo.sims.compiled import c_writable
from hislo.sims.io import ConfigModel
from hislo.sims.struts import StrutModel, get_strut_model
from hislo.sims.truck.config import TruckConfig
from hislo.sims.truck.model import Truck
from hislo.sims.truck.surrogate import SeatSurrogate, cached_surrogate, exact_at_states
from hislo.sims.truck.tensor_spline import TensorSpline
from hislo.sims.wbv.daily import TALLIES, DailyExposure, OpenDays

ExposureMetric = Literal["rms", "aw", "a8_excess", "vdv_excess"]
EXPOSURE_METRICS: tuple[str, ...] = ("rms", "aw", "a8_excess", "vdv_excess")
"""What the exposure term of a reward sums: each HISLO event's seat RMS or aw, or, per operator
day (:mod:`hislo.sims.wbv.daily`), the A(8) or VDV above the EU action value."""
Physics = Literal["surrogate", "exact"]
PHYSICS: tuple[str, ...] = ("surrogate", "exact")

MAINTENANCE_LABELS: dict[Maintenance, str] = {
    Maintenance.SM: "sm",
    Maintenance.CM: "cm",
    Maintenance.REBUILD: "rebuild",
}
"""The one table of maintenance actions: each label names its fields in :class:`Costs`
(``cost_<label>``, ``downtime_h_<label>``) and its counters (``n_<label>``) in reports.
Operating costs nothing and is not listed."""

HOURLY_METRICS: tuple[str, ...] = ("rms_vertical", "aw_z", "vdv_z")
"""The seat metrics every working hour needs: the exposure terms and the operator's day."""
_HOURLY_RMS = HOURLY_METRICS.index("rms_vertical")
_HOURLY_AW_VDV = (HOURLY_METRICS.index("aw_z"), HOURLY_METRICS.index("vdv_z"))

_OPERATE = int(Maintenance.OPERATE)
assert _OPERATE == 0, "`acts.any()` in MaintenanceSim.maintain reads 0 as operating"
_LABELLED_ACTIONS = np.array([int(act) for act in MAINTENANCE_LABELS], dtype=np.int64)
"""The action of each label, in :data:`MAINTENANCE_LABELS` order (for the compiled loops)."""

PI_SCORED_RANGE = (0.3, 1.0)
"""PI values scored by the seat model: below 0.3 a strut is far past any failure floor and is
scored as at 0.3 (the response table's edge)."""


class Costs(ConfigModel):
    """Money (US$) and time of maintenance and failure: assumptions of the right order for a
    large surface mine, not data (``configs/env.yaml`` lists them)."""

    model_config = ConfigDict(extra="forbid", frozen=True)

    cost_sm: float = Field(
        1_500.0, description="nitrogen and oil service of four struts, parts and labour, $"
    )
    cost_cm: float = Field(15_000.0, description="corrective repair (seals, valves, bushings), $")
    cost_rebuild: float = Field(120_000.0, description="four struts rebuilt, $")
    downtime_h_sm: float = Field(2.0, description="hours an SM keeps the truck off work")
    downtime_h_cm: float = Field(12.0, description="hours a CM keeps the truck off work")
    downtime_h_rebuild: float = Field(48.0, description="hours a rebuild keeps the truck off work")
    downtime_cost_per_h: float = Field(
        600.0, description="lost haulage of one truck, $ per hour of downtime"
    )
    failure_cost: float = Field(
        250_000.0, description="strut failure in service: damage, recovery, lost production, $"
    )
    failure_cost_per_remaining_h: float = Field(
        500.0,
        description="$ per working hour left to the horizon when a strut fails: the failed "
        "truck's hours bought elsewhere (above the ~$190/h a maintained truck costs, so failing "
        "never pays: without it, every reward being a cost, ending early would)",
    )

    @field_validator("*")
    @classmethod
    def _finite_non_negative(cls, value: float, info: ValidationInfo) -> float:
        if not np.isfinite(value) or value < 0:
            raise ValueError(f"`{info.field_name}` must be a finite number >= 0, got {value}")
        return value

    def price(self, action: Maintenance) -> tuple[float, float]:
        """``(money, downtime_h)`` of one maintenance action (operating: ``(0, 0)``)."""
        if action == Maintenance.OPERATE:
            return 0.0, 0.0
        label = MAINTENANCE_LABELS[action]
        return getattr(self, f"cost_{label}"), getattr(self, f"downtime_h_{label}")


_tallies = operator.attrgetter(*TALLIES)
"""A step's totals of the operator days, in :data:`TALLIES` order (one C call)."""
_FLOAT_TOTALS = (
    "exposure",
    "rms_sum",
    "aw_sum",
    "a8_sum",
    "vdv_sum",
    "a8_excess",
    "vdv_excess",
    "downtime_h",
)
_INT_TOTALS = ("hours", "days", "days_a8_above_action", "days_vdv_above_action", "shocks")
"""The rows of :class:`StepTotals`' two blocks before the labels' (its field order there)."""
_LABELS = tuple(MAINTENANCE_LABELS.values())


@dataclass
class StepTotals:
    """What one decision epoch produced, one entry per truck (all per-epoch totals).

    :param n: number of trucks.
    """

    n: int
    hours: np.ndarray = field(init=False)
    exposure: np.ndarray = field(init=False)
    rms_sum: np.ndarray = field(init=False)
    aw_sum: np.ndarray = field(init=False)
    days: np.ndarray = field(init=False)
    """Operator days that ended in the epoch (their daily values below)."""
    a8_sum: np.ndarray = field(init=False)
    vdv_sum: np.ndarray = field(init=False)
    days_a8_above_action: np.ndarray = field(init=False)
    days_vdv_above_action: np.ndarray = field(init=False)
    a8_excess: np.ndarray = field(init=False)
    """Sum over the days of ``max(A(8) - 0.5, 0)`` m/s²."""
    vdv_excess: np.ndarray = field(init=False)
    """Sum over the days of ``max(VDV - 9.1, 0)`` m/s^1.75."""
    cost: dict[str, np.ndarray] = field(init=False)
    """Maintenance money per action label (:data:`MAINTENANCE_LABELS`): rows of
    :attr:`cost_by_label`."""
    count: dict[str, np.ndarray] = field(init=False)
    """Number of actions carried out, per label: rows of :attr:`count_by_label`."""
    cost_by_label: np.ndarray = field(init=False)
    """``(labels, n)``, in :data:`MAINTENANCE_LABELS` order."""
    count_by_label: np.ndarray = field(init=False)
    downtime_h: np.ndarray = field(init=False)
    shocks: np.ndarray = field(init=False)
    failed: np.ndarray = field(init=False)
    last_rms_m_s2: np.ndarray = field(init=False)
    """Seat RMS of the last working hour (NaN where the truck did not work)."""

    def __post_init__(self) -> None:
        # Two blocks, each total a row of one: a step allocates four arrays, not seventeen.
        floats = np.zeros((len(_FLOAT_TOTALS) + len(_LABELS), self.n))
        ints = np.zeros((len(_INT_TOTALS) + len(_LABELS), self.n), dtype=np.int64)
        (
            self.exposure,
            self.rms_sum,
            self.aw_sum,
            self.a8_sum,
            self.vdv_sum,
            self.a8_excess,
            self.vdv_excess,
            self.downtime_h,
        ) = floats[: len(_FLOAT_TOTALS)]
        (
            self.hours,
            self.days,
            self.days_a8_above_action,
            self.days_vdv_above_action,
            self.shocks,
        ) = ints[: len(_INT_TOTALS)]
        self.cost_by_label = floats[len(_FLOAT_TOTALS) :]
        self.count_by_label = ints[len(_INT_TOTALS) :]
        self.cost = dict(zip(_LABELS, self.cost_by_label, strict=True))
        self.count = dict(zip(_LABELS, self.count_by_label, strict=True))
        self.failed = np.zeros(self.n, dtype=bool)
        self.last_rms_m_s2 = np.full(self.n, np.nan)

    @property
    def maintenance_cost(self) -> np.ndarray:
        """All maintenance money of the epoch per truck (downtime not included)."""
        total = np.zeros(self.n)
        for label in MAINTENANCE_LABELS.values():  # fixed order: a sum that never reorders
            total = total + self.cost[label]
        return total


@dataclass
class EpochCost:
    """The money of one decision epoch, $ per truck (:meth:`MaintenanceSim.epoch_cost`), and
    the exposure a reward prices beside it.

    :param money: ``(len(COST_ROWS), n)``, the rows of :data:`hislo.sims.epoch.COST_ROWS`.
    :param exposure: the epoch's exposure (its metric's units, :data:`EXPOSURE_METRICS`).
    """

    money: np.ndarray
    exposure: np.ndarray

    @property
    def maintenance(self) -> np.ndarray:
        """The actions' money (every label's, summed in :data:`MAINTENANCE_LABELS` order)."""
        return self.money[0]

    @property
    def downtime(self) -> np.ndarray:
        """Downtime hours times ``downtime_cost_per_h``."""
        return self.money[1]

    @property
    def failure(self) -> np.ndarray:
        """The failure's cost (0 where none)."""
        return self.money[2]


# Plain ints: an Enum member in an array comparison costs numpy a dozen attribute lookups.
_ACTION_MIN, _ACTION_MAX = int(min(Maintenance)), int(max(Maintenance))
assert len(Maintenance) == _ACTION_MAX - _ACTION_MIN + 1, "Maintenance values are contiguous"


def whole_numbers(actions: np.ndarray | int, n: int, scalar: bool = True) -> np.ndarray:
    """Actions as ``int64``, shape ``(n,)`` (or ``()`` with ``scalar``), or a ``ValueError``
    unless every one is a whole number; an ``int64`` array comes back as itself, not a copy."""
    if isinstance(actions, np.ndarray) and actions.dtype == np.int64 and actions.shape == (n,):
        return actions  # the environments' own case, at no cost
    a = np.asarray(actions)
    # Numbers only: "1" or True is not an action (numpy would read them as 1).
    if a.shape not in (((), (n,)) if scalar else ((n,),)) or not (
        np.issubdtype(a.dtype, np.integer)
        or (np.issubdtype(a.dtype, np.floating) and np.all(a % 1 == 0))
    ):
        raise ValueError(f"expected {n} whole-number action(s), got {actions!r}")
    return a.astype(np.int64, copy=False)


def as_actions(actions: np.ndarray | int, n: int) -> np.ndarray:
    """Actions as ``int64`` of shape ``(n,)``, or a ``ValueError`` naming the valid ones (an
    ``int64`` array of that shape comes back as itself, not a copy)."""
    a = whole_numbers(actions, n)
    if a.ndim == 0:
        a = np.broadcast_to(a, (n,))
    if a.min() < _ACTION_MIN or a.max() > _ACTION_MAX:
        names = ", ".join(f"{int(m)} ({m.name.lower()})" for m in Maintenance)
        raise ValueError(f"unknown maintenance action in {actions!r}; valid: {names}")
    return a


def as_action(action: int | np.integer) -> Maintenance:
    """One maintenance action from an integer, or a ``ValueError`` naming the valid ones."""
    return Maintenance(int(as_actions(np.asarray(action), 1)[0]))


def pre_age(
    process: AgeingProcess,
    state: AgeingState,
    age_h: np.ndarray,
    schedule: FixedSchedule | None = None,
) -> None:
    """Age each truck ``age_h[i]`` working hours under a fixed schedule (in place).

    The same as one :meth:`~AgeingProcess.advance_hour` and one look at the schedule per hour,
    but in jumps to the next hour at which the schedule can act (an SM falling due, or the CM
    of a shock that has arrived or may arrive), so a truck starting late in life costs a few
    hundred vectorised steps, not tens of thousands of hourly ones.

    :param process: a per-truck process over the trucks of ``state``.
    :param age_h: hours to age each truck, ``(n,)``.
    :param schedule: the schedule (default: SM every 40 h, CM 12 h after a shock, no rebuild).
    """
    rule = schedule or FixedSchedule()
    if rule.rebuild_pi is not None or rule.rebuild_interval_h is not None:
        raise ValueError("pre_age follows SM and CM rules only; rebuild rules act on any hour")
    target = state.age_h + np.asarray(age_h, dtype=np.int64)
    big = np.iinfo(np.int64).max // 4
    while True:
        left = target - state.age_h
        if not (left > 0).any():
            return
        # Hours until the schedule could act: never jump past one of them.
        to_sm = rule.sm_interval_h - state.hours_since_sm if rule.sm_interval_h else big
        if rule.cm_delay_h is None:
            to_cm = np.full_like(left, big)
        else:
            pending = state.oldest_pending_shock_h
            arrival = np.ceil(np.minimum(state.next_shock_h.min(axis=1), 1e15)) - state.age_h
            # A shock arriving within an hour counts from that hour's end (the -1 keeps a
            # boundary case on the safe side: one more jump, never a late CM).
            to_cm = np.where(
                pending >= 0,
                rule.cm_delay_h - pending,
                arrival.astype(np.int64) + rule.cm_delay_h - 1,
            )
        hours = np.minimum(np.minimum(to_sm, to_cm), left)
        hours = np.where(left > 0, np.maximum(hours, 1), 0)
        process.advance(state, hours)
        acting = rule(state)
        acting[left <= 0] = Maintenance.OPERATE
        process.apply(state, acting)


class MaintenanceSim:
    """Ageing process + seat metrics per working hour + costs, for ``n_trucks`` trucks at once.

    Every truck has its own random streams (:class:`~hislo.sims.ageing.process.AgeingProcess`
    in per-truck mode), so a batch of trucks and one simulation per truck give the same numbers.
    The seat metrics of every working hour come from the truck's surrogate (default) or from
    MuJoCo (``physics="exact"``); the ageing state gives the struts through the truck's strut
    model, as in ``hislo life``.

    :param ageing: the ageing process.
    :param truck_config: the truck (its ``strut_model`` picks the link from PI to struts).
    :param physics: ``"surrogate"`` (the response table) or ``"exact"`` (MuJoCo every hour).
    :param costs: money and downtime of maintenance and failure.
    :param pi_floor: a strut whose PI falls below this has failed.
    :param n_trucks: trucks simulated together.
    :param background_aw_m_s2: haul-road vibration over the rest of each working hour, for the
        operator's daily exposure (:class:`~hislo.sims.wbv.daily.DailyExposure`).
    """

    def __init__(
        self,
        ageing: AgeingConfig,
        truck_config: TruckConfig,
        physics: Physics,
        costs: Costs,
        pi_floor: float,
        n_trucks: int = 1,
        background_aw_m_s2: float = 0.0,
    ) -> None:
        if physics not in PHYSICS:
            raise ValueError(f"`physics` must be 'surrogate' or 'exact', got {physics!r}")
        if int(n_trucks) != n_trucks or n_trucks < 1:
            raise ValueError(f"`n_trucks` must be a whole number >= 1, got {n_trucks}")
        self.ageing = ageing
        self.truck_config = truck_config
        self.strut_model: StrutModel = get_strut_model(truck_config.strut_model)
        self.physics = physics
        self.costs = costs
        self.pi_floor = pi_floor
        self.n_trucks = int(n_trucks)
        # The surrogate needs no MuJoCo truck once its table is in memory: exact physics builds
        # the truck now, the surrogate on first use of `truck` (rendering, say).
        self.surrogate: SeatSurrogate = cached_surrogate(
            self.truck if physics == "exact" else truck_config
        )
        self.daily = DailyExposure(
            event_s=truck_config.load.window_s, background_aw_m_s2=background_aw_m_s2
        )
        self._open_days = OpenDays(self.n_trucks)  # each truck's operator day so far
        self.process: AgeingProcess | None = None
        self.state: AgeingState | None = None
        # The epoch's prices: per action (indexed by its value), then per hour of downtime and
        # per failure (epoch.price_epoch).
        self._epoch_prices = np.array(
            [costs.downtime_cost_per_h, costs.failure_cost, costs.failure_cost_per_remaining_h],
            dtype=np.float64,
        )
        self._money = np.zeros(len(Maintenance))
        self._downtime_h = np.zeros(len(Maintenance))
        for act in Maintenance:
            self._money[act], self._downtime_h[act] = costs.price(act)
        # Response-table lines per truck (`_hourly_lines`: the strut state's trailing axes are
        # fixed while a truck works; they change only when its shock damage does), recomputed
        # on change. With a strut model that declares its first axis the surrogate is read
        # along them in compiled loops, each truck's line keyed by its shock loss alone
        # (`_line_shock`); otherwise by the trailing axes themselves (`_line_key`).
        self._line_key: np.ndarray | None = None
        first_axis = getattr(self.strut_model, "first_axis", None)
        self._on_lines = physics == "surrogate" and first_axis is not None
        if first_axis is not None:
            self._shock_gain = float(first_axis.shock_gain)
            self._line_bounds = np.array(
                [
                    PI_SCORED_RANGE,
                    (first_axis.low, first_axis.high),
                    (self.surrogate.lower[0], self.surrogate.upper[0]),
                ],
                dtype=np.float64,
            )
        self._line_shock = np.full(self.n_trucks, np.nan)

    @functools.cached_property
    def truck(self) -> Truck:
        """The MuJoCo truck of ``truck_config`` (built on first use)."""
        return Truck(self.truck_config)

    # -- trucks ---------------------------------------------------------------------------------
    def reset(
        self,
        rngs: np.random.Generator | Sequence[np.random.Generator],
        age_h: int | Sequence[int] | np.ndarray = 0,
        trucks: Sequence[int] | np.ndarray | None = None,
    ) -> None:
        """New trucks, each aged ``age_h`` working hours under the 40-hour schedule first.

        :param rngs: one generator per truck reset (a single one for a one-truck simulation);
            each truck's streams are spawned from its generator.
        :param age_h: hours of prior life per truck reset (or one number for all).
        :param trucks: which trucks to reset (default all; the first call resets all).
        """
        gens = [rngs] if isinstance(rngs, np.random.Generator) else list(rngs)
        index = np.arange(self.n_trucks) if trucks is None else np.asarray(trucks, dtype=int)
        if self.process is None and len(index) != self.n_trucks:
            raise ValueError("the first reset must reset every truck")
        if len(gens) != len(index):
            raise ValueError(f"one generator per truck reset: {len(index)}, got {len(gens)}")
        ages = np.broadcast_to(np.asarray(age_h, dtype=np.int64), (len(index),))
        fresh = AgeingProcess(self.ageing, gens)
        fresh_state = fresh.new_state(len(gens))
        pre_age(fresh, fresh_state, ages)
        if self.process is None or self.state is None:
            self.process = AgeingProcess.per_truck(self.ageing, self.n_trucks)
            self.state = fresh_state.select(np.zeros(self.n_trucks, dtype=int))
        for j, i in enumerate(index):
            self.process.adopt_truck(int(i), fresh, j)
            self.state.set_truck(int(i), fresh_state, j)
        if self._line_key is not None:
            self._line_key[index] = np.nan  # recompute these trucks' lines
        self._line_shock[index] = np.nan
        self._open_days.restart(index)  # an episode's first operator day starts with it

    def maintain(
        self, actions: np.ndarray, out: StepTotals, where: np.ndarray | None = None
    ) -> None:
        """Carry out one maintenance action per truck (before the epoch's working hours).

        :param actions: one :class:`Maintenance` value per truck.
        :param where: trucks that act (default all); the others operate.
        :raises ValueError: for an action that is not a :class:`Maintenance` member.
        """
        assert self.process is not None and self.state is not None
        acts = as_actions(actions, self.n_trucks)
        if where is not None:
            acts = np.where(where, acts, _OPERATE)
        # C-ordered and writable (copied only where it is not): the loops take one signature.
        acts = c_writable(acts, np.int64)
        if not acts.any():  # every truck operates
            return
        self.process.apply(self.state, acts)
        epoch.price_actions(
            acts,
            self._money,
            self._downtime_h,
            _LABELLED_ACTIONS,
            out.downtime_h,
            out.cost_by_label,
            out.count_by_label,
        )

    def epoch_cost(self, out: StepTotals, horizon_h: int) -> EpochCost:
        """The money of the epoch ``out`` holds, per truck: its actions', its downtime's and its
        failure's (a failure costs ``failure_cost`` plus ``failure_cost_per_remaining_h`` for
        each working hour left to ``horizon_h``), and the exposure it leaves to be priced."""
        assert self.state is not None
        money = epoch.price_epoch(
            out.cost_by_label,
            out.downtime_h,
            out.failed,
            self.state.age_h,
            self._epoch_prices,
            horizon_h,
        )
        return EpochCost(money, out.exposure)

    def work(self, hours: np.ndarray | int, out: StepTotals, metric: ExposureMetric) -> None:
        """Run each truck ``hours[i]`` working hours (0: idle), one HISLO evaluation an hour."""
        assert self.process is not None and self.state is not None
        per_truck = hours_per_truck(hours, self.n_trucks)
        if not (per_truck > 0).any():
            return
        shocks_before = self.state.n_shocks.sum(axis=1)
        pi = self.process.advance(self.state, per_truck, path=True)
        assert pi is not None
        rows = np.flatnonzero(per_truck > 0)
        if self._on_lines:
            hourly = self._metrics_on_lines(pi, per_truck, rows, out.failed)
        else:
            pi_hours = epoch.hour_pi(pi, per_truck, rows, self.pi_floor, out.failed)
            hourly = self._metrics_on_hours(rows, pi_hours)
        # The operator days first: an exposure of daily excesses is their epoch total.
        self.daily.score_days(
            rows,
            per_truck[rows],
            hourly,
            _HOURLY_AW_VDV,
            self._open_days,
            *_tallies(out),
        )
        epoch.add_hours(
            rows,
            per_truck,
            hourly,
            _HOURLY_RMS,
            _HOURLY_AW_VDV[0],
            EXPOSURE_METRICS.index(metric),
            self.state.n_shocks,
            shocks_before,
            out.hours,
            out.rms_sum,
            out.aw_sum,
            out.exposure,
            out.a8_excess,
            out.vdv_excess,
            out.shocks,
            out.last_rms_m_s2,
        )

    def _states(self, pi: np.ndarray, shock: np.ndarray | float) -> np.ndarray:
        """Strut-model state rows at truck-level PI values and shock losses (broadcast), moved
        onto the response table where they lie beyond it."""
        p = np.minimum(np.maximum(pi, PI_SCORED_RANGE[0]), PI_SCORED_RANGE[1])
        return self.surrogate.clip(self.strut_model.state(p, shock))

    def _metrics_at(self, states: np.ndarray) -> dict[str, np.ndarray]:
        """Seat metrics at state rows: the response table, or MuJoCo with ``physics="exact"``."""
        if self.physics == "exact":
            return exact_at_states(self.truck, states)
        return self.surrogate(states)

    def _metrics_on_hours(self, rows: np.ndarray, pi: np.ndarray) -> np.ndarray:
        """Seat metrics ``(len(rows), H, len(HOURLY_METRICS))`` (C-ordered) of trucks ``rows``
        at truck-level PI ``(.., H)``."""
        assert self.state is not None
        shock = self.state.loss_shock[rows].mean(axis=1)
        n, h = pi.shape
        states = self._states(pi.reshape(-1), np.repeat(shock, h)).reshape(n, h, -1)
        fixed = states[:, 0, 1:]
        if self.physics == "exact" or not (states[:, :, 1:] == fixed[:, None]).all():
            # Exact runs, or trailing axes that move within a step: point by point.
            flat = self._metrics_at(states.reshape(n * h, -1))
            return np.stack([flat[m].reshape(n, h) for m in HOURLY_METRICS], axis=-1)
        return self.surrogate.on_line(self._lines(rows, fixed), states[:, :, 0], HOURLY_METRICS)

    def _metrics_on_lines(
        self, pi_path: np.ndarray, hours: np.ndarray, rows: np.ndarray, failed: np.ndarray
    ) -> np.ndarray:
        """:meth:`_metrics_on_hours` of the PI path for a strut model with a first axis (the
        same numbers): the table's line of each truck, kept while its shock loss stays, read
        at each hour's first-axis value (``failed`` set as :func:`hour_pi` sets it)."""
        assert self.state is not None
        first, shock, stale = epoch.line_points(
            pi_path,
            hours,
            rows,
            self.pi_floor,
            failed,
            self.state.loss_shock,
            self._line_bounds,
            self._shock_gain,
            self._line_shock,
        )
        lines = self._hourly_lines
        if stale.any():
            update = rows[stale]
            # The trailing axes depend on the shock loss alone: any PI gives them. `_states`
            # moved them onto the table, so the spline is read without the table's check.
            fixed = self._states(np.ones(len(update)), shock[stale])[:, 1:]
            lines[update] = self._hourly_spline.line(fixed)
            self._line_shock[update] = shock[stale]
        return self._hourly_spline.on_line(lines[rows], first)

    @functools.cached_property
    def _hourly_spline(self) -> TensorSpline:
        """The surrogate's spline of the :data:`HOURLY_METRICS`."""
        return self.surrogate.spline_of(HOURLY_METRICS)

    @functools.cached_property
    def _hourly_lines(self) -> np.ndarray:
        """Each truck's line of the :data:`HOURLY_METRICS` (:meth:`_metrics_on_lines`,
        :meth:`_lines`)."""
        n_coef = self.surrogate.spline.coef.shape[0]
        return np.zeros((self.n_trucks, n_coef, len(HOURLY_METRICS)))

    def _lines(self, rows: np.ndarray, fixed: np.ndarray) -> np.ndarray:
        """Response-table lines of trucks ``rows`` at trailing state axes ``fixed``."""
        if self._line_key is None:
            self._line_key = np.full((self.n_trucks, fixed.shape[1]), np.nan)
        stale = ~(self._line_key[rows] == fixed).all(axis=1)
        if stale.any():
            update = rows[stale]
            self._hourly_lines[update] = self.surrogate.line(fixed[stale], HOURLY_METRICS)
            self._line_key[update] = fixed[stale]
        return self._hourly_lines[rows]

    def seat_metrics_now(self, trucks: np.ndarray) -> dict[str, np.ndarray]:
        """Seat metrics of trucks as they stand: their worst strut's PI and their shock damage."""
        assert self.state is not None
        pi = self.state.pi[trucks].min(axis=1)
        return self._metrics_at(self._states(pi, self.state.loss_shock[trucks].mean(axis=1)))

    def strut_states(self, pi: np.ndarray, truck: int = 0) -> np.ndarray:
        """Strut-model state rows at truck-level PI values, with one truck's current shock
        damage, moved onto the response table where they lie beyond it."""
        assert self.state is not None
        return self._states(pi, float(self.state.loss_shock[truck].mean()))

    def seat_metrics(self, pi: np.ndarray, truck: int = 0) -> dict[str, np.ndarray]:
        """Seat metrics at PI values (truck level) with one truck's shock damage."""
        return self._metrics_at(self.strut_states(pi, truck))
