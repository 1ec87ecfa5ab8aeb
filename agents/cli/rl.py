"""Reinforcement-learning subcommands: ``hislo evaluate``."""

from __future__ import annotations

import argparse
from pathlib import Path
from typing import Any

from hislo.agents.cli.common import (
    add_engine_options,
    add_paired_episode_options,
    checked_env_id,
    engine_from_args,
    print_json,
    refuse_render_mode,
    shown_out,
    write_html_page,
)
from hislo.agents.policies import ALIASES, POLICIES
from hislo.sims.errors import HisloInputError


# -- evaluate ------------------------------------------------------------------------------------
def _cmd_evaluate(args: argparse.Namespace) -> int:
    from hislo.sims.io import read_yaml_mapping

    env_kwargs: dict[str, Any] = {}
    if args.env_config is not None:
        env_kwargs = read_yaml_mapping(args.env_config, "env config")
    specs = list(args.baseline or []) + list(args.policy or [])
    if not specs:
        specs = ["fixed-sm-40", "tuned-fixed"]
    if "fixed-sm-40" not in specs:
        specs.insert(0, "fixed-sm-40")  # the reference of the paired differences
    env_id, env_kwargs = _env_of_runs(
        specs, _full_env_id(args.env_id) if args.env_id else None, env_kwargs, args.env_config
    )
    refuse_render_mode(
        env_kwargs, f"--env-config {args.env_config}" if args.env_config else "the run's env"
    )
    if args.physics is not None:
        env_kwargs = {**env_kwargs, "physics": args.physics}
    if args.engine != "serial" and env_kwargs.get("physics", "surrogate") != "exact":
        raise HisloInputError(
            f"--engine {args.engine} runs exact physics: add --physics exact (or physics: "
            "exact in --env-config)"
        )
    from hislo.sims.truck.engine import use_engine

    if args.episode_set == "test":  # the untouched episodes: their seeds and count are fixed
        from hislo.agents.paired import TEST_EPISODES, TEST_SEED

        args.seed, args.episodes = TEST_SEED, TEST_EPISODES
    with use_engine(engine_from_args(args)):
        return _evaluate_policies(args, specs, env_id, env_kwargs)


def _evaluate_policies(
    args: argparse.Namespace, specs: list[str], env_id: str, env_kwargs: dict[str, Any]
) -> int:
    from hislo.agents.evaluate import evaluate, figures, make_env, markdown_table
    from hislo.agents.policies import load_policy
    from hislo.sims.io import save_figure, write_json, write_text

    try:  # the env's own checks first, each naming its argument (a baseline reads some too)
        make_env(env_kwargs, env_id).close()
    except ValueError as e:
        where = f"--env-config {args.env_config}" if args.env_config else env_id
        raise HisloInputError(f"{where}: {e}") from e
    policies = {}
    for spec in specs:
        try:
            name, policy = load_policy(spec, env_kwargs, env_id)
        except ValueError as e:
            raise HisloInputError(f"--policy {spec}: {e}") from e
        policies[name] = policy
    try:
        report, traces = evaluate(
            policies, args.episodes, args.seed, env_kwargs, env_id, progress=not args.json
        )
    except ValueError as e:
        raise HisloInputError(str(e)) from e
    report["episode_set"] = args.episode_set
    out = Path(args.out)
    if env_id.endswith("FleetMaintenance-v0"):
        from hislo.agents.fleet_evaluate import fleet_figures, fleet_markdown_table

        table, figs = fleet_markdown_table(report), fleet_figures(report, traces)
    else:
        table, figs = markdown_table(report), figures(report, traces)
    write_json(out / "report.json", report)
    write_text(out / "report.md", table)
    for name, fig in figs:
        save_figure(out / name, fig)
    write_html_page(args, "evaluation", report)
    if args.json:
        print_json({k: v for k, v in report.items() if k not in ("per_episode", "traces")})
        return 0
    print(f"evaluate: {args.episodes} paired {args.episode_set} episodes from seed {args.seed}\n")
    print(table)
    print(
        f"wrote {shown_out(args) / 'report.json'}, report.md, report.html, distributions.png, "
        "episode.png"
    )
    return 0


