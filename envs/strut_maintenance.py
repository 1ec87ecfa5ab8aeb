"""Gymnasium environments: maintenance decisions on an ageing haul truck under HISLO.

Two framings of one simulation (:class:`MaintenanceSim`): ``StrutMaintenanceEnv`` decides every
shift what to do to the struts; ``StrutMaintenanceIntervalEnv`` chooses the next SM interval and
leaves CM and rebuild to rules.
"""

from __future__ import annotations

from typing import Any

import gymnasium as gym
import numpy as np
from gymnasium import spaces

from hislo.envs.observation import encode, observation_size
from hislo.sims.ageing.config import AgeingConfig
from hislo.sims.ageing.process import STRUT_LIFE_H, Maintenance
from hislo.sims.maintenance import (
    EXPOSURE_METRICS,
    MAINTENANCE_LABELS,
    Costs,
    ExposureMetric,
    MaintenanceSim,
    Physics,
    StepOutcome,
    as_action,
)
from hislo.sims.struts import get_strut_model
from hislo.sims.truck.config import TruckConfig


def _check_kwargs(env: str, kwargs: dict[str, Any]) -> None:
    import inspect

    known = set(inspect.signature(_StrutEnvBase.__init__).parameters) - {"self"}
    unknown = sorted(set(kwargs) - known)
    if unknown:
        raise ValueError(
            f"{env}: unknown argument(s) {', '.join(unknown)}; known: {', '.join(sorted(known))}"
        )


