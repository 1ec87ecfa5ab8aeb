"""Ageing subcommands: ``hislo fit-ageing`` (fit the process to a strut log) and ``hislo fleet``."""

from __future__ import annotations

import argparse
from pathlib import Path

import numpy as np

from hislo.agents.cli.common import (
    ENV_CONFIG_FILE,
    checked_env_yaml,
    nonneg_int,
    positive_float,
    positive_int,
    print_json,
    seed_arg,
    shown_out,
)
from hislo.sims.errors import HisloInputError


# -- fit-ageing ---------------------------------------------------------------------------------
def _cmd_fit_ageing(args: argparse.Namespace) -> int:
    from hislo.sims.ageing.fit import fit_ageing
    from hislo.sims.ageing.strut_log import read_strut_log

    log = read_strut_log(args.log)
    fit = fit_ageing(
        log,
        method=args.method,
        holdout_last=args.holdout_last,
        seed=args.seed,
        repeats=args.repeats,
        progress=not args.json,
    )
    report = fit.to_json(log)
    report["log"] = str(args.log)
    if args.out is not None:
        from hislo.sims.ageing.config import FittedFrom
        from hislo.sims.ageing.fitted import fitted_config, log_shock_rate_per_h
        from hislo.sims.io import save_figure, write_json, write_text
        from hislo.sims.plots import fit_ageing_figure

        fig = fit_ageing_figure(fit, log)
        config = fitted_config(
            fit.params,
            log_shock_rate_per_h(log),
            FittedFrom(
                log=str(args.log), by=f"hislo fit-ageing --method {fit.method}", ci95=fit.ci95
            ),
        )
        env_yaml = checked_env_yaml(
            config,
            f"The ageing model hislo fit-ageing fitted to {args.log} (shock rate: its CMs "
            "over its hours).",
        )
        write_json(Path(args.out) / "fit.json", report)
        save_figure(Path(args.out) / "fit.png", fig)
        write_text(Path(args.out) / ENV_CONFIG_FILE, env_yaml)
    if args.json:
        print_json(report)
        return 0
    print(
        f"fit-ageing: {args.log}  method={fit.method}  fit points={report['n_fit']}  "
        f"held out={report['n_holdout']}"
    )
    print(f"{'t_h':>9} {'event':<8} {'measured':>10} {'model':>10} {'error':>11}  use")
    for p in report["points"]:
        use = "held out" if p["held_out"] else "fit"
        print(
            f"{p['t_h']:9.1f} {p['event']:<8} {p['pi']:10.6f} {p['model']:10.6f} "
            f"{p['error']:+11.2e}  {use}"
        )
    print("parameters:")
    for name, value in fit.params.items():
        ci = fit.ci95.get(name)
        ci_text = f"   95 % [{ci[0]:.6g}, {ci[1]:.6g}]" if ci else ""
        print(f"  {name:<4} = {value:.6g}{ci_text}")
    print(f"rmse fit = {fit.rmse_fit:.3e}", end="")
    print(f", rmse held out = {fit.rmse_holdout:.3e}" if fit.rmse_holdout is not None else "")
    for note in fit.notes:
        print(f"note: {note}")
    if args.out is not None:
        print(
            f"wrote {shown_out(args) / 'fit.json'}, fit.png and {ENV_CONFIG_FILE} (the fit as "
            "an env config)"
        )
    return 0


def add_fit_ageing(sub: argparse._SubParsersAction) -> None:
    p = sub.add_parser(
        "fit-ageing",
        help="fit the ageing model (a, b, c, d, CSM, CCM) to a strut log",
        description=(
            "Fit the deterministic ageing model to the measured PI points of a strut log. "
            "LOG.csv columns: t_h (working hours, sorted), event (inspect|sm|cm|rebuild), pi "
            "(PI just before the event's action, in (0, 1.5], blank if not measured), then any "
            "numeric covariates. Example: hislo fit-ageing data/source/table-5-1.csv "
            "--holdout-last 1"
        ),
    )
    p.add_argument("log", type=Path, metavar="LOG.csv", help="the strut log")
    p.add_argument(
        "--method",
        choices=("nsga2", "least-squares"),
        default="nsga2",
        help="NSGA-II (pymoo, one objective per point) or scipy least squares "
        "(default: %(default)s)",
    )
    p.add_argument(
        "--holdout-last",
        type=nonneg_int,
        default=0,
        metavar="N",
        help="keep the last N measured points out of the fit (default: 0)",
    )
    p.add_argument("--seed", type=seed_arg, default=0, help="seed of the first NSGA-II run")
    p.add_argument(
        "--repeats",
        type=positive_int,
        default=10,
        help="NSGA-II runs with successive seeds for the 95 %% intervals (default: %(default)s)",
    )
    p.add_argument(
        "--out",
        type=Path,
        metavar="DIR",
        help="write fit.json, fit.png and env.yaml (the fit as an env config) here",
    )
    p.add_argument("--json", action="store_true", help="print the result as one JSON object")
    p.set_defaults(handler=_cmd_fit_ageing)