def _full_env_id(env_id: str) -> str:
    """``hislo.envs:hislo/...`` from a short or full id; an unknown id is an input error."""
    return f"hislo.envs:{checked_env_id(env_id)}"


def _env_of_runs(
    specs: list[str],
    env_id: str | None,
    env_kwargs: dict[str, Any],
    env_config: Path | None,
) -> tuple[str, dict[str, Any]]:
    """The env id and kwargs: those a trained run was trained on (its ``config.yaml``) unless
    given, and a mismatch between a run and what was given is refused, naming both."""
    import yaml

    for spec in specs:
        path = Path(spec)
        run_dir = path if path.is_dir() else path.parent if path.suffix == ".zip" else None
        config = run_dir / "config.yaml" if run_dir is not None else None
        if config is None or not config.is_file():
            continue
        try:
            run = yaml.safe_load(config.read_text(encoding="utf-8")) or {}
            run_id = _full_env_id(str(run["env_id"]))
        except (OSError, yaml.YAMLError, KeyError, TypeError) as e:
            raise HisloInputError(f"{config}: cannot read the run's env_id: {e}") from e
        run_kwargs = run.get("env_kwargs") or {}
        if env_id is not None and env_id != run_id:
            raise HisloInputError(
                f"--policy {spec} was trained on {run_id}, but --env-id says {env_id}; "
                "leave --env-id out to use the run's"
            )
        if env_config is not None and env_kwargs != run_kwargs:
            raise HisloInputError(
                f"--policy {spec} was trained with env_kwargs {run_kwargs}, but "
                f"--env-config {env_config} gives {env_kwargs}; leave --env-config out"
            )
        env_id, env_kwargs = run_id, run_kwargs
    return env_id or "hislo.envs:hislo/StrutMaintenance-v0", env_kwargs


def add_evaluate(sub: argparse._SubParsersAction) -> None:
    p = sub.add_parser(
        "evaluate",
        help="compare maintenance policies on the same shock sequences",
        description="Run every policy on the same episodes (common random numbers, paired by "
        "episode) of hislo/StrutMaintenance-v0 and report total cost, seat RMS and "
        "aw, the operators' daily A(8) and VDV (ISO 2631-1) and the days above the EU VDV "
        "action value, maintenance counts and downtime with "
        "95 % intervals, and paired differences to fixed-sm-40. Policies: "
        f"{', '.join(POLICIES)}, or a trained model (.zip or a train.py run directory).",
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
        choices=(*POLICIES, *ALIASES),
        help="a registered policy (repeatable): "
        + "; ".join(f"{name}: {entry.about}" for name, entry in POLICIES.items()),
    )
    add_paired_episode_options(p)
    p.add_argument(
        "--episode-set",
        choices=("development", "test"),
        default="development",
        help="development: the --episodes from --seed; test: the untouched test episodes, "
        "seeds 900000-900099 (100 episodes, --seed and --episodes ignored), on which no choice "
        "is made",
    )
    p.add_argument("--env-config", type=Path, help="env kwargs YAML (default: env defaults)")
    p.add_argument(
        "--env-id",
        default=None,
        metavar="ID",
        help="environment, hislo/StrutMaintenance-v0, hislo/StrutMaintenanceInterval-v0 or "
        "hislo/FleetMaintenance-v0 (the hislo.envs: prefix is optional); default: a trained "
        "run's own, else hislo/StrutMaintenance-v0",
    )
    p.add_argument(
        "--physics",
        choices=("surrogate", "exact"),
        help="seat metrics from the response table or MuJoCo every working hour (overrides "
        "the env kwargs' physics; default: theirs, surrogate); tuned-fixed's search then runs "
        "exact too",
    )
    add_engine_options(p)
    p.add_argument(
        "--out", type=Path, required=True, metavar="DIR", help="report folder (written whole)"
    )
    p.add_argument("--json", action="store_true", help="print the report as one JSON object")
    p.set_defaults(handler=_cmd_evaluate)