class _StrutEnvBase(gym.Env[np.ndarray, np.int64]):
    """Shared construction, observation, reward and rendering of the two environments."""

    metadata = {"render_modes": ["rgb_array"], "render_fps": 4}  # noqa: RUF012 (gymnasium API)

    def __init__(
        self,
        *,
        horizon_h: int = STRUT_LIFE_H,
        strut_model: str = "hydropneumatic",
        physics: Physics = "surrogate",
        observe_pi: bool = False,
        rms_noise_m_s2: float = 0.05,
        w_wbv: float = 0.02,
        exposure_metric: ExposureMetric = "rms",
        cost_scale: float = 1_000.0,
        pi_floor: float = 0.5,
        costs: dict[str, float] | None = None,
        ageing: AgeingConfig | dict[str, Any] | None = None,
        truck: TruckConfig | dict[str, Any] | None = None,
        render_mode: str | None = None,
    ) -> None:
        if int(horizon_h) != horizon_h or horizon_h < 1:
            raise ValueError(
                f"`horizon_h` must be a positive whole number of hours, got "
                f"{horizon_h}. Use 34650 for a 7-year strut life."
            )
        try:
            get_strut_model(strut_model)
        except ValueError as e:
            raise ValueError(f"`strut_model`: {e}") from e
        if physics not in ("surrogate", "exact"):
            raise ValueError(f"`physics` must be 'surrogate' or 'exact', got {physics!r}")
        if exposure_metric not in EXPOSURE_METRICS:
            raise ValueError(
                f"`exposure_metric` must be rms, aw or hours_above_action, got {exposure_metric!r}"
            )
        for name, value in (("w_wbv", w_wbv), ("rms_noise_m_s2", rms_noise_m_s2)):
            if not np.isfinite(value) or value < 0:
                raise ValueError(f"`{name}` must be a finite number >= 0, got {value}")
        if not cost_scale > 0:
            raise ValueError(f"`cost_scale` must be positive, got {cost_scale}")
        if not 0 < pi_floor < 1:
            raise ValueError(f"`pi_floor` must lie in (0, 1), got {pi_floor}")
        if render_mode is not None and render_mode not in self.metadata["render_modes"]:
            raise ValueError(f"`render_mode` must be None or 'rgb_array', got {render_mode!r}")
        try:
            cost_obj = Costs(**(costs or {}))
        except TypeError as e:
            raise ValueError(
                f"`costs`: {e}; known keys: {', '.join(Costs.__dataclass_fields__)}"
            ) from e
        ageing_cfg = (
            ageing
            if isinstance(ageing, AgeingConfig)
            else AgeingConfig.model_validate(ageing or {})
        )
        truck_cfg = (
            truck if isinstance(truck, TruckConfig) else TruckConfig.model_validate(truck or {})
        )
        truck_cfg = truck_cfg.model_copy(update={"strut_model": strut_model})
        self.horizon_h = int(horizon_h)
        self.observe_pi = observe_pi
        self.rms_noise_m_s2 = rms_noise_m_s2
        self.w_wbv = w_wbv
        self.exposure_metric: ExposureMetric = exposure_metric
        self.cost_scale = cost_scale
        self.render_mode = render_mode
        self.sim = MaintenanceSim(ageing_cfg, truck_cfg, physics, cost_obj, pi_floor)
        n_obs = observation_size(observe_pi)
        self.observation_space = spaces.Box(0.0, 1.0, shape=(n_obs,), dtype=np.float32)
        self._last_rms = 0.0
        self._history: list[tuple[int, float, float, int]] = []

    # -- gymnasium API -------------------------------------------------------------------------
    def reset(
        self, *, seed: int | None = None, options: dict[str, Any] | None = None
    ) -> tuple[np.ndarray, dict[str, Any]]:
        super().reset(seed=seed)
        options = options or {}
        unknown = set(options) - {"age_h"}
        if unknown:
            raise ValueError(f"unknown reset option(s) {sorted(unknown)}; known: age_h")
        age_h = int(options.get("age_h", 0))
        if not 0 <= age_h < self.horizon_h:
            raise ValueError(f"options['age_h'] must lie in [0, {self.horizon_h}), got {age_h}")
        self.sim.reset(self.np_random, age_h)
        metrics = self.sim.seat_metrics(np.array([self._pi()]))
        self._last_rms = float(metrics["rms_vertical"][0])
        self._history = [(self._age(), self._pi(), self._last_rms, 0)]
        return self._observation(), {"pi": self._pi(), "age_h": self._age()}

    def render(self) -> np.ndarray | None:
        if self.render_mode != "rgb_array":
            return None
        from hislo.envs.render import history_chart, with_truck_frame

        chart = history_chart(self._history, self.horizon_h)
        return with_truck_frame(chart, self.sim.truck, self._pi())

    # -- shared pieces -------------------------------------------------------------------------
    def _pi(self) -> float:
        assert self.sim.state is not None
        return float(self.sim.state.pi.min())

    def _age(self) -> int:
        assert self.sim.state is not None
        return int(self.sim.state.age_h[0])

    def _observation(self) -> np.ndarray:
        s = self.sim.state
        assert s is not None
        measured = max(
            0.0, self._last_rms + self.rms_noise_m_s2 * float(self.np_random.standard_normal())
        )
        return encode(
            s.hours_since_sm[0],
            s.hours_since_cm[0],
            s.hours_since_rebuild[0],
            s.pending_shocks.max(),
            measured,
            s.age_h[0],
            horizon_h=self.horizon_h,
            max_pending_shocks=self.sim.ageing.max_pending_shocks,
            pi=self._pi() if self.observe_pi else None,
        )

    def _finish(
        self, out: StepOutcome, last: dict[str, float], action: int
    ) -> tuple[np.ndarray, float, bool, bool, dict[str, Any]]:
        c = self.sim.costs
        money = out.maintenance_cost + out.downtime_h * c.downtime_cost_per_h
        remaining_h = max(self.horizon_h - self._age(), 0)
        failure = (
            c.failure_cost + c.failure_cost_per_remaining_h * remaining_h if out.failed else 0.0
        )
        exposure_term = self.w_wbv * out.exposure
        reward = -exposure_term - (money + failure) / self.cost_scale
        self._last_rms = last["rms_vertical"]
        self._history.append((self._age(), self._pi(), self._last_rms, action))
        terminated = out.failed
        truncated = not terminated and self._age() >= self.horizon_h
        hours = max(out.hours, 1)
        info: dict[str, Any] = {
            "rms": out.rms_sum / hours,
            "aw": out.aw_sum / hours,
            "exposure": out.exposure,
            "reward_exposure": -exposure_term,
            "reward_cost": -(money + failure) / self.cost_scale,
        }
        info |= {f"cost_{label}": out.cost[label] for label in MAINTENANCE_LABELS.values()}
        info |= {
            "cost_downtime": out.downtime_h * c.downtime_cost_per_h,
            "cost_failure": failure,
            "downtime_h": out.downtime_h,
            "hours": out.hours,
            "hours_above_action": out.hours_above_action,
        }
        info |= {f"n_{label}": out.count[label] for label in MAINTENANCE_LABELS.values()}
        info |= {"pi": self._pi(), "shocks": out.shocks, "age_h": self._age()}
        return self._observation(), float(reward), terminated, truncated, info


