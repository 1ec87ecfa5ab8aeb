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

from hislo.envs.config import EnvConfig, arguments_table
from hislo.envs.core import Framing, StrutMaintenanceCore, info_row
from hislo.envs.observation import markdown_table as observation_table
from hislo.sims.ageing.process import Maintenance
from hislo.sims.maintenance import Costs, MaintenanceSim


class _StrutEnvBase(gym.Env[np.ndarray, np.int64]):
    """Gymnasium's API over a :class:`~hislo.envs.core.StrutMaintenanceCore` of one truck."""

    metadata = {"render_modes": ["rgb_array"], "render_fps": 4}  # noqa: RUF012 (gymnasium API)
    framing: Framing = "shift"

    def __init__(self, *, render_mode: str | None = None, **kwargs: Any) -> None:
        config = EnvConfig.from_kwargs(kwargs, self.framing, type(self).__name__, {"render_mode"})
        if render_mode is not None and render_mode not in self.metadata["render_modes"]:
            raise ValueError(f"`render_mode` must be None or 'rgb_array', got {render_mode!r}")
        self.core = StrutMaintenanceCore(1, config)
        self.render_mode = render_mode
        self.observation_space = spaces.Box(0.0, 1.0, shape=(self.core.n_obs,), dtype=np.float32)
        self.action_space = spaces.Discrete(self.core.n_actions)
        self._history: list[tuple[int, float, float, int]] = []

    @property
    def config(self) -> EnvConfig:
        """The env's settings (every keyword argument, validated)."""
        return self.core.config

    @property
    def sim(self) -> MaintenanceSim:
        """This truck's simulation (the true state)."""
        return self.core.sim

    # -- gymnasium API -------------------------------------------------------------------------
    def reset(
        self, *, seed: int | None = None, options: dict[str, Any] | None = None
    ) -> tuple[np.ndarray, dict[str, Any]]:
        super().reset(seed=seed)
        options = options or {}
        unknown = set(options) - {"age_h"}
        if unknown:
            raise ValueError(f"unknown reset option(s) {sorted(unknown)}; known: age_h")
        age_h = options.get("age_h")
        obs, info = self.core.reset([0], [self.np_random], None if age_h is None else int(age_h))
        self._history = [(self._age(), self._pi(), float(self.core.last_rms_m_s2[0]), 0)]
        return obs[0], {"pi": float(info["pi"][0]), "age_h": int(info["age_h"][0])}

    def step(self, action: np.int64 | int) -> tuple[np.ndarray, float, bool, bool, dict[str, Any]]:
        obs, reward, terminated, truncated, info = self.core.step(np.array([action]))
        row = info_row(info, 0)
        self._history.append(
            (row["age_h"], row["pi"], float(self.core.last_rms_m_s2[0]), int(action))
        )
        return obs[0], float(reward[0]), bool(terminated[0]), bool(truncated[0]), row

    def action_masks(self) -> np.ndarray:
        """Which actions do something now (sb3-contrib's MaskablePPO asks for this): CM only
        with a pending shock; every interval in the interval framing."""
        return self.core.action_masks()[0]

    def render(self) -> np.ndarray | None:
        if self.render_mode != "rgb_array":
            return None
        from hislo.envs.render import history_chart, with_truck_frame

        chart = history_chart(self._history, self.core.config.horizon_h)
        return with_truck_frame(chart, self.core.sim.truck, self._pi())

    def _pi(self) -> float:
        return float(self.core.pi[0])

    def _age(self) -> int:
        return int(self.core.age_h[0])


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

    {actions}

    Maintenance happens at the start of the epoch; downtime is not working time.

    ## Observation Space

    ``Box(0, 1, (6,), float32)`` (one more with ``observe_pi=True``, two more with
    ``observe_trend=True``, in that order), each entry scaled and clipped:

    {observation}

    ``+1``, ``+2`` come after the entries above. They are computed from the observations so
    far (:class:`~hislo.envs.observation.ObservedTrend`): memory for a policy that sees one
    observation at a time, not information the default observation lacks.

    ## Rewards

    ``reward = -w_wbv * exposure - (maintenance cost + downtime cost + failure cost) / cost_scale``

    - exposure: over the epoch's working hours, one HISLO event per hour: the sum of the seat
      vertical RMS (``exposure_metric="rms"``, m/s² x events, the source's metric) or of the ISO
      2631-1 ``aw`` (``"aw"``); or, over the operator days (8 working hours) that end in the
      epoch, the daily A(8) above the EU action value 0.5 m/s² (``"a8_excess"``) or the daily
      VDV above 9.1 m/s^1.75 (``"vdv_excess"``), composed as ISO 2631-1 does
      (:mod:`hislo.sims.wbv.daily`; ``background_aw_m_s2`` adds haul-road driving; the day
      still open when the episode ends is not scored);
    - maintenance cost and downtime cost (``downtime_h * downtime_cost_per_h``);
    - failure cost when PI falls below ``pi_floor``: a fixed cost plus a cost per working hour
      left to the horizon (every reward is a cost, so without the second part ending the
      episode early would pay).

    ``info`` carries every term: ``rms``, ``aw`` (means over the epoch's hours), ``exposure``,
    ``reward_exposure``, ``reward_cost``, ``cost_sm``, ``cost_cm``, ``cost_rebuild``,
    ``cost_downtime``, ``cost_failure``, ``downtime_h``, ``hours``, the operator days ended
    (``days``) with the sums of their A(8) and VDV (``a8_sum``, ``vdv_sum``), the days above
    each action value (``days_a8_above_action``, ``days_vdv_above_action``) and the excesses
    (``a8_excess``, ``vdv_excess``), ``n_sm``, ``n_cm``, ``n_rebuild``, ``pi``, ``shocks``,
    ``age_h``, so users can re-weight offline. The defaults are assumptions
    (``configs/env.yaml`` says which).

    ## Starting State

    New struts at age 0, or ``options={"age_h": H}`` at reset: a truck aged ``H`` hours under the
    40-hour schedule first. With ``start_age_max_h > 0`` every reset without that option draws
    ``H`` uniformly from ``0..start_age_max_h`` (for training; evaluate from 0).

    ## Episode End

    - Termination: the PI of a strut falls below ``pi_floor`` (strut failure), with its cost.
    - Truncation: the truck reaches ``horizon_h`` working hours (default 34,650, 7 years).

    ## Arguments

    ```python
    import gymnasium as gym
    env = gym.make("hislo.envs:hislo/StrutMaintenance-v0", decision_hours=8,
                   strut_model="hydropneumatic", observe_pi=False)
    ```

    {arguments}

    ## Vector Environments

    ``gymnasium.make_vec(id, num_envs=N, vectorization_mode="vector_entry_point")`` steps N
    trucks in one numpy core (:mod:`hislo.envs.vector`; ``AutoresetMode.SAME_STEP``), and
    ``hislo.envs.make_sb3_vec_env(id, N, seed)`` gives the same trucks as a stable-baselines3
    ``VecEnv``: truck ``i`` of a batch reset with seed ``s`` is this env reset with ``s + i``,
    bit for bit.

    ## Version History

    - v0: first version (the seat-metric table's look-up changed in place: costs moved by about
      2e-6; the trajectories, shocks and seeding are unchanged).
    """

    framing: Framing = "shift"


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

    {arguments}

    ## Vector Environments, Version History

    As ``hislo/StrutMaintenance-v0``.
    """

    framing: Framing = "interval"


ACTION_MEANINGS: dict[Maintenance, str] = {
    Maintenance.OPERATE: "operate",
    Maintenance.SM: "scheduled maintenance (SM: nitrogen and oil service)",
    Maintenance.CM: "corrective maintenance (CM: repairs pending shock damage)",
    Maintenance.REBUILD: "rebuild (all four struts as new)",
}
"""What each action of the per-shift env does (its docstring's action table)."""


def action_table() -> str:
    """The per-shift env's actions with their default money and downtime (``Costs``)."""
    costs = Costs()
    rows = ["| action | meaning | cost (default) | downtime |", "|---|---|---|---|"]
    for action, meaning in ACTION_MEANINGS.items():
        money, downtime_h = costs.price(action)
        rows.append(f"| {int(action)} | {meaning} | {money:,.0f} | {downtime_h:g} h |")
    return "\n".join(rows)


def _document(env: type[_StrutEnvBase]) -> None:
    """Fill an env docstring's tables from the definitions they show: the actions, the
    observation and the arguments (:class:`~hislo.envs.config.EnvConfig`)."""
    tables = {
        "{actions}": action_table(),
        "{observation}": observation_table(),
        "{arguments}": arguments_table(env.framing, "a chart of PI, seat RMS and actions"),
    }
    doc = env.__doc__ or ""
    for placeholder, table in tables.items():
        doc = doc.replace(placeholder, table.replace("\n", "\n    "))
    env.__doc__ = doc


_document(StrutMaintenanceEnv)
_document(StrutMaintenanceIntervalEnv)
