"""The fleet environment: a mine's haul trucks sharing a workshop, against a production plan.

``FleetMaintenanceEnv`` (Gymnasium, ``hislo/FleetMaintenance-v0``) and ``FleetParallelEnv``
(PettingZoo, one agent per truck) are two faces of one :class:`~hislo.envs.fleet_core.
FleetCore` of one fleet: the same seed gives the same numbers through both.
"""

from __future__ import annotations

from typing import Any

import gymnasium as gym
import numpy as np
from gymnasium import spaces

from hislo.envs.config import FleetConfig, arguments_table
from hislo.envs.fleet_core import (
    FLEET_INFO_KEYS,
    FLEET_OBSERVATION,
    WORKSHOP_OBSERVATION,
    FleetCore,
)
from hislo.envs.observation import markdown_table as truck_observation_table


def _fleet_info(info: dict[str, np.ndarray], k: int = 0) -> dict[str, float]:
    """Fleet ``k``'s info as plain floats."""
    return {key: float(info[key][k]) for key in FLEET_INFO_KEYS}


class FleetMaintenanceEnv(gym.Env[np.ndarray, np.ndarray]):
    """Decide, once per shift, what each truck of a fleet does, sharing one workshop.

    ## Description

    A fleet of ``n_trucks`` haul trucks, each the truck of ``hislo/StrutMaintenance-v0`` (its
    ageing struts, seat vibration under HISLO and action money), started at ages spread over the
    strut life. What couples them: a workshop of ``n_bays`` bays that works
    ``workshop_hours_per_day`` hours a day while the trucks work 15 (so an 8-hour shift is
    ``8 * workshop_hours_per_day / 15`` bay-hours of each bay), and a production plan of
    ``trucks_required`` trucks hauling every working hour. Unlike the single truck:

    - downtime is physical: a truck sent to the workshop stops hauling, waits in the queue for a
      bay, holds it for its job's downtime hours (bay hours; a job carries over from shift to
      shift) and hauls the rest of the shift it comes back in; while away it neither ages nor
      meets shocks;
    - the queue is served by the priority each request gives (a higher level first), first come
      first served among equals (this shift's requests in truck order);
    - a failed strut does not end the episode: the truck is recovered and rebuilt (its failure
      cost, then a rebuild ahead of every request in the queue) and returns;
    - every truck-hour below the plan costs ``shortfall_cost_per_h`` (a failure's lost hours are
      priced so, not per remaining hour).

    ## Action Space

    ``MultiDiscrete([4, n_priorities] * n_trucks)``: per truck, its choice (0 operate, 1 SM,
    2 CM, 3 rebuild; as the single env) and the priority level of its request. The choice of a
    truck already in the queue or a bay is ignored (counted in ``info["requests_ignored"]``); so
    is a priority with operate. A choice the masks forbid is legal and does what it says (a CM
    with no pending shock is a CM: the checkers sample without masks).

    ## Observation Space

    ``Box(0, 1, (n_trucks * (n_truck + 3) + 5,), float32)``: for each truck, the single env's
    observation (its entries and options, with the strut life as the age scale) then its
    workshop entries; after every truck, the fleet's entries.

    Each truck's own entries:

    {truck_observation}

    Then, per truck, and after all trucks, the fleet:

    {workshop_observation}

    ## Rewards

    ``reward = -w_wbv * sum of exposure - (sum of money + shortfall) / cost_scale``, the fleet's
    cost shared by its trucks: each truck's maintenance money when its job starts, its downtime
    cost (``downtime_cost_per_h`` for every working hour it does not haul, queued or in a bay),
    its failure cost, its exposure over the hours it hauled (as the single env), and the plan's
    shortfall (``shortfall_cost_per_h`` for every truck-hour below ``trucks_required``).
    ``info`` carries every term, per fleet: {info_keys}.

    ## Starting State

    Each truck at an age drawn uniformly from ``0..start_age_max_h`` working hours, aged under
    the 40-hour schedule first; the workshop empty.

    ## Episode End

    - Termination: never (a failed truck is rebuilt).
    - Truncation: the fleet reaches ``horizon_h`` working hours (default a year, 4,950).

    ## Arguments

    ```python
    import gymnasium as gym
    env = gym.make("hislo.envs:hislo/FleetMaintenance-v0", n_trucks=16, n_bays=1)
    ```

    {arguments}

    ``action_masks()`` gives sb3-contrib's MaskablePPO the flat mask of the MultiDiscrete space
    (per truck its 4 choices, then its priority levels); ``info["action_masks"]`` carries it too.

    ## Version History

    - v0: first version.
    """

    metadata = {"render_modes": []}  # noqa: RUF012 (gymnasium API)

    def __init__(self, **kwargs: Any) -> None:
        config = FleetConfig.from_kwargs(kwargs, "fleet", type(self).__name__)
        self.core = FleetCore(1, config)
        n, p = config.n_trucks, config.n_priorities
        self.observation_space = spaces.Box(0.0, 1.0, shape=(self.core.n_obs,), dtype=np.float32)
        self.action_space = spaces.MultiDiscrete(np.array([len(ACTIONS), p] * n, dtype=np.int64))

    @property
    def config(self) -> FleetConfig:
        """The env's settings (every keyword argument, validated)."""
        return self.core.config

    def reset(
        self, *, seed: int | None = None, options: dict[str, Any] | None = None
    ) -> tuple[np.ndarray, dict[str, Any]]:
        super().reset(seed=seed)
        if options:
            raise ValueError(f"unknown reset option(s) {sorted(options)}; the fleet takes none")
        obs, info = self.core.reset([0], rngs=[self.np_random])
        return obs[0], {"age_h": info["age_h"][0], "action_masks": self.action_masks()}

    def step(self, action: np.ndarray) -> tuple[np.ndarray, float, bool, bool, dict[str, Any]]:
        obs, reward, terminated, truncated, info = self.core.step(np.asarray(action)[None])
        row: dict[str, Any] = _fleet_info(info)
        row["action_masks"] = self.action_masks()
        return obs[0], float(reward[0]), bool(terminated[0]), bool(truncated[0]), row

    def action_masks(self) -> np.ndarray:
        """Which entries of the MultiDiscrete action do something now (flat)."""
        return self.core.action_masks()[0]


ACTIONS = ("operate", "sm", "cm", "rebuild")


def _table(rows: tuple[tuple[str, str, str], ...], start: str) -> str:
    lines = ["| entry | observation | unit | scale |", "|---|---|---|---|"]
    lines += [f"| {start}{k + 1} | {m} | {u} | {s} |" for k, (m, u, s) in enumerate(rows)]
    return "\n".join(lines)


def _document() -> None:
    tables = {
        "{truck_observation}": truck_observation_table(),
        "{workshop_observation}": _table(WORKSHOP_OBSERVATION, "truck +")
        + "\n"
        + "\n".join(line for line in _table(FLEET_OBSERVATION, "fleet +").splitlines()[2:]),
        "{info_keys}": ", ".join(f"``{k}``" for k in FLEET_INFO_KEYS),
        "{arguments}": arguments_table("fleet"),
    }
    doc = FleetMaintenanceEnv.__doc__ or ""
    for placeholder, table in tables.items():
        doc = doc.replace(placeholder, table.replace("\n", "\n    "))
    FleetMaintenanceEnv.__doc__ = doc


_document()