# -- fleet -------------------------------------------------------------------------------------
def _cmd_fleet(args: argparse.Namespace) -> int:
    from hislo.sims.ageing.config import AgeingConfig, load_ageing_config
    from hislo.sims.ageing.process import (
        BASELINE_POLICY,
        HOURS_PER_YEAR,
        STRUT_LIFE_H,
        simulate_fleet,
    )
    from hislo.sims.struts.linear import one_to_one

    if args.years > STRUT_LIFE_H / HOURS_PER_YEAR:
        raise HisloInputError(
            f"--years {args.years:g}: give at most 7, the struts' life (no rebuild is simulated)"
        )
    config = load_ageing_config(args.config) if args.config is not None else AgeingConfig()
    hours = round(args.years * HOURS_PER_YEAR)
    history = simulate_fleet(
        args.trucks,
        hours,
        BASELINE_POLICY,
        rng=args.seed,
        config=config,
        record_every_h=HOURS_PER_YEAR,
        progress=not args.json,
    )
    table_6_4 = {3: 17_794_303 / 19_270_000, 5: 15_751_876 / 19_270_000, 7: 13_140_924 / 19_270_000}
    rows = []
    for r, t in enumerate(history.t_h):
        per_truck = history.pi[r].mean(axis=1, dtype=np.float64)
        year = int(t // HOURS_PER_YEAR)
        # The one-to-one struts exist for PI in (0, 1.5]; a config that ages the fleet to 0
        # (struts far beyond failure) has none to report.
        struts = one_to_one(per_truck.mean()) if 0 < per_truck.mean() <= 1.5 else None
        rows.append(
            {
                "year": year,
                "t_h": int(t),
                "pi_mean": float(per_truck.mean()),
                "pi_p05": float(np.percentile(per_truck, 5)),
                "pi_p95": float(np.percentile(per_truck, 95)),
                "k_rear_n_per_m": None
                if struts is None
                else float(struts.k_n_per_m[..., 2].item()),
                "c_rear_n_s_per_m": (
                    None if struts is None else float(struts.c_n_s_per_m[..., 2].item())
                ),
                "table_6_4_pi": table_6_4.get(year),
            }
        )
    f = history.final
    report = {
        "trucks": args.trucks,
        "hours": hours,
        "seed": args.seed,
        "policy": "fixed-sm-40 (SM every 40 h, CM 12 h after each shock, no rebuild)",
        "years": rows,
        "mean_counts": {
            "sm": float(f.n_sm.mean()),
            "cm": float(f.n_cm.mean()),
            "shocks": float(f.n_shocks.mean()),
        },
    }
    if args.out is not None:
        from hislo.sims.io import write_json

        write_json(Path(args.out) / "fleet.json", report)
    if args.json:
        print_json(report)
        return 0
    print(f"fleet: {args.trucks} trucks x {hours} h under fixed-sm-40, seed {args.seed}")
    print(
        f"{'year':>4} {'t_h':>7} {'PI mean':>8} {'5 %':>7} {'95 %':>7} {'Table 6.4':>9} "
        f"{'k rear N/m':>12} {'c rear Ns/m':>12}"
    )

    def cell(x: float | None) -> str:
        return f"{'-':>12}" if x is None else f"{x:12.4g}"

    for row in rows:
        ref = f"{row['table_6_4_pi']:.4f}" if row["table_6_4_pi"] else ""
        print(
            f"{row['year']:>4} {row['t_h']:>7} {row['pi_mean']:8.4f} {row['pi_p05']:7.4f} "
            f"{row['pi_p95']:7.4f} {ref:>9} {cell(row['k_rear_n_per_m'])} "
            f"{cell(row['c_rear_n_s_per_m'])}"
        )
    counts = report["mean_counts"]
    print(f"per truck: {counts['sm']:.0f} SM, {counts['cm']:.1f} CM, {counts['shocks']:.1f} shocks")
    return 0


def add_fleet(sub: argparse._SubParsersAction) -> None:
    p = sub.add_parser(
        "fleet",
        help="simulate strut ageing of a fleet under the fixed 40-hour schedule",
        description="Simulate the stochastic ageing process for many trucks under the source's "
        "regime (SM every 40 h, CM 12 h after each shock, no rebuild) and print the "
        "PI per truck year against the source's Table 6.4.",
    )
    p.add_argument(
        "--config",
        type=Path,
        default=None,
        help="ageing config YAML (default: the built-in calibration, the same as "
        "configs/ageing.yaml)",
    )
    p.add_argument("--trucks", type=positive_int, default=1000, help="number of trucks")
    p.add_argument(
        "--years",
        type=positive_float,
        default=7.0,
        help="truck years of 4,950 working hours (default: 7)",
    )
    p.add_argument("--seed", type=seed_arg, default=0, help="random seed")
    p.add_argument("--out", type=Path, metavar="DIR", help="write fleet.json here")
    p.add_argument("--json", action="store_true", help="print the result as one JSON object")
    p.set_defaults(handler=_cmd_fleet)
