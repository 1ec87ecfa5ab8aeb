"""Reinforcement-learning subcommands: ``hislo evaluate``."""

from __future__ import annotations

import argparse
from pathlib import Path
from typing import Any

from hislo.agents.cli.common import positive_int, print_json
from hislo.sims.errors import HisloInputError


# -- evaluate ------------------------------------------------------------------------------------
def _cmd_evaluate(args: argparse.Namespace) -> int:
    import yaml

    from hislo.agents.evaluate import evaluate, figures, load_policy, markdown_table
    from hislo.sims.io import save_figure, write_json, write_text

    env_kwargs: dict[str, Any] = {}
    if args.env_config is not None:
        try:
            env_kwargs = yaml.safe_load(Path(args.env_config).read_text(encoding="utf-8")) or {}
        except (OSError, yaml.YAMLError) as e:
            raise HisloInputError(f"{args.env_config}: cannot read env kwargs: {e}") from e
        if not isinstance(env_kwargs, dict):
            raise HisloInputError(f"{args.env_config}: expected a mapping of env kwargs")
    specs = list(args.baseline or []) + list(args.policy or [])
    if not specs:
        specs = ["fixed-sm-40", "tuned-fixed"]
    if "fixed-sm-40" not in specs:
        specs.insert(0, "fixed-sm-40")  # the reference of the paired differences
    policies = {}
    for spec in specs:
        try:
            name, policy = load_policy(spec, env_kwargs, args.env_id)
        except ValueError as e:
            raise HisloInputError(f"--policy {spec}: {e}") from e
        policies[name] = policy
    try:
        report, traces = evaluate(policies, args.episodes, args.seed, env_kwargs, args.env_id)
    except ValueError as e:
        raise HisloInputError(str(e)) from e
    out = Path(args.out)
    table = markdown_table(report)
    figs = figures(report, traces)
    write_json(out / "report.json", report)
    write_text(out / "report.md", table)
    for name, fig in figs:
        save_figure(out / name, fig)
    if args.json:
        print_json({k: v for k, v in report.items() if k != "per_episode"})
        return 0
    print(f"evaluate: {args.episodes} paired episodes from seed {args.seed}\n")
    print(table)
    print(f"wrote {out / 'report.json'}, report.md, distributions.png, episode.png")
    return 0


def add_evaluate(sub: argparse._SubParsersAction) -> None:
    p = sub.add_parser(
        "evaluate",
        help="compare maintenance policies on the same shock sequences",
        description="Run every policy on the same episodes (common random numbers, paired by "
        "episode) of hislo/StrutMaintenance-v0 and report total cost, seat RMS and "
        "aw, hours above the EU action value, maintenance counts and downtime with "
        "95 %% intervals, and paired differences to fixed-sm-40. Policies: "
        "fixed-sm-40, tuned-fixed, do-nothing, condition-based, or a trained model "
        "(.zip or a train.py run directory).",
    )
    p.add_argument(
        "--policy",
        action="extend",
        nargs="+",
        metavar="PATH_OR_NAME",
        help="policies: names or trained models (repeatable)",
    )
    p.add_argument(
        "--baseline",
        action="extend",
        nargs="+",
        metavar="NAME",
        choices=("fixed-sm-40", "tuned-fixed", "do-nothing", "condition-based", "longest-interval"),
        help="a baseline (repeatable)",
    )
    p.add_argument("--episodes", type=positive_int, default=30, help="paired episodes")
    p.add_argument("--seed", type=int, default=1000, help="seed of the first episode")
    p.add_argument("--env-config", type=Path, help="env kwargs YAML (default: env defaults)")
    p.add_argument(
        "--env-id",
        default="hislo.envs:hislo/StrutMaintenance-v0",
        choices=(
            "hislo.envs:hislo/StrutMaintenance-v0",
            "hislo.envs:hislo/StrutMaintenanceInterval-v0",
        ),
        help="environment (a trained model must match the one it was trained on)",
    )
    p.add_argument("--out", type=Path, required=True, metavar="DIR")
    p.add_argument("--json", action="store_true", help="print the report as one JSON object")
    p.set_defaults(handler=_cmd_evaluate)
