"""Evaluate maintenance policies on the same shock sequences (common random numbers).

Episode ``i`` of every policy is reset with seed ``seed + i``: the ageing process draws its shocks
from a stream that does not depend on the actions, so policies meet the same shocks and their
results can be compared pair by pair.
"""

from __future__ import annotations

from dataclasses import asdict, dataclass, field
from typing import Any

import gymnasium as gym
import numpy as np

import hislo.envs  # noqa: F401  (registers the environments)
from hislo.agents.paired import (
    COST_PARTS,
    METRICS,
    REFERENCE,
    SCHEMA,
    SCHEMA_VERSION,
    ci95,
    compact,
    paired,
    summarise,
)
from hislo.agents.policy import MaintenancePolicy
from hislo.sims.maintenance import MAINTENANCE_LABELS

ENV_ID = "hislo.envs:hislo/StrutMaintenance-v0"
INTERVAL_ENV_ID = "hislo.envs:hislo/StrutMaintenanceInterval-v0"
TRACE_KEYS = ("age_h", "pi", "rms", "action", "shocks")
"""Per step of a kept episode: truck age h, PI, seat RMS m/s², action, shocks arrived."""


@dataclass
class Episode:
    """Totals of one episode; ``trace`` (age, PI, RMS, action per step) when kept."""

    total_cost: float
    money_cost: float
    mean_rms: float
    mean_aw: float
    mean_a8: float
    """Mean daily A(8) of the operator days, m/s² (:mod:`hislo.sims.wbv.daily`)."""
    mean_vdv: float
    """Mean daily VDV of the operator days, m/s^1.75."""
    days_vdv_above_action: int
    n_sm: int
    n_cm: int
    n_rebuild: int
    downtime_h: float
    failed: bool
    cost_sm: float = 0.0
    """$ of scheduled maintenance (and the other ``cost_*``: the parts of ``total_cost``)."""
    cost_cm: float = 0.0
    cost_rebuild: float = 0.0
    cost_downtime: float = 0.0
    cost_failure: float = 0.0
    cost_exposure: float = 0.0
    """$ the reward charges for whole-body vibration: ``total_cost - money_cost``."""
    trace: dict[str, list[float]] = field(default_factory=dict)


class _Totals:
    """Per-episode sums over the steps of ``n`` episodes run side by side (a batched core), or
    of one (a gymnasium env): every :class:`Episode` field from the step infos."""

    _SUMS = ("a8_sum", "vdv_sum", "downtime_h")
    _COUNTS = ("hours", "days", "days_vdv_above_action", "n_sm", "n_cm", "n_rebuild")
    _MONEY = (
        *(f"cost_{label}" for label in MAINTENANCE_LABELS.values()),
        "cost_downtime",
        "cost_failure",
    )

    def __init__(self, n: int, keep_trace: bool) -> None:
        self.ret, self.money, self.rms, self.aw = (np.zeros(n) for _ in range(4))
        self.sums = {k: np.zeros(n) for k in self._SUMS}
        self.counts = {k: np.zeros(n, dtype=np.int64) for k in self._COUNTS}
        self.parts = {k: np.zeros(n) for k in self._MONEY}
        self.failed = np.zeros(n, dtype=bool)
        self.keep_trace = keep_trace
        self.trace: dict[str, list[float]] = {k: [] for k in TRACE_KEYS}

    def add(
        self,
        live: np.ndarray,
        actions: np.ndarray,
        reward: np.ndarray,
        term: np.ndarray,
        info: dict[str, Any],
    ) -> None:
        """One step; only the episodes still ``live`` count it."""
        get = {k: np.asarray(v, dtype=np.float64).reshape(-1) for k, v in info.items()}
        self.ret[live] += np.asarray(reward, dtype=np.float64).reshape(-1)[live]
        self.money[live] += np.sum([get[k] for k in self._MONEY], axis=0)[live]
        for k in self._MONEY:
            self.parts[k][live] += get[k][live]
        self.rms[live] += (get["rms"] * get["hours"])[live]
        self.aw[live] += (get["aw"] * get["hours"])[live]
        for k in self._SUMS:
            self.sums[k][live] += get[k][live]
        for k in self._COUNTS:
            self.counts[k][live] += get[k][live].astype(np.int64)
        self.failed |= np.asarray(term, dtype=bool).reshape(-1) & live
        if self.keep_trace and live[0]:
            for key, value in (
                ("age_h", get["age_h"][0]),
                ("pi", get["pi"][0]),
                ("rms", get["rms"][0]),
                ("action", actions[0]),
                ("shocks", get["shocks"][0]),
            ):
                self.trace[key].append(float(value))

    def episodes(self, cost_scale: float) -> list[Episode]:
        hours = np.maximum(self.counts["hours"], 1)
        days = np.maximum(self.counts["days"], 1)
        return [
            Episode(
                total_cost=float(-self.ret[i] * cost_scale),
                money_cost=float(self.money[i]),
                mean_rms=float(self.rms[i] / hours[i]),
                mean_aw=float(self.aw[i] / hours[i]),
                mean_a8=float(self.sums["a8_sum"][i] / days[i]),
                mean_vdv=float(self.sums["vdv_sum"][i] / days[i]),
                days_vdv_above_action=int(self.counts["days_vdv_above_action"][i]),
                n_sm=int(self.counts["n_sm"][i]),
                n_cm=int(self.counts["n_cm"][i]),
                n_rebuild=int(self.counts["n_rebuild"][i]),
                downtime_h=float(self.sums["downtime_h"][i]),
                failed=bool(self.failed[i]),
                **{k: float(v[i]) for k, v in self.parts.items()},
                cost_exposure=float(-self.ret[i] * cost_scale - self.money[i]),
                trace=self.trace if self.keep_trace and i == 0 else {},
            )
            for i in range(len(self.ret))
        ]


