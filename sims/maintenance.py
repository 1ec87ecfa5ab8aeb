"""The maintenance simulation of one truck, without Gymnasium: ageing, actions, costs, seat
metrics per working hour.

The environments (:mod:`hislo.envs`) frame it as decisions; a dynamic-programming solver, a
batched simulator or a worker process can use it as it is. One HISLO event per working hour
flows: ageing state (:mod:`hislo.sims.ageing.process`) -> strut state (the truck's strut model,
:mod:`hislo.sims.struts`) -> seat metrics (:mod:`hislo.sims.truck.surrogate`, or MuJoCo) ->
exposure and cost here.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Literal

import numpy as np

from hislo.sims.ageing.config import AgeingConfig
from hislo.sims.ageing.process import AgeingProcess, AgeingState, FixedSchedule, Maintenance
from hislo.sims.truck.config import TruckConfig
from hislo.sims.truck.model import Truck
from hislo.sims.truck.surrogate import SeatSurrogate, cached_surrogate, exact_at_states
from hislo.sims.wbv.iso2631 import A8_ACTION_M_S2

ExposureMetric = Literal["rms", "aw", "hours_above_action"]
EXPOSURE_METRICS: tuple[str, ...] = ("rms", "aw", "hours_above_action")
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

PI_SCORED_RANGE = (0.3, 1.0)
"""PI values scored by the seat model: below 0.3 a strut is far past any failure floor and is
scored as at 0.3 (the response table's edge)."""


@dataclass(frozen=True)
class Costs:
    """Money and time of maintenance (assumptions: configs/env.yaml states each)."""

    cost_sm: float = 1_500.0
    cost_cm: float = 15_000.0
    cost_rebuild: float = 120_000.0
    downtime_h_sm: float = 2.0
    downtime_h_cm: float = 12.0
    downtime_h_rebuild: float = 48.0
    downtime_cost_per_h: float = 600.0
    failure_cost: float = 250_000.0
    failure_cost_per_remaining_h: float = 500.0
    """A failed strut ends the episode; the truck's remaining hours must be bought elsewhere.
    Without this, every reward being a cost, ending early pays (PPO found that)."""

    def __post_init__(self) -> None:
        for name, value in self.__dict__.items():
            if not np.isfinite(value) or value < 0:
                raise ValueError(f"`{name}` must be a finite number >= 0, got {value}")

    def price(self, action: Maintenance) -> tuple[float, float]:
        """``(money, downtime_h)`` of one maintenance action (operating: ``(0, 0)``)."""
        if action == Maintenance.OPERATE:
            return 0.0, 0.0
        label = MAINTENANCE_LABELS[action]
        return getattr(self, f"cost_{label}"), getattr(self, f"downtime_h_{label}")


def _zeros_per_action(kind: type) -> dict[str, float] | dict[str, int]:
    return {label: kind(0) for label in MAINTENANCE_LABELS.values()}


@dataclass
class StepOutcome:
    """What one decision epoch produced (all per-step totals)."""

    hours: int = 0
    exposure: float = 0.0
    rms_sum: float = 0.0
    aw_sum: float = 0.0
    hours_above_action: int = 0
    cost: dict[str, float] = field(default_factory=lambda: _zeros_per_action(float))  # type: ignore[arg-type,return-value]
    """Maintenance money per action label (:data:`MAINTENANCE_LABELS`)."""
    count: dict[str, int] = field(default_factory=lambda: _zeros_per_action(int))  # type: ignore[arg-type,return-value]
    """Number of actions carried out, per label."""
    downtime_h: float = 0.0
    shocks: int = 0
    failed: bool = False
    pi_hours: list[float] = field(default_factory=list)

    @property
    def maintenance_cost(self) -> float:
        """All maintenance money of the epoch (downtime not included)."""
        return sum(self.cost.values())


def as_action(action: int | np.integer) -> Maintenance:
    """A maintenance action from an integer, or a ``ValueError`` naming the valid ones."""
    try:
        return Maintenance(int(action))
    except ValueError:
        valid = ", ".join(f"{int(m)} ({m.name.lower()})" for m in Maintenance)
        raise ValueError(f"unknown maintenance action {action!r}; valid: {valid}") from None


class MaintenanceSim:
    """Ageing process + seat metrics per working hour + costs, for one truck.

    The seat metrics of every working hour come from the truck's surrogate (default) or from
    MuJoCo (``physics="exact"``); the ageing state gives the struts through the truck's strut
    model, as in ``hislo life``.

    :param ageing: the ageing process.
    :param truck_config: the truck (its ``strut_model`` picks the link from PI to struts).
    :param physics: ``"surrogate"`` (the response table) or ``"exact"`` (MuJoCo every hour).
    :param costs: money and downtime of maintenance and failure.
    :param pi_floor: a strut whose PI falls below this has failed.
    """

    def __init__(
        self,
        ageing: AgeingConfig,
        truck_config: TruckConfig,
        physics: Physics,
        costs: Costs,
        pi_floor: float,
    ) -> None:
        if physics not in PHYSICS:
            raise ValueError(f"`physics` must be 'surrogate' or 'exact', got {physics!r}")
        self.ageing = ageing
        self.truck = Truck(truck_config)
        self.physics = physics
        self.costs = costs
        self.pi_floor = pi_floor
        self.surrogate: SeatSurrogate = cached_surrogate(self.truck)
        self.process: AgeingProcess | None = None
        self.state: AgeingState | None = None

    def reset(self, rng: np.random.Generator, age_h: int = 0) -> None:
        """A new truck, aged ``age_h`` working hours under the 40-hour schedule first."""
        self.process = AgeingProcess(self.ageing, rng)
        self.state = self.process.new_state(1)
        baseline = FixedSchedule()
        for _ in range(age_h):
            self.process.advance_hour(self.state)
            self.process.apply(self.state, baseline(self.state))

    def maintain(self, action: int | Maintenance, out: StepOutcome) -> None:
        """Carry out a maintenance action (before the epoch's working hours).

        :raises ValueError: for an action that is not a :class:`Maintenance` member.
        """
        assert self.process is not None and self.state is not None
        act = as_action(action)
        if act == Maintenance.OPERATE:
            return
        self.process.apply(self.state, np.array([int(act)]))
        money, downtime_h = self.costs.price(act)
        label = MAINTENANCE_LABELS[act]
        out.cost[label] += money
        out.count[label] += 1
        out.downtime_h += downtime_h

    def work(self, hours: int, out: StepOutcome, metric: ExposureMetric) -> dict[str, float]:
        """Run ``hours`` working hours (one HISLO evaluation each); returns the last hour's."""
        assert self.process is not None and self.state is not None
        shocks_before = int(self.state.n_shocks.sum())
        pi = self.process.advance(self.state, hours, path=True)
        assert pi is not None
        pi_truck = pi.min(axis=2)[:, 0]
        metrics = self.seat_metrics(pi.mean(axis=2)[:, 0])
        out.hours += hours
        out.rms_sum += float(metrics["rms_vertical"].sum())
        out.aw_sum += float(metrics["aw_z"].sum())
        above = int((metrics["aw_z"] > A8_ACTION_M_S2).sum())
        out.hours_above_action += above
        out.exposure += {
            "rms": float(metrics["rms_vertical"].sum()),
            "aw": float(metrics["aw_z"].sum()),
            "hours_above_action": float(above),
        }[metric]
        out.shocks += int(self.state.n_shocks.sum()) - shocks_before
        out.pi_hours.extend(pi_truck.tolist())
        if pi_truck.min() < self.pi_floor:
            out.failed = True
        return {k: float(v[-1]) for k, v in metrics.items()}

    def strut_states(self, pi: np.ndarray) -> np.ndarray:
        """Strut-model state rows at truck-level PI values, with the truck's current shock
        damage, moved onto the response table where they lie beyond it."""
        assert self.state is not None
        p = np.clip(pi, *PI_SCORED_RANGE)
        shock = float(self.state.loss_shock.mean())
        return self.surrogate.clip(self.truck.strut_model.state(p, shock))

    def seat_metrics(self, pi: np.ndarray) -> dict[str, np.ndarray]:
        """Seat metrics at PI values (truck level), surrogate or exact."""
        states = self.strut_states(pi)
        if self.physics == "exact":
            return exact_at_states(self.truck, states)
        return self.surrogate(states)
