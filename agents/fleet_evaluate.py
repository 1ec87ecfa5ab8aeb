"""Paired evaluation of fleet policies (``hislo/FleetMaintenance-v0``) on common random numbers.

Episode ``i`` of every policy is a fleet reset with seed ``seeds[i]``: the same trucks at the
same ages, each meeting the same shocks (a truck's shock arrivals do not depend on what is done
to it). Every policy's fleets are a block of one batched core (:class:`~hislo.envs.fleet_core.
FleetCore`), each policy predicting on its own block.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Any

import numpy as np

from hislo.agents.paired import FLEET_COST_PARTS
from hislo.agents.policy import MaintenancePolicy
from hislo.envs.config import FleetConfig
from hislo.envs.fleet_core import FLEET_INFO_KEYS, FleetCore
from hislo.sims.ageing.process import HOURS_PER_DAY, STRUT_LIFE_H
from hislo.sims.maintenance import MAINTENANCE_LABELS
from hislo.sims.workshop import QUEUED

FLEET_METRICS: tuple[str, ...] = (
    "total_cost",
    "cost_per_truck_life",
    "money_cost",
    "cost_shortfall",
    *(f"cost_{part}" for part in ("sm", "cm", "rebuild", "downtime", "queueing", "failure")),
    "cost_exposure",
    "shortfall_h",
    "utilisation",
    "wait_bay_h_per_truck",
    "lost_h_per_truck",
    "mean_rms",
    "n_sm",
    "n_cm",
    "n_rebuild",
    "failures",
    "requests_ignored",
)


@dataclass
class FleetEpisode:
    """Totals of one fleet episode."""

    total_cost: float
    """$ of the whole fleet over the episode (-return x cost_scale)."""
    cost_per_truck_life: float
    """``total_cost`` per truck and working hour, times a strut life (34,650 h)."""
    money_cost: float
    """Maintenance, downtime, failure and shortfall money (exposure's price left out)."""
    cost_shortfall: float
    cost_sm: float
    cost_cm: float
    cost_rebuild: float
    cost_downtime: float
    """$ of working hours lost in a bay (``cost_queueing`` is the rest of the downtime)."""
    cost_queueing: float
    """$ of working hours lost waiting for a bay, at the downtime price."""
    cost_failure: float
    cost_exposure: float
    """$ the reward charges for whole-body vibration: ``total_cost - money_cost``."""
    shortfall_h: float
    """Truck-hours below the production plan."""
    utilisation: float
    """The bays' busy share of their hours."""
    wait_bay_h_per_truck: float
    """Bay-hours (clock) a truck waited in the queue, per truck."""
    lost_h_per_truck: float
    """Working hours a truck did not haul (queued or in a bay), per truck."""
    mean_rms: float
    """Mean seat RMS over the hours hauled, m/s²."""
    n_sm: int
    n_cm: int
    n_rebuild: int
    failures: int
    requests_ignored: int
    trace: dict[str, list[float]] = field(default_factory=dict)


class _FleetTotals:
    """Per-episode sums over the steps of a block of fleets, and the trace of its first fleet:
    per shift (ending at ``t_h`` fleet working hours) the trucks hauling (mean over the shift's
    hours), the bays' utilisation, the trucks queued at its end, each truck's PI, and every job
    as ``[truck, action, start_h, end_h]`` (working hours: the bays' clock at the trucks' pace).
    """

    def __init__(self, n: int, first_fleet: int) -> None:
        self.ret = np.zeros(n)
        self.sums = {k: np.zeros(n) for k in FLEET_INFO_KEYS}
        self.steps = 0
        self.first_fleet = first_fleet
        self.trace: dict[str, Any] = {
            k: [] for k in ("t_h", "hauling", "utilisation", "queued", "pi_mean", "pi", "jobs")
        }

    def add(self, reward: np.ndarray, info: dict[str, np.ndarray], core: FleetCore) -> None:
        self.ret += reward
        for k in FLEET_INFO_KEYS:
            self.sums[k] += info[k]
        self.steps += 1
        f, n_trucks = self.first_fleet, core.n_trucks
        rows = slice(f * n_trucks, (f + 1) * n_trucks)
        t_end = float(core.t_h[f])
        t_start = float(self.trace["t_h"][-1]) if self.trace["t_h"] else 0.0
        # Bay-hours of the clock to working hours: a bay works workshop_hours_per_day a day.
        pace = HOURS_PER_DAY / core.config.workshop_hours_per_day
        for i in np.flatnonzero(core.last_started[rows]):
            action = int(core.job_action[rows][i])
            start = t_start + float(core.last_wait_h[rows][i]) * pace
            end = start + float(core.job_bay_h(action)) * pace
            self.trace["jobs"].append([int(i), action, start, end])
        for key, value in (
            ("t_h", t_end),
            ("hauling", info["hauling"][0]),
            ("utilisation", info["utilisation"][0]),
            ("queued", np.count_nonzero(core.status[rows] == QUEUED)),
            ("pi_mean", info["pi_mean"][0]),
        ):
            self.trace[key].append(float(value))
        self.trace["pi"].append(core.last_pi[rows].tolist())

    def episodes(self, config: FleetConfig, keep_trace: bool) -> list[FleetEpisode]:
        n, hours = config.n_trucks, config.horizon_h
        s = self.sums
        money = sum(s[f"cost_{label}"] for label in MAINTENANCE_LABELS.values())
        money = money + s["cost_downtime"] + s["cost_failure"] + s["cost_shortfall"]
        total = -self.ret * config.cost_scale
        parts = {f"cost_{label}": s[f"cost_{label}"] for label in MAINTENANCE_LABELS.values()}
        return [
            FleetEpisode(
                total_cost=float(total[i]),
                cost_per_truck_life=float(total[i] / (n * hours) * STRUT_LIFE_H),
                money_cost=float(money[i]),
                cost_shortfall=float(s["cost_shortfall"][i]),
                **{k: float(v[i]) for k, v in parts.items()},
                cost_downtime=float(s["cost_downtime"][i] - s["cost_queueing"][i]),
                cost_queueing=float(s["cost_queueing"][i]),
                cost_failure=float(s["cost_failure"][i]),
                cost_exposure=float(total[i] - money[i]),
                shortfall_h=float(s["shortfall_h"][i]),
                utilisation=float(s["utilisation"][i] / self.steps),
                wait_bay_h_per_truck=float(s["wait_bay_h"][i] / n),
                lost_h_per_truck=float(s["lost_h"][i] / n),
                mean_rms=float(s["rms"][i] / max(s["hours"][i], 1.0)),
                n_sm=int(s["n_sm"][i]),
                n_cm=int(s["n_cm"][i]),
                n_rebuild=int(s["n_rebuild"][i]),
                failures=int(s["failures"][i]),
                requests_ignored=int(s["requests_ignored"][i]),
                trace=self.trace if keep_trace and i == 0 else {},
            )
            for i in range(len(total))
        ]


def run_fleet_policies(
    env_kwargs: dict[str, Any] | None,
    policies: dict[str, MaintenancePolicy],
    seeds: list[int],
    keep_trace: bool = False,
    progress: bool = False,
) -> dict[str, list[FleetEpisode]]:
    """Every policy's fleets reset with ``seeds``, all in one batched core.

    :param keep_trace: keep each policy's first episode's trace (per shift: hauling trucks, bay
        utilisation, queue, mean PI).
    :param progress: a progress bar over the fleet's working hours (on a terminal only).
    """
    from tqdm import tqdm

    config = FleetConfig.from_kwargs(env_kwargs, "fleet", "hislo/FleetMaintenance-v0")
    n = len(seeds)
    names = list(policies)
    core = FleetCore(n * len(names), config)
    obs, _ = core.reset(np.arange(core.n_fleets), seed=[s for _ in names for s in seeds])
    blocks = [slice(j * n, (j + 1) * n) for j in range(len(names))]
    for j, name in enumerate(names):  # a true-state reference reads its trucks in the core
        if getattr(policies[name], "needs_state", False):
            rows = np.arange(j * n * config.n_trucks, (j + 1) * n * config.n_trucks)
            policies[name].attach(core, rows)
    totals = [_FleetTotals(n, block.start) for block in blocks]
    memory: list[Any] = [None] * len(names)
    start = np.ones(n, dtype=bool)
    bar = tqdm(total=config.horizon_h, unit="h", desc="fleets", disable=None if progress else True)
    while True:
        parts = []
        for j, name in enumerate(names):
            a, memory[j] = policies[name].predict(
                obs[blocks[j]], state=memory[j], episode_start=start.copy(), deterministic=True
            )
            parts.append(np.asarray(a).reshape(n, -1))
        start = np.zeros(n, dtype=bool)
        obs, reward, _, truncated, info = core.step(np.concatenate(parts))
        for t, block in zip(totals, blocks, strict=True):
            t.add(reward[block], {k: v[block] for k, v in info.items()}, core)
        bar.update(int(core.t_h.min()) - bar.n)
        if truncated.all():
            break
    bar.close()
    return {name: t.episodes(config, keep_trace) for name, t in zip(names, totals, strict=True)}


def fleet_markdown_table(report: dict[str, Any]) -> str:
    """A fleet comparison as a markdown table (means with 95 % intervals)."""
    kw = report["env_kwargs"] or "defaults"
    lines = [
        f"{report['episodes']} paired fleet episodes of {report['env_id']} from seed "
        f"{report['seed']}, env kwargs {kw}\n",
        "| policy | cost per truck-life $ | vs fixed-sm-40 | shortfall h | bay utilisation | "
        "queue h per truck | lost h per truck | SM | CM | rebuild | failures |",
        "|" + "---|" * 11,
    ]
    paired_vs = report.get("paired_vs_fixed_sm_40", {})
    for name, s in report["policies"].items():
        c = s["cost_per_truck_life"]
        ratio = paired_vs.get(name, {}).get("total_cost", {}).get("ratio_of_means")
        rel = f"{ratio:.3f}x" if ratio is not None else "1"
        lines.append(
            f"| {name} | {c['mean']:,.0f} [{c['ci95'][0]:,.0f}, {c['ci95'][1]:,.0f}] | {rel} | "
            f"{s['shortfall_h']['mean']:,.0f} | {s['utilisation']['mean']:.2f} | "
            f"{s['wait_bay_h_per_truck']['mean']:,.0f} | {s['lost_h_per_truck']['mean']:,.0f} | "
            f"{s['n_sm']['mean']:.0f} | {s['n_cm']['mean']:.0f} | {s['n_rebuild']['mean']:.1f} | "
            f"{s['failures']['mean']:.1f} |"
        )
    return "\n".join(lines) + "\n"


def fleet_figures(report: dict[str, Any], traces: dict[str, Any]) -> list[tuple[str, Any]]:
    """(file name, figure): the cost per truck-life of each policy's episodes; hauling trucks
    and bay utilisation over one episode."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    names = list(report["policies"])
    per = report["per_episode"]
    fig1, ax = plt.subplots(figsize=(8, 4))
    ax.boxplot([[e["cost_per_truck_life"] for e in per[n]] for n in names], tick_labels=names)
    ax.set_ylabel("cost per truck-life $")
    ax.tick_params(axis="x", rotation=20, labelsize=7)
    ax.grid(alpha=0.3)
    fig1.tight_layout()
    fig2, bx = plt.subplots(2, 1, figsize=(10, 6), sharex=True)
    for n in names:
        t = traces[n]
        bx[0].plot(t["t_h"], t["hauling"], lw=0.7, label=n)
        bx[1].plot(t["t_h"], t["utilisation"], lw=0.7, label=n)
    bx[0].set_ylabel("trucks hauling (mean over the shift)")
    bx[1].set_ylabel("bay utilisation")
    bx[1].set_xlabel("fleet working hours")
    bx[0].legend(fontsize=7)
    fig2.tight_layout()
    return [("distributions.png", fig1), ("episode.png", fig2)]


__all__ = [
    "FLEET_COST_PARTS",
    "FLEET_METRICS",
    "FleetEpisode",
    "fleet_figures",
    "fleet_markdown_table",
    "run_fleet_policies",
]
