"""A whole strut life: one truck aged hour by hour, one HISLO evaluation per working hour.

This is the source's Figure 7.7 computed instead of extrapolated from 600 hours: the ageing
process gives the PI of every hour, the strut model turns it into struts, the truck (exact, or
its surrogate) gives the seat metrics of a HISLO event at that hour.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import pandas as pd

from hislo.sims.ageing.config import AgeingConfig
from hislo.sims.ageing.process import AgeingProcess, FixedSchedule, Maintenance, Policy
from hislo.sims.errors import HisloInputError, NoStaticEquilibriumError, SimulationDivergedError
from hislo.sims.truck.model import Truck
from hislo.sims.truck.surrogate import METRICS, SeatSurrogate, exact_metrics, state_variants

EXACT_CHUNK = 128
"""Exact events per ``mujoco.rollout`` batch of a life (tuned: docs/benchmarks.md)."""


@dataclass
class StrutLife:
    """Hourly history of one truck: PI, struts and seat metrics, as a table."""

    table: pd.DataFrame
    exact: bool

    def summary(self) -> dict[str, object]:
        """Start, end and change of the seat metrics, maintenance counts."""
        t = self.table
        first, last = t.iloc[0], t.iloc[-1]
        out: dict[str, object] = {
            "hours": int(t["t_h"].iloc[-1]),
            "exact": self.exact,
            "pi_start": float(first["pi"]),
            "pi_end": float(last["pi"]),
            "pi_min": float(t["pi"].min()),
            "n_sm": int(t["sm"].sum()),
            "n_cm": int(t["cm"].sum()),
            "n_rebuild": int(t["rebuild"].sum()),
        }
        for m in METRICS:
            out[f"{m}_start"] = float(first[m])
            out[f"{m}_end"] = float(last[m])
            out[f"{m}_mean"] = float(t[m].mean())
            out[f"{m}_change"] = float(last[m] / first[m] - 1.0)
        return out


def age_one_truck(
    hours: int, policy: Policy, rng: np.random.Generator, config: AgeingConfig | None = None
) -> pd.DataFrame:
    """PI and maintenance of one truck at the end of every working hour (before the next).

    The truck's process is a per-truck one (its streams spawned from ``rng`` as a shared
    process spawns them), so it steps in the compiled loops: the same numbers as the numpy
    process, about 2.5 times as fast."""
    process = AgeingProcess(config or AgeingConfig(), [rng])
    state = process.new_state(1)
    pi = np.empty((hours + 1, process.config.n_struts))
    shock = np.empty((hours + 1, process.config.n_struts))
    actions = np.zeros(hours + 1, dtype=np.int8)
    pi[0], shock[0] = state.pi[0], state.loss_shock[0]
    for h in range(1, hours + 1):
        process.advance_hour(state)
        act = policy(state)
        process.apply(state, act)
        actions[h] = act[0]
        pi[h], shock[h] = state.pi[0], state.loss_shock[0]
    frame = pd.DataFrame({"t_h": np.arange(hours + 1), "pi": pi.mean(axis=1)})
    frame["loss_shock"] = shock.mean(axis=1)
    frame["sm"] = actions == Maintenance.SM
    frame["cm"] = actions == Maintenance.CM
    frame["rebuild"] = actions == Maintenance.REBUILD
    return frame


def strut_life(
    truck: Truck,
    hours: int,
    policy: Policy | None = None,
    rng: np.random.Generator | int | None = 0,
    ageing: AgeingConfig | None = None,
    exact: bool = False,
    surrogate: SeatSurrogate | None = None,
    progress: bool = False,
) -> StrutLife:
    """Age one truck for ``hours`` and score a HISLO event at every hour.

    :param truck: the truck; its strut model decides how PI becomes struts
        (:meth:`~hislo.sims.struts.base.StrutModel.state`).
    :param hours: working hours (34,650 for 7 years).
    :param policy: maintenance policy; default SM every 40 h, CM 12 h after a shock.
    :param rng: generator or seed.
    :param ageing: ageing process parameters.
    :param exact: run the MuJoCo model at every hour instead of the surrogate.
    :param surrogate: a prebuilt surrogate (built here when needed and not given).
    :param progress: progress bar for the exact runs.
    """
    gen = rng if isinstance(rng, np.random.Generator) else np.random.default_rng(rng)
    frame = age_one_truck(hours, policy or FixedSchedule(), gen, ageing)
    return _score([frame], truck, exact, surrogate, progress)[0]


def fleet_life(
    truck: Truck,
    hours: int,
    n_trucks: int,
    policy: Policy | None = None,
    seed: int = 0,
    ageing: AgeingConfig | None = None,
    exact: bool = False,
    surrogate: SeatSurrogate | None = None,
    progress: bool = False,
) -> list[StrutLife]:
    """:func:`strut_life` of ``n_trucks`` trucks, truck ``i`` seeded ``seed + i`` (truck 0 is
    the one-truck life of ``seed``); the exact events of all trucks go to the engine in force
    as one list (:func:`~hislo.sims.truck.engine.use_engine`), so a cluster works on every
    truck at once.

    :param n_trucks: trucks, at least 1.
    :param seed: seed of truck 0.
    """
    if n_trucks < 1:
        raise ValueError(f"`n_trucks` must be at least 1, got {n_trucks}")
    frames = [
        age_one_truck(hours, policy or FixedSchedule(), np.random.default_rng(seed + i), ageing)
        for i in range(n_trucks)
    ]
    return _score(frames, truck, exact, surrogate, progress)


def _event_hours(
    frames: list[pd.DataFrame], error: NoStaticEquilibriumError | SimulationDivergedError
) -> str:
    """The truck hours of a life's exact events that failed (numbered in ``frames``' order)."""
    runs = error.runs if isinstance(error, SimulationDivergedError) else [error.run]
    if None in runs:
        return "an exact HISLO event of the life"
    starts = np.cumsum([0, *(len(f) for f in frames)])
    places = []
    for run in runs[:3]:
        k = int(np.searchsorted(starts, run, side="right")) - 1
        row = frames[k].iloc[int(run) - int(starts[k])]
        truck = f"truck {k}, " if len(frames) > 1 else ""
        places.append(f"{truck}hour {int(row['t_h'])} (PI {float(row['pi']):.3f})")
    more = f" and {len(runs) - 3} more" if len(runs) > 3 else ""
    return f"the exact HISLO event at {', '.join(places)}{more}"


def _score(
    frames: list[pd.DataFrame],
    truck: Truck,
    exact: bool,
    surrogate: SeatSurrogate | None,
    progress: bool,
) -> list[StrutLife]:
    """Strut columns and seat metrics of every hour of every truck's aged frame."""
    states = [
        truck.strut_model.state(f["pi"].to_numpy(), f["loss_shock"].to_numpy()) for f in frames
    ]
    every = np.concatenate(states)
    if exact:
        try:
            metrics = exact_metrics(truck, state_variants(truck, every), EXACT_CHUNK, progress)
        except (NoStaticEquilibriumError, SimulationDivergedError) as e:
            raise HisloInputError(f"{_event_hours(frames, e)}: {e.why}") from e
    else:
        metrics = (surrogate or SeatSurrogate.build(truck))(every)
    lives, start = [], 0
    for frame, state in zip(frames, states, strict=True):
        # The one link from ageing to struts, the truck's strut model's.
        for name, column in truck.strut_model.columns(state).items():
            frame[name] = column
        for m in METRICS:
            frame[m] = metrics[m][start : start + len(frame)]
        start += len(frame)
        lives.append(StrutLife(table=frame, exact=exact))
    return lives