class StrutMaintenanceEnv(_StrutEnvBase):
    """Decide, once per shift, what to do to the struts of an ageing haul truck.

    ## Description

    A CAT 793D-class truck is loaded by a large shovel (high-impact shovel loading, HISLO) every
    working hour; the shock reaches the operator's seat. Its struts age (performance index PI:
    power-law ageing between scheduled maintenance, Poisson shocks whose damage grows until a
    corrective repair) and the seat vibration changes with them. Each step is one decision
    epoch of ``decision_hours`` working hours. The truck's physics is the MuJoCo model of
    ``hislo.sims.truck.model`` (through its surrogate by default). The default strut model is
    ``hydropneumatic``: with the source's own one-to-one PI mapping (``linear``) the seat RMS
    *falls* as struts age (docs/truck.md), leaving failure cost as the only reason to maintain;
    the physical struts reproduce the source's rising trend.

    ## Action Space

    ``Discrete(4)``:

    | action | meaning | cost (default) | downtime |
    |---|---|---|---|
    | 0 | operate | 0 | 0 h |
    | 1 | scheduled maintenance (SM: nitrogen and oil service) | 1,500 | 2 h |
    | 2 | corrective maintenance (CM: repairs pending shock damage) | 15,000 | 12 h |
    | 3 | rebuild (all four struts as new) | 120,000 | 48 h |

    Maintenance happens at the start of the epoch; downtime is not working time.

    ## Observation Space

    ``Box(0, 1, (6,), float32)`` (``(7,)`` with ``observe_pi=True``), each entry scaled and
    clipped:

    | index | observation | unit | scale |
    |---|---|---|---|
    | 0 | hours since the last SM (or CM, which includes it) | h | / 200 |
    | 1 | hours since the last CM | h | / 5,000 |
    | 2 | hours since the last rebuild | h | / horizon |
    | 3 | pending (unrepaired) shocks on the worst strut | count | / max_pending_shocks |
    | 4 | last measured seat RMS (vertical, the source's metric) + N(0, rms_noise) | m/s² | / 10 |
    | 5 | truck age | h | / horizon |
    | 6 | true PI of the worst strut (only with observe_pi=True) | - | 1 |

    ## Rewards

    ``reward = -w_wbv * exposure - (maintenance cost + downtime cost + failure cost) / cost_scale``

    - exposure: over the epoch's working hours, one HISLO event per hour: the sum of the seat
      vertical RMS (``exposure_metric="rms"``, m/s² x events, the source's metric), of the ISO
      2631-1 ``aw`` (``"aw"``), or the hours with ``aw`` above the EU action value 0.5 m/s²
      (``"hours_above_action"``);
    - maintenance cost and downtime cost (``downtime_h * downtime_cost_per_h``);
    - failure cost when PI falls below ``pi_floor``: a fixed cost plus a cost per working hour
      left to the horizon (every reward is a cost, so without the second part ending the
      episode early would pay).

    ``info`` carries every term: ``rms``, ``aw`` (means over the epoch's hours), ``exposure``,
    ``reward_exposure``, ``reward_cost``, ``cost_sm``, ``cost_cm``, ``cost_rebuild``,
    ``cost_downtime``, ``cost_failure``, ``downtime_h``, ``hours``, ``hours_above_action``,
    ``n_sm``, ``n_cm``, ``n_rebuild``, ``pi``, ``shocks``, ``age_h``, so users can re-weight
    offline. The defaults are assumptions (``configs/env.yaml`` says which).

    ## Starting State

    New struts at age 0, or ``options={"age_h": H}`` at reset: a truck aged ``H`` hours under the
    40-hour schedule first.

    ## Episode End

    - Termination: the PI of a strut falls below ``pi_floor`` (strut failure), with its cost.
    - Truncation: the truck reaches ``horizon_h`` working hours (default 34,650, 7 years).

    ## Arguments

    ```python
    import gymnasium as gym
    env = gym.make("hislo.envs:hislo/StrutMaintenance-v0", decision_hours=8,
                   strut_model="hydropneumatic", observe_pi=False)
    ```

    | parameter | type | default | meaning |
    |---|---|---|---|
    | decision_hours | int | 8 | working hours per step (one shift) |
    | horizon_h | int | 34650 | episode length in working hours |
    | strut_model | str | "hydropneumatic" | "linear" (PI -> k, c) or "hydropneumatic" |
    | physics | str | "surrogate" | "surrogate" or "exact" (MuJoCo every hour) |
    | observe_pi | bool | False | add the true PI to the observation |
    | rms_noise_m_s2 | float | 0.05 | seat RMS sensor noise (standard deviation) |
    | w_wbv | float | 0.02 | weight of the exposure term |
    | exposure_metric | str | "rms" | "rms", "aw" or "hours_above_action" |
    | cost_scale | float | 1000 | money per reward unit |
    | pi_floor | float | 0.5 | strut failure threshold |
    | costs | dict | None | overrides of ``Costs`` fields |
    | ageing | dict | None | ``AgeingConfig`` fields |
    | truck | dict | None | ``TruckConfig`` fields |
    | render_mode | str | None | "rgb_array": a chart of PI, seat RMS and actions |

    ## Version History

    - v0: first version.
    """

    def __init__(self, *, decision_hours: int = 8, **kwargs: Any) -> None:
        _check_kwargs(type(self).__name__, kwargs)
        if int(decision_hours) != decision_hours or decision_hours < 1:
            raise ValueError(
                f"`decision_hours` must be a positive integer, got "
                f"{decision_hours}. Use 8 for one shift."
            )
        super().__init__(**kwargs)
        self.decision_hours = int(decision_hours)
        self.action_space = spaces.Discrete(len(Maintenance))

    def step(self, action: np.int64 | int) -> tuple[np.ndarray, float, bool, bool, dict[str, Any]]:
        a = int(as_action(action))
        out = StepOutcome()
        self.sim.maintain(a, out)
        hours = min(self.decision_hours, self.horizon_h - self._age())
        last = self.sim.work(max(hours, 1), out, self.exposure_metric)
        return self._finish(out, last, a)