def run_episode(
    env: gym.Env,
    policy: MaintenancePolicy,
    seed: int,
    keep_trace: bool = False,
) -> Episode:
    """One episode of ``policy`` from ``reset(seed=seed)``."""
    obs, _ = env.reset(seed=seed)
    totals = _Totals(1, keep_trace)
    live = np.ones(1, dtype=bool)
    # SB3's recurrent convention: a policy with a memory gets it back with the episode's start.
    memory, start = None, np.ones(1, dtype=bool)
    while live[0]:
        action, memory = policy.predict(obs, state=memory, episode_start=start, deterministic=True)
        start = np.zeros(1, dtype=bool)
        a = int(np.asarray(action).item())
        obs, reward, term, trunc, info = env.step(a)
        totals.add(live, np.array([a]), np.array([reward]), np.array([term]), info)
        live[0] = not (term or trunc)
    return totals.episodes(env.unwrapped.config.cost_scale)[0]  # type: ignore[attr-defined]


def run_episodes(
    env_id: str,
    env_kwargs: dict[str, Any] | None,
    policy: MaintenancePolicy,
    seeds: list[int],
    keep_trace: bool = False,
) -> list[Episode]:
    """Episodes of ``policy`` from seeds ``seeds``, all trucks stepped together in one batched
    core: episode ``i`` is :func:`run_episode` with seed ``seeds[i]`` (the same shocks, costs
    and totals; the core's trucks are independent). The policy gets a batch of observations.
    A policy that must see its environment (``needs_env = True``) runs episode by episode.

    :param keep_trace: keep the trace of the first episode.
    """
    return run_policies(env_id, env_kwargs, {"policy": policy}, seeds, keep_trace)["policy"]


