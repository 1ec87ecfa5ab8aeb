"""``hislo dp`` (also ``hislo optimum``, its earlier name): solve an env's MDP by dynamic
programming on a discretised model and measure the DP policy against fixed-sm-40 on the same
paired episodes. The DP is exact for its model only: its policy is a policy, not a proven
optimum of the env, and its value an estimate, not a bound (``docs/dp-policy.md``)."""

from __future__ import annotations

import argparse
import json
from pathlib import Path
from typing import Any

from hislo.agents.cli.common import (
    add_paired_episode_options,
    checked_env_id,
    print_json,
    refuse_render_mode,
    shown_out,
    write_html_page,
)
from hislo.sims.errors import HisloInputError
from hislo.sims.io import merged_mapping, read_yaml_mapping

DP_POLICY = "dp-policy"
"""The DP policy's name in reports (the registry's name; ``optimal`` is its alias)."""


def policy_maps(solution: Any, ages_h: list[int]) -> list[dict[str, Any]]:
    """The DP policy's action over (PI with no shock pending, the map's x) at a few truck ages,
    as JSON: ``age_h``, ``x`` and ``x_label``, ``pi`` (rows), ``action`` (rows x x: the index
    into ``labels``). ``policy.png`` and ``report.html`` both draw these."""
    import numpy as np

    from hislo.agents.dp import ShiftSolution

    pi = (1.0 - solution.loss_nodes).tolist()
    maps = []
    for age in ages_h:
        if isinstance(solution, ShiftSolution):
            step = min(age // solution.decision_hours, solution.policy.shape[0] - 1)
            table = solution.policy[step, :, :, 0]  # (loss, tau)
            x = (np.arange(table.shape[1]) * solution.decision_hours).tolist()
            x_label, labels = "hours since SM", ["operate", "SM", "CM", "rebuild"]
        else:
            e = min(age // solution.epoch_h, solution.q_values.shape[0] - 1)
            # Hours since SM are 0 at every decision: the axis is the pending shock's age.
            table = np.argmin(solution.q_values[e], axis=0)  # (loss, pending)
            x = (np.arange(table.shape[1]) - 1).tolist()
            x_label = "pending shock age h (-1: none)"
            labels = [f"SM in {i} h" for i in solution.intervals_h]
        maps.append(
            {
                "age_h": int(age),
                "x": x,
                "x_label": x_label,
                "pi": pi,
                "action": np.asarray(table, dtype=np.int64).tolist(),
                "labels": labels,
            }
        )
    return maps


def policy_figure(maps: list[dict[str, Any]]) -> Any:
    """Action over (PI with no shock pending, x) at each map's truck age (:func:`policy_maps`)."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    import numpy as np

    fig, axes = plt.subplots(1, len(maps), figsize=(4 * len(maps), 3.6), squeeze=False)
    for ax, m in zip(axes[0], maps, strict=True):
        table = np.asarray(m["action"], dtype=float)
        im = ax.pcolormesh(
            m["x"],
            m["pi"],
            table,
            vmin=-0.5,
            vmax=len(m["labels"]) - 0.5,
            cmap="viridis",
            shading="nearest",
        )
        ax.set_xlabel(m["x_label"])
        ax.set_title(f"truck age {m['age_h']:,} h")
    axes[0][0].set_ylabel("PI without pending shock")
    cbar = fig.colorbar(im, ax=axes[0].tolist(), ticks=range(len(maps[0]["labels"])))
    cbar.ax.set_yticklabels(maps[0]["labels"])
    return fig


_BULKY = ("per_episode", "per_episode_total_cost", "traces", "policy_maps")
"""Left out of ``--json`` (they are in dp.json)."""


def _env_kwargs(args: argparse.Namespace) -> dict[str, Any]:
    """``--env-config`` with ``--env-kwargs`` on top."""
    env_kwargs: dict[str, Any] = {}
    if args.env_config is not None:
        env_kwargs = read_yaml_mapping(args.env_config, "env config")
    if args.env_kwargs is not None:
        try:
            extra = json.loads(args.env_kwargs)
        except json.JSONDecodeError as e:
            raise HisloInputError(f"--env-kwargs: not JSON: {e}") from e
        if not isinstance(extra, dict):
            raise HisloInputError("--env-kwargs: expected a JSON object of env arguments")
        env_kwargs = merged_mapping(env_kwargs, extra)
    return env_kwargs


def _cmd_dp(args: argparse.Namespace) -> int:
    from hislo.agents.dp import DPGrid, DPPolicy, solve
    from hislo.agents.evaluate import evaluate, make_env
    from hislo.agents.policies import baselines_for

    args.env_id = checked_env_id(args.env_id)
    env_id = f"hislo.envs:{args.env_id}"
    env_kwargs = _env_kwargs(args)
    if args.env_id.endswith("FleetMaintenance-v0"):
        return _cmd_fleet_dp(args, env_kwargs)
    try:
        grid = DPGrid.parse(args.grid or "")
    except (ValueError, TypeError) as e:
        raise HisloInputError(f"--grid: {e}") from e
    refuse_render_mode(env_kwargs, "--env-kwargs / --env-config")
    try:
        env = make_env(env_kwargs, env_id)
    except (ValueError, TypeError) as e:
        raise HisloInputError(f"--env-kwargs: {e}") from e
    env.reset(seed=args.seed)
    try:
        solution = solve(env, grid)
    except ValueError as e:
        raise HisloInputError(f"{args.env_id}: {e}") from e
    policies = {
        DP_POLICY: DPPolicy(solution, env),
        "fixed-sm-40": baselines_for(env_id, env_kwargs)["fixed-sm-40"],
    }
    # The DP policy runs episode by episode on its env (it reads the true state), fixed-sm-40 in
    # the batched core: the same episodes (common random numbers).
    evaluation, _ = evaluate(policies, args.episodes, args.seed, env_kwargs, env_id)
    horizon = int(env.unwrapped.config.horizon_h)
    maps = policy_maps(solution, sorted({0, horizon // 3, (2 * horizon) // 3}))
    report = _report(args, grid, solution, evaluation, maps)
    markdown = _markdown(args, grid, solution, report["policies"], report)
    return _write_outputs(args, report, markdown, policy_figure(maps))


def _report(
    args: argparse.Namespace,
    grid: Any,
    solution: Any,
    evaluation: dict[str, Any],
    maps: list[dict[str, Any]],
) -> dict[str, Any]:
    """``dp.json``: the paired evaluation of the DP policy and fixed-sm-40
    (:func:`~hislo.agents.evaluate.evaluate`'s report) with the solve and the policy maps."""
    import numpy as np

    per = evaluation["per_episode"]
    costs = {name: [e["total_cost"] for e in eps] for name, eps in per.items()}
    return {
        **evaluation,
        "env_id": args.env_id,
        "grid": grid.__dict__,
        "solve": {
            "wall_s": solution.wall_s,
            "memory_mb": solution.memory_mb,
            "n_states_per_epoch": solution.n_states,
            "n_loss": len(solution.loss_nodes),
        },
        "dp_value_estimate": solution.value_start,
        "paired_dp_policy_vs_fixed_sm_40": evaluation["paired_vs_fixed_sm_40"][DP_POLICY],
        "per_episode_total_cost": costs,
        "dp_policy_not_worse_rate": float(
            np.mean(np.array(costs[DP_POLICY]) <= np.array(costs["fixed-sm-40"]))
        ),
        "policy_maps": maps,
    }


def _markdown(
    args: argparse.Namespace,
    grid: Any,
    solution: Any,
    summary: dict[str, Any],
    report: dict[str, Any],
) -> str:
    """``dp.md``: the table and the paired difference, in words."""
    opt_mean = summary[DP_POLICY]["total_cost"]["mean"]
    ref_mean = summary["fixed-sm-40"]["total_cost"]["mean"]
    d = report["paired_dp_policy_vs_fixed_sm_40"]["total_cost"]
    lo, hi = d["ci95"]
    better = report["dp_policy_not_worse_rate"]
    rel = opt_mean / ref_mean - 1.0
    lines = [
        f"# DP policy of {args.env_id} (a DP on its discretised model)",
        "",
        f"{args.episodes} paired episodes from seed {args.seed}; grid {grid.__dict__}.",
        "",
        "| | total cost $ (mean [95 % CI]) | SM | CM | rebuild | failures |",
        "|---|---|---|---|---|---|",
    ]
    for name, s in summary.items():
        c = s["total_cost"]
        lines.append(
            f"| {name} | {c['mean']:,.0f} [{c['ci95'][0]:,.0f}, {c['ci95'][1]:,.0f}] | "
            f"{s['n_sm']['mean']:.0f} | {s['n_cm']['mean']:.1f} | {s['n_rebuild']['mean']:.2f} | "
            f"{s['failed']['mean']:.2f} |"
        )
    lines += [
        "",
        f"- paired difference DP policy - fixed-sm-40: {d['mean_difference']:,.0f} $ "
        f"[{lo:,.0f}, {hi:,.0f}] ({rel:+.2%}); the DP policy not worse in {better:.0%} of "
        "episodes",
        f"- DP value estimate from the start state: {solution.value_start:,.0f} $ "
        f"(simulated mean {opt_mean:,.0f} $)",
        f"- solve: {solution.wall_s:.1f} s, {solution.memory_mb:,.0f} MB",
        "",
        "The DP policy reads the env's TRUE state (not the observation). It is exact for the "
        "DP's discretised model only: neither its cost nor its DP value bounds the env's best.",
    ]
    if abs(rel) < 0.01:
        lines.append("The DP policy is within 1 % of fixed-sm-40.")
    return "\n".join(lines) + "\n"


def _cmd_fleet_dp(args: argparse.Namespace, env_kwargs: dict[str, Any]) -> int:
    """The fleet: the relaxation estimate on the paired episodes, and the index policy and
    fixed-sm-40 on them, each policy's gap to the estimate."""
    import numpy as np

    from hislo.agents.dp.fleet_relaxation import gaps_to_estimate, relaxation_on
    from hislo.agents.evaluate import evaluate
    from hislo.agents.fleet_evaluate import fleet_markdown_table
    from hislo.agents.policies import load_policy

    refuse_render_mode(env_kwargs, "--env-kwargs / --env-config")
    seeds = [args.seed + i for i in range(args.episodes)]
    try:
        rel = relaxation_on(env_kwargs, seeds)
        names = ("fixed-sm-40", "lagrangian-index", "lagrangian-index-true-state")
        policies = dict(load_policy(n, env_kwargs, args.env_id) for n in names)
    except ValueError as e:
        raise HisloInputError(f"{args.env_id}: {e}") from e
    report, _ = evaluate(
        policies, args.episodes, args.seed, env_kwargs, f"hislo.envs:{args.env_id}"
    )
    estimate = np.array(rel.per_episode)
    gaps = gaps_to_estimate(report["per_episode"], rel.per_episode)
    report |= {
        "relaxation_estimate": {
            "what": "the weakly coupled relaxation of the workshop and the plan, each truck's "
            "priced DP value on the discretised model: an estimate, not a bound",
            "per_episode": rel.per_episode,
            "mean": float(estimate.mean()),
            "prices": {"bay_per_h": rel.prices.bay_per_h, "lost_per_h": rel.prices.lost_per_h},
            "iterates": rel.iterates,
            "n_classes": rel.n_classes,
            "seconds": rel.seconds,
        },
        "gap_to_relaxation_estimate": gaps,
    }
    table = fleet_markdown_table(report)
    lines = [
        f"# The fleet's relaxation estimate: {args.env_id}",
        "",
        table,
        f"Relaxation estimate (a DP on the discretised model, not a bound): "
        f"{estimate.mean():,.0f} $ per fleet episode at {rel.prices.bay_per_h:g} $ per "
        f"bay-hour ({len(rel.iterates)} price iterates, {rel.n_classes} age classes).",
        "",
        *(
            f"- {name}: {g['mean_gap']:,.0f} $ above it [{g['ci95'][0]:,.0f}, "
            f"{g['ci95'][1]:,.0f}] ({g['relative']:+.1%})"
            for name, g in gaps.items()
        ),
    ]
    markdown = "\n".join(lines) + "\n"
    return _write_outputs(args, report, markdown)


def add_dp(sub: argparse._SubParsersAction) -> None:
    p = sub.add_parser(
        "dp",
        aliases=["optimum"],  # its earlier name: old commands still run
        help="the DP policy: dynamic programming on a discretised model; against fixed-sm-40",
        description="Backward induction over a discretised full-information state of "
        "hislo/StrutMaintenance-v0 or -Interval-v0 (docs/dp-policy.md states the "
        "approximations), then the DP policy, reading the true state, against fixed-sm-40 on "
        "the same paired episodes (seeds from --seed). For hislo/FleetMaintenance-v0: the "
        "relaxation estimate and the index policies. Exact for the discretised model only: "
        "the DP's value is an estimate, not a bound on the env's cost.",
    )
    p.add_argument(  # checked when the command runs (checked_env_id)
        "--env-id",
        default="hislo/StrutMaintenance-v0",
        metavar="ID",
        help="environment: hislo/StrutMaintenance-v0 or hislo/StrutMaintenanceInterval-v0",
    )
    add_paired_episode_options(p)
    p.add_argument(
        "--grid",
        default=None,
        metavar="NAME=INT,...",
        help="DP resolution, e.g. n_loss=81,max_pending_shifts=10,n_ccm_nodes=5,"
        "max_hours_since_sm_h=200,block_h=400",
    )
    p.add_argument(
        "--env-config",
        type=Path,
        metavar="YAML",
        help="env kwargs YAML, e.g. a cost scenario in configs/scenarios/ (default: env defaults)",
    )
    p.add_argument(
        "--env-kwargs",
        default=None,
        metavar="JSON",
        help='env arguments on top of --env-config, e.g. {"horizon_h": 2000}',
    )
    p.add_argument("--out", type=Path, required=True, metavar="DIR")
    p.add_argument("--json", action="store_true", help="print the report as one JSON object")
    p.set_defaults(handler=_cmd_dp)


def _write_outputs(
    args: argparse.Namespace, report: dict[str, Any], markdown: str, policy: Any = None
) -> int:
    """Write ``dp.json``, ``dp.md``, the policy figure (when there is one) and the page, then
    print the JSON (``--json``) or the markdown and what was written.

    :return: the exit status, 0.
    """
    from hislo.sims.io import save_figure, write_json, write_text

    out = Path(args.out)
    write_json(out / "dp.json", report)
    write_text(out / "dp.md", markdown)
    if policy is not None:
        save_figure(out / "policy.png", policy)
    write_html_page(args, "dp", report)
    if args.json:
        print_json({k: v for k, v in report.items() if k not in _BULKY})
        return 0
    print(markdown)
    written = "dp.md, report.html" + (", policy.png" if policy is not None else "")
    print(f"wrote {shown_out(args) / 'dp.json'}, {written}")
    return 0