class StrutMaintenanceIntervalEnv(_StrutEnvBase):
    """Choose the next scheduled-maintenance interval; CM and rebuild follow rules.

    ## Description

    The same truck and reward as ``hislo/StrutMaintenance-v0`` (see its documentation), framed
    as the source's question "which SM interval?". Each step the agent picks the hours until the
    next SM; the environment runs them hour by hour, repairing each shock by CM
    ``cm_delay_h`` hours after it arrives and rebuilding when the PI falls below
    ``rebuild_pi``, then performs the SM.

    ## Action Space

    ``Discrete(len(sm_intervals_h))``: index of the next SM interval (default 20, 30, 40, 60,
    80 working hours).

    ## Observation Space, Rewards, Starting State, Episode End

    As ``hislo/StrutMaintenance-v0``; a step's reward and ``info`` cover the whole interval.

    ## Arguments

    ```python
    env = gym.make("hislo.envs:hislo/StrutMaintenanceInterval-v0", sm_intervals_h=(20, 40, 80))
    ```

    | parameter | type | default | meaning |
    |---|---|---|---|
    | sm_intervals_h | tuple[int, ...] | (20, 30, 40, 60, 80) | the SM intervals to choose from |
    | cm_delay_h | int | 12 | hours from a shock to its CM |
    | rebuild_pi | float | 0.55 | rebuild when the PI falls below this |
    | (others) | | | as ``hislo/StrutMaintenance-v0`` |

    ## Version History

    - v0: first version.
    """

    def __init__(
        self,
        *,
        sm_intervals_h: tuple[int, ...] | list[int] = (20, 30, 40, 60, 80),
        cm_delay_h: int = 12,
        rebuild_pi: float = 0.55,
        **kwargs: Any,
    ) -> None:
        _check_kwargs(type(self).__name__, kwargs)
        intervals = tuple(sm_intervals_h)
        if not intervals:
            raise ValueError("`sm_intervals_h` is empty; give at least one interval, e.g. (40,)")
        if any(int(i) != i or i < 1 for i in intervals):
            raise ValueError(f"`sm_intervals_h` must be positive whole hours, got {intervals}")
        if int(cm_delay_h) != cm_delay_h or cm_delay_h < 0:
            raise ValueError(f"`cm_delay_h` must be a whole number >= 0, got {cm_delay_h}")
        super().__init__(**kwargs)
        if not self.sim.pi_floor < rebuild_pi < 1:
            raise ValueError(
                f"`rebuild_pi` must lie between pi_floor ({self.sim.pi_floor}) and "
                f"1, got {rebuild_pi}"
            )
        self.sm_intervals_h = tuple(int(i) for i in intervals)
        self.cm_delay_h = int(cm_delay_h)
        self.rebuild_pi = float(rebuild_pi)
        self.action_space = spaces.Discrete(len(self.sm_intervals_h))

    def step(self, action: np.int64 | int) -> tuple[np.ndarray, float, bool, bool, dict[str, Any]]:
        a = int(action)
        if not self.action_space.contains(a):
            raise ValueError(f"action must be 0..{len(self.sm_intervals_h) - 1}, got {action!r}")
        interval = self.sm_intervals_h[a]
        out = StepOutcome()
        state = self.sim.state
        assert state is not None
        last: dict[str, float] = {}
        worked = 0
        while worked < interval and self._age() < self.horizon_h and not out.failed:
            # Work up to the next rule-based event: the CM of a pending shock, or of the next
            # shock to arrive (the world knows when it will; the agent does not).
            pending = int(state.oldest_pending_shock_h[0])
            if pending >= 0:
                hours = max(1, self.cm_delay_h - pending)
            else:
                arrival = float(np.ceil(state.next_shock_h.min())) - self._age()
                hours = int(max(1.0, min(arrival + self.cm_delay_h, 1e9)))
            hours = min(hours, interval - worked, self.horizon_h - self._age())
            last = self.sim.work(hours, out, self.exposure_metric)
            worked += hours
            if state.oldest_pending_shock_h[0] >= self.cm_delay_h:
                self.sim.maintain(Maintenance.CM, out)
            if self._pi() < self.rebuild_pi:
                self.sim.maintain(Maintenance.REBUILD, out)
        if not out.failed and self._age() < self.horizon_h:
            self.sim.maintain(Maintenance.SM, out)
        return self._finish(out, last, a)