def run_policies(
    env_id: str,
    env_kwargs: dict[str, Any] | None,
    policies: dict[str, MaintenancePolicy],
    seeds: list[int],
    keep_trace: bool = False,
    progress: bool = False,
) -> dict[str, list[Episode]]:
    """:func:`run_episodes` of every policy, all of them in one batched core.

    The core holds one block of ``len(seeds)`` trucks per policy (truck ``i`` of each block
    seeded ``seeds[i]``); each policy predicts on its own block, the batch it would get alone,
    so every episode is the one :func:`run_episodes` gives, and a grid of schedules costs about
    one policy's steps, not one run per schedule.

    :param keep_trace: keep the trace of each policy's first episode.
    :param progress: a progress bar over working hours (shown on a terminal only).
    """
    from gymnasium.utils import seeding
    from tqdm import tqdm

    from hislo.envs.config import EnvConfig
    from hislo.envs.core import StrutMaintenanceCore
    from hislo.envs.ids import framing_of

    config = EnvConfig.from_kwargs(env_kwargs, framing_of(env_id), env_id)
    out: dict[str, list[Episode]] = {}
    for name, policy in policies.items():
        if getattr(policy, "needs_env", False):
            env = getattr(policy, "env", None) or make_env(env_kwargs, env_id)
            out[name] = [
                run_episode(env, policy, s, keep_trace and i == 0) for i, s in enumerate(seeds)
            ]
    batched = {name: p for name, p in policies.items() if name not in out}
    if batched:
        n = len(seeds)
        blocks = [slice(j * n, (j + 1) * n) for j in range(len(batched))]
        core = StrutMaintenanceCore(n * len(batched), config)
        rngs = [seeding.np_random(s)[0] for _ in batched for s in seeds]
        obs, _ = core.reset(np.arange(core.n), rngs)
        totals = [_Totals(n, keep_trace) for _ in batched]
        live = np.ones(core.n, dtype=bool)
        memory: list[Any] = [None] * len(batched)
        start = np.ones(n, dtype=bool)
        bar = tqdm(
            total=core.config.horizon_h,
            unit="h",
            desc="episodes",
            disable=None if progress else True,
        )
        while live.any():
            parts = []
            for j, (policy, block) in enumerate(zip(batched.values(), blocks, strict=True)):
                if live[block].any():
                    a, memory[j] = policy.predict(
                        obs[block], state=memory[j], episode_start=start.copy(), deterministic=True
                    )
                    parts.append(np.asarray(a).reshape(n))  # as given: the core checks it
                else:
                    parts.append(np.zeros(n, dtype=np.int64))
            start = np.zeros(n, dtype=bool)
            action = np.where(live, np.concatenate(parts), 0)  # ended trucks idle along
            obs, reward, term, trunc, info = core.step(action)
            for t, block in zip(totals, blocks, strict=True):
                if live[block].any():
                    t.add(
                        live[block],
                        action[block],
                        reward[block],
                        term[block],
                        {k: v[block] for k, v in info.items()},
                    )
            live &= ~(term | trunc)
            if live.any():
                bar.update(int(core.age_h[live].min()) - bar.n)
        bar.close()
        for name, t in zip(batched, totals, strict=True):
            out[name] = t.episodes(core.config.cost_scale)
    return {name: out[name] for name in policies}


def make_env(env_kwargs: dict[str, Any] | None = None, env_id: str = ENV_ID) -> gym.Env:
    """The evaluation environment."""
    return gym.make(env_id, **(env_kwargs or {}))


def evaluate(
    policies: dict[str, MaintenancePolicy],
    episodes: int,
    seed: int,
    env_kwargs: dict[str, Any] | None = None,
    env_id: str = ENV_ID,
    progress: bool = False,
) -> tuple[dict[str, Any], dict[str, Any]]:
    """Every policy on the same ``episodes`` seeds; returns (report, traces of episode 0).

    :param progress: a progress bar over working hours (shown on a terminal only).
    """
    from hislo.envs.ids import framing_of

    if episodes < 2:
        raise ValueError(f"`episodes` must be at least 2 for confidence intervals, got {episodes}")
    seeds = [seed + i for i in range(episodes)]
    metrics = METRICS
    if framing_of(env_id) == "fleet":
        from hislo.agents.fleet_evaluate import FLEET_METRICS, run_fleet_policies

        metrics = FLEET_METRICS
        runs: dict[str, list[Any]] = run_fleet_policies(
            env_kwargs, policies, seeds, keep_trace=True, progress=progress
        )
    else:
        runs = dict(
            run_policies(env_id, env_kwargs, policies, seeds, keep_trace=True, progress=progress)
        )
    report: dict[str, Any] = {
        "schema": SCHEMA,
        "schema_version": SCHEMA_VERSION,
        "env_id": env_id,
        "framing": framing_of(env_id),
        "episodes": episodes,
        "seed": seed,
        "env_kwargs": env_kwargs or {},
        **_env_facts(env_id, env_kwargs),
        "policies": {name: summarise(eps, metrics) for name, eps in runs.items()},
    }
    if REFERENCE in runs:
        report["paired_vs_fixed_sm_40"] = {
            name: paired(eps, runs[REFERENCE], metrics)
            for name, eps in runs.items()
            if name != REFERENCE
        }
    traces = {name: eps[0].trace for name, eps in runs.items()}
    # The first episode's life under each policy (seed ``seed``), for hislo report's timeline.
    report["traces"] = {name: compact(trace) for name, trace in traces.items()}
    report["per_episode"] = {
        name: [{k: v for k, v in asdict(e).items() if k != "trace"} for e in eps]
        for name, eps in runs.items()
    }
    return report, traces


def _env_facts(env_id: str, env_kwargs: dict[str, Any] | None) -> dict[str, Any]:
    """What a report needs to read its episodes: the horizon (h), and a fleet's bays and plan."""
    from hislo.envs.config import EnvConfig, FleetConfig
    from hislo.envs.ids import framing_of

    framing = framing_of(env_id)
    if framing == "fleet":
        from hislo.envs.fleet_core import FleetCore

        fleet = FleetConfig.from_kwargs(env_kwargs, framing, env_id)
        return {
            "horizon_h": fleet.horizon_h,
            "n_trucks": fleet.n_trucks,
            "n_bays": fleet.n_bays,
            "trucks_required": FleetCore(1, fleet).trucks_required,
        }
    return {"horizon_h": EnvConfig.from_kwargs(env_kwargs, framing, env_id).horizon_h}


def markdown_table(report: dict[str, Any]) -> str:
    """The comparison as a markdown table (means with 95 % intervals), after a line naming the
    env it ran (every policy's name says its schedule, e.g. ``tuned-fixed (SM 60 h)``)."""
    env_line = (
        f"{report['episodes']} paired episodes of {report['env_id']} from seed {report['seed']}"
        f", env kwargs {report['env_kwargs'] or 'defaults'}\n\n"
    )
    head = (
        "| policy | total cost $ | vs fixed-sm-40 | mean seat RMS m/s² | mean aw m/s² | "
        "A(8) m/s² | VDV m/s^1.75 | days VDV > EU action | SM | CM | rebuild | downtime h | "
        "failures |"
    )
    lines = [env_line + head, "|" + "---|" * 13]
    paired_vs = report.get("paired_vs_fixed_sm_40", {})
    for name, s in report["policies"].items():

        def cell(m: str, fmt: str = "{:,.0f}", s: dict[str, Any] = s) -> str:
            lo, hi = s[m]["ci95"]
            return f"{fmt.format(s[m]['mean'])} [{fmt.format(lo)}, {fmt.format(hi)}]"

        ratio = paired_vs.get(name, {}).get("total_cost", {}).get("ratio_of_means")
        rel = f"{ratio:.3f}x" if ratio is not None else "1"
        lines.append(
            f"| {name} | {cell('total_cost')} | {rel} | {cell('mean_rms', '{:.3f}')} | "
            f"{cell('mean_aw', '{:.3f}')} | {cell('mean_a8', '{:.3f}')} | "
            f"{cell('mean_vdv', '{:.2f}')} | {cell('days_vdv_above_action')} | "
            f"{s['n_sm']['mean']:.0f} | {s['n_cm']['mean']:.1f} | {s['n_rebuild']['mean']:.2f} "
            f"| {s['downtime_h']['mean']:,.0f} | {s['failed']['mean']:.2f} |"
        )
    return "\n".join(lines) + "\n"


def figures(report: dict[str, Any], traces: dict[str, Any]) -> list[tuple[str, Any]]:
    """(file name, figure): cost and RMS distributions; PI and RMS over one episode."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    names = list(report["policies"])
    per = report["per_episode"]
    fig1, ax = plt.subplots(1, 2, figsize=(11, 4))
    ax[0].boxplot([[e["total_cost"] for e in per[n]] for n in names], tick_labels=names)
    ax[0].set_ylabel("total cost per episode $")
    ax[1].boxplot([[e["mean_rms"] for e in per[n]] for n in names], tick_labels=names)
    ax[1].set_ylabel("mean seat RMS m/s²")
    for a in ax:
        a.tick_params(axis="x", rotation=20, labelsize=7)
        a.grid(alpha=0.3)
    fig1.tight_layout()
    fig2, bx = plt.subplots(2, 1, figsize=(10, 6), sharex=True)
    for n in names:
        t = traces[n]
        bx[0].plot(t["age_h"], t["pi"], lw=0.7, label=n)
        bx[1].plot(t["age_h"], t["rms"], lw=0.7, label=n)
    bx[0].set_ylabel("PI")
    bx[1].set_ylabel("seat RMS m/s²")
    bx[1].set_xlabel("working hours")
    bx[0].legend(fontsize=7)
    fig2.tight_layout()
    return [("distributions.png", fig1), ("episode.png", fig2)]


__all__ = [
    "COST_PARTS",
    "METRICS",
    "REFERENCE",
    "SCHEMA",
    "SCHEMA_VERSION",
    "ci95",
    "compact",
    "evaluate",
    "markdown_table",
    "paired",
    "run_episode",
    "run_episodes",
    "run_policies",
    "summarise",
]
