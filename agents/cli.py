"""The ``hislo`` command: one subcommand per job, each with its own ``--help``.

Subcommands import what they need when they run, so ``hislo wbv`` or ``hislo fit-ageing`` work
without torch, gymnasium or MuJoCo installed. Bad input (a file, a value, an argument) ends with
a message on stderr naming it and exit code 2; nothing half-written is left behind.
"""

from __future__ import annotations

import argparse
import json
import sys
from collections.abc import Callable, Sequence
from pathlib import Path
from typing import Any

import numpy as np

from hislo.sims.errors import HisloInputError

Handler = Callable[[argparse.Namespace], int]


def _positive_int(text: str) -> int:
    try:
        value = int(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"expected a whole number, got {text!r}") from None
    if value < 1:
        raise argparse.ArgumentTypeError(f"expected a whole number >= 1, got {value}")
    return value


def _nonneg_int(text: str) -> int:
    try:
        value = int(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"expected a whole number, got {text!r}") from None
    if value < 0:
        raise argparse.ArgumentTypeError(f"expected a whole number >= 0, got {value}")
    return value


def _positive_float(text: str) -> float:
    try:
        value = float(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"expected a number, got {text!r}") from None
    if not value > 0 or value == float("inf"):
        raise argparse.ArgumentTypeError(f"expected a finite number > 0, got {text}")
    return value


def _print_json(obj: Any) -> None:
    json.dump(obj, sys.stdout, indent=2, allow_nan=False)
    sys.stdout.write("\n")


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
    )
    report = fit.to_json(log)
    report["log"] = str(args.log)
    if args.out is not None:
        from hislo.sims.io import save_figure, write_json
        from hislo.sims.plots import fit_ageing_figure

        fig = fit_ageing_figure(fit, log)
        write_json(Path(args.out) / "fit.json", report)
        save_figure(Path(args.out) / "fit.png", fig)
    if args.json:
        _print_json(report)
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
        print(f"wrote {Path(args.out) / 'fit.json'} and {Path(args.out) / 'fit.png'}")
    return 0


def _add_fit_ageing(sub: argparse._SubParsersAction) -> None:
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
        type=_nonneg_int,
        default=0,
        metavar="N",
        help="keep the last N measured points out of the fit (default: 0)",
    )
    p.add_argument("--seed", type=int, default=0, help="seed of the first NSGA-II run")
    p.add_argument(
        "--repeats",
        type=_positive_int,
        default=10,
        help="NSGA-II runs with successive seeds for the 95 %% intervals (default: %(default)s)",
    )
    p.add_argument("--out", type=Path, metavar="DIR", help="write fit.json and fit.png here")
    p.add_argument("--json", action="store_true", help="print the result as one JSON object")
    p.set_defaults(handler=_cmd_fit_ageing)


# -- fleet -------------------------------------------------------------------------------------
def _cmd_fleet(args: argparse.Namespace) -> int:
    import numpy as np

    from hislo.sims.ageing.config import AgeingConfig, load_ageing_config
    from hislo.sims.ageing.process import BASELINE_POLICY, HOURS_PER_YEAR, simulate_fleet
    from hislo.sims.struts.linear import one_to_one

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
        struts = one_to_one(per_truck.mean())
        rows.append(
            {
                "year": year,
                "t_h": int(t),
                "pi_mean": float(per_truck.mean()),
                "pi_p05": float(np.percentile(per_truck, 5)),
                "pi_p95": float(np.percentile(per_truck, 95)),
                "k_rear_n_per_m": float(struts.k_n_per_m[..., 2].item()),
                "c_rear_n_s_per_m": float(struts.c_n_s_per_m[..., 2].item()),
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
        _print_json(report)
        return 0
    print(f"fleet: {args.trucks} trucks x {hours} h under fixed-sm-40, seed {args.seed}")
    print(
        f"{'year':>4} {'t_h':>7} {'PI mean':>8} {'5 %':>7} {'95 %':>7} {'Table 6.4':>9} "
        f"{'k rear N/m':>12} {'c rear Ns/m':>12}"
    )
    for row in rows:
        ref = f"{row['table_6_4_pi']:.4f}" if row["table_6_4_pi"] else ""
        print(
            f"{row['year']:>4} {row['t_h']:>7} {row['pi_mean']:8.4f} {row['pi_p05']:7.4f} "
            f"{row['pi_p95']:7.4f} {ref:>9} {row['k_rear_n_per_m']:12.4g} "
            f"{row['c_rear_n_s_per_m']:12.4g}"
        )
    counts = report["mean_counts"]
    print(f"per truck: {counts['sm']:.0f} SM, {counts['cm']:.1f} CM, {counts['shocks']:.1f} shocks")
    return 0


def _add_fleet(sub: argparse._SubParsersAction) -> None:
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
    p.add_argument("--trucks", type=_positive_int, default=1000, help="number of trucks")
    p.add_argument(
        "--years",
        type=_positive_float,
        default=7.0,
        help="truck years of 4,950 working hours (default: 7)",
    )
    p.add_argument("--seed", type=int, default=0, help="random seed")
    p.add_argument("--out", type=Path, metavar="DIR", help="write fleet.json here")
    p.add_argument("--json", action="store_true", help="print the result as one JSON object")
    p.set_defaults(handler=_cmd_fleet)


# -- wbv ---------------------------------------------------------------------------------------
def _parse_window(text: str) -> tuple[float, float]:
    try:
        a, b = (float(v) for v in text.split(":"))
    except ValueError:
        raise argparse.ArgumentTypeError(
            f"expected START:END in seconds, e.g. 0:10, got {text!r}"
        ) from None
    if not (a >= 0 and b > a):
        raise argparse.ArgumentTypeError(f"expected 0 <= START < END, got {text!r}")
    return a, b


def _exposure_summary(
    metrics: dict[str, Any], hours: float
) -> tuple[dict[str, Any], dict[str, Any]]:
    from hislo.sims.wbv import iso2631 as wbv

    a8_axis = {
        axis: wbv.SEAT_HEALTH_FACTORS[axis] * m.aw * (hours / 8.0) ** 0.5
        for axis, m in metrics.items()
    }
    vdv_axis = {
        axis: wbv.SEAT_HEALTH_FACTORS[axis]
        * wbv.vdv_for_exposure(m.vdv, m.duration_s, hours * 3600.0)
        for axis, m in metrics.items()
    }
    a8_top = max(a8_axis, key=a8_axis.__getitem__)
    vdv_top = max(vdv_axis, key=vdv_axis.__getitem__)
    k_aw = wbv.SEAT_HEALTH_FACTORS[a8_top] * metrics[a8_top].aw
    lo, hi = wbv.CAUTION_ZONE_VDV_M_S175
    vdv_value = vdv_axis[vdv_top]
    a8 = {
        "value": a8_axis[a8_top],
        "axis": a8_top,
        "by_axis": a8_axis,
        "exposure_hours": hours,
        "eu_2002_44": wbv.eu_verdict(a8_axis[a8_top], "a8"),
        "hse_points": wbv.exposure_points(a8_axis[a8_top]),
        "caution_zone_b1": wbv.caution_zone_verdict(k_aw, hours, "B.1"),
        "caution_zone_b2": wbv.caution_zone_verdict(k_aw, hours, "B.2"),
    }
    vdv8 = {
        "value": vdv_value,
        "axis": vdv_top,
        "by_axis": vdv_axis,
        "exposure_hours": hours,
        "eu_2002_44": wbv.eu_verdict(vdv_value, "vdv"),
        "caution_zone": "above" if vdv_value > hi else ("in" if vdv_value >= lo else "below"),
    }
    return a8, vdv8


def _cmd_wbv(args: argparse.Namespace) -> int:
    from hislo.sims.wbv import iso2631 as wbv
    from hislo.sims.wbv.accel_record import read_accel_record

    record = read_accel_record(args.accel, fs_hz=args.fs)
    wanted = ["x", "y", "z"] if args.axis == "all" else [args.axis]
    missing = [a for a in wanted if a not in record.axes]
    if args.axis != "all" and missing:
        raise HisloInputError(
            f"{args.accel}: no a{args.axis} column for --axis {args.axis} "
            f"(it has {', '.join('a' + a for a in record.axes)})"
        )
    axes = [a for a in wanted if a in record.axes]
    if args.window is not None and args.window[1] > record.duration_s + 1e-9:
        raise HisloInputError(
            f"--window {args.window[0]:g}:{args.window[1]:g} ends after the record "
            f"({record.duration_s:g} s)"
        )
    if args.window is not None and (args.window[1] - args.window[0]) < 1.0:
        raise HisloInputError("--window must span at least 1 s (the running RMS needs it)")
    if args.exposure_hours is not None and not (
        wbv.CAUTION_ZONE_HOURS[0] <= args.exposure_hours <= wbv.CAUTION_ZONE_HOURS[1]
    ):
        raise HisloInputError(
            f"--exposure-hours {args.exposure_hours:g}: give a daily exposure between 10 min "
            "(0.17) and 24 h"
        )
    metrics = {
        a: wbv.axis_metrics(record.axes[a], record.fs_hz, a, window_s=args.window) for a in axes
    }
    report: dict[str, Any] = {}
    for a, m in metrics.items():
        entry = m.to_json()
        entry["comfort"] = wbv.comfort_bands(m.aw)
        entry["fs_hz"] = record.fs_hz
        entry["window_s"] = list(args.window) if args.window else [0.0, record.duration_s]
        report[a] = entry
    if args.exposure_hours is not None:
        report["a8"], report["vdv8"] = _exposure_summary(metrics, args.exposure_hours)
    if args.out is not None:
        from hislo.sims.io import save_figure, write_json
        from hislo.sims.plots import wbv_figure

        fig = wbv_figure(record, metrics, args.window)
        write_json(Path(args.out) / "wbv.json", report)
        save_figure(Path(args.out) / "wbv.png", fig)
    if args.json:
        _print_json(report)
        return 0
    window = report[axes[0]]["window_s"]
    print(f"wbv: {args.accel}  fs={record.fs_hz:g} Hz  window {window[0]:g}-{window[1]:g} s")
    print(
        f"{'axis':<4} {'weight':<6} {'RMS':>7} {'aw':>7} {'MTVV':>7} {'VDV':>7} {'crest':>6}"
        "  comfort (ISO 2631-1 Annex C)"
    )
    for a, m in metrics.items():
        print(
            f"{a:<4} {m.weighting:<6} {m.rms:7.3f} {m.aw:7.3f} {m.mtvv:7.3f} {m.vdv:7.3f} "
            f"{m.crest_factor:6.2f}  {' / '.join(report[a]['comfort'])}"
        )
    print("units: RMS, aw, MTVV in m/s^2 (RMS unweighted), VDV in m/s^1.75")
    for a, m in metrics.items():
        if m.needs_additional_methods:
            print(f"{a}: RMS alone is not enough ({'; '.join(m.reasons)}): read MTVV and VDV")
    if args.exposure_hours is not None:
        a8, vdv8 = report["a8"], report["vdv8"]
        print(
            f"daily exposure {args.exposure_hours:g} h: A(8) = {a8['value']:.3f} m/s^2 "
            f"({a8['axis']}), {a8['eu_2002_44']} (0.5 / 1.15), HSE points "
            f"{a8['hse_points']:.0f}; caution zone: {a8['caution_zone_b1']} (B.1), "
            f"{a8['caution_zone_b2']} (B.2)"
        )
        print(
            f"                    VDV = {vdv8['value']:.2f} m/s^1.75 ({vdv8['axis']}), "
            f"{vdv8['eu_2002_44']} (9.1 / 21); caution zone (8.5-17): {vdv8['caution_zone']}"
        )
    if args.out is not None:
        print(f"wrote {Path(args.out) / 'wbv.json'} and {Path(args.out) / 'wbv.png'}")
    return 0


def _add_wbv(sub: argparse._SubParsersAction) -> None:
    p = sub.add_parser(
        "wbv",
        help="score a seat accelerometer record per ISO 2631-1",
        description=(
            "Score a seat accelerometer record the way ISO 2631-1 does, and with the source's "
            "unweighted RMS. ACCEL.csv: a header with t_s (s, evenly spaced) and one or more of "
            "ax (fore-aft), ay (lateral), az (vertical) in m/s^2; without t_s give --fs. A file "
            "without a header is read as az | t_s,az | ax,ay,az | t_s,ax,ay,az. Weightings: Wk "
            "for z, Wd for x and y; sampling rate at least 400 Hz; at least 1 s of samples."
        ),
    )
    p.add_argument("accel", type=Path, metavar="ACCEL.csv", help="the accelerometer record")
    p.add_argument(
        "--fs",
        type=_positive_float,
        metavar="HZ",
        help="sampling rate, when the file has no t_s column",
    )
    p.add_argument(
        "--axis",
        choices=("z", "x", "y", "all"),
        default="all",
        help="axis to score (default: every axis in the file)",
    )
    p.add_argument(
        "--window",
        type=_parse_window,
        metavar="A:B",
        help="evaluate from A to B seconds (the filter runs over the whole record)",
    )
    p.add_argument(
        "--exposure-hours",
        type=_positive_float,
        metavar="H",
        help="daily exposure time: adds A(8), VDV for the day, EU values, caution zone",
    )
    p.add_argument("--out", type=Path, metavar="DIR", help="write wbv.json and wbv.png here")
    p.add_argument("--json", action="store_true", help="print the result as one JSON object")
    p.set_defaults(handler=_cmd_wbv)


# -- truck: simulate, life -----------------------------------------------------------------------
def _truck_config(args: argparse.Namespace) -> Any:
    from hislo.sims.truck.config import TruckConfig, load_truck_config

    config = load_truck_config(args.config) if args.config is not None else TruckConfig()
    if getattr(args, "strut_model", None):
        config = config.model_copy(update={"strut_model": args.strut_model})
    return config


def _struts_from_file(path: Path, strut_model: str) -> Any:
    from hislo.sims.io import read_yaml
    from hislo.sims.struts.hydropneumatic import StrutCondition
    from hislo.sims.struts.linear import STRUT_NAMES, StrutParameters

    raw = read_yaml(path, "struts")
    if not isinstance(raw, dict):
        raise HisloInputError(f"{path}: expected a mapping strut -> values, got {raw!r}")
    unknown = sorted(set(raw) - set(STRUT_NAMES))
    missing = [n for n in STRUT_NAMES if n not in raw]
    if unknown or missing:
        raise HisloInputError(
            f"{path}: struts must be exactly {', '.join(STRUT_NAMES)}"
            + (f"; unknown: {', '.join(map(str, unknown))}" if unknown else "")
            + (f"; missing: {', '.join(missing)}" if missing else "")
        )
    fields = (
        ("k_n_per_m", "c_n_s_per_m")
        if strut_model == "linear"
        else ("gas_mass_fraction", "oil_loss_m3", "orifice_wear")
    )
    values: dict[str, list[float]] = {f: [] for f in fields}
    for name in STRUT_NAMES:
        entry = raw[name]
        if not isinstance(entry, dict) or set(entry) != set(fields):
            raise HisloInputError(
                f"{path}: `{name}` needs exactly {', '.join(fields)} for the {strut_model} "
                f"strut model, got {entry!r}"
            )
        for f in fields:
            try:
                values[f].append(float(entry[f]))
            except (TypeError, ValueError):
                raise HisloInputError(
                    f"{path}: `{name}.{f}` is not a number: {entry[f]!r}"
                ) from None
    try:
        if strut_model == "linear":
            return StrutParameters(np.array(values["k_n_per_m"]), np.array(values["c_n_s_per_m"]))
        return StrutCondition(*(np.array(values[f]) for f in fields))
    except ValueError as e:
        raise HisloInputError(f"{path}: {e}") from e


def _pi_at_age(years: float) -> float:
    from hislo.sims.ageing.process import HOURS_PER_YEAR, simulate_fleet

    hours = round(years * HOURS_PER_YEAR)
    history = simulate_fleet(200, hours, rng=0, record_every_h=max(hours, 1))
    return float(history.mean_pi()[-1])


def _cmd_simulate(args: argparse.Namespace) -> int:
    from hislo.sims.ageing.process import HOURS_PER_YEAR, STRUT_LIFE_H
    from hislo.sims.struts.hydropneumatic import condition_from_pi
    from hislo.sims.struts.linear import one_to_one
    from hislo.sims.truck.model import Truck
    from hislo.sims.wbv.accel_record import write_accel_record

    config = _truck_config(args)
    source: dict[str, Any] = {}
    if args.struts is not None:
        variant = _struts_from_file(args.struts, config.strut_model)
        source["struts_file"] = str(args.struts)
    else:
        if args.age_years is not None:
            if not 0 <= args.age_years <= STRUT_LIFE_H / HOURS_PER_YEAR:
                raise HisloInputError(
                    f"--age-years {args.age_years:g} is beyond the configured strut life "
                    f"({STRUT_LIFE_H / HOURS_PER_YEAR:g} years); give 0 to 7"
                )
            pi = _pi_at_age(args.age_years)
            source["age_years"] = args.age_years
        else:
            pi = 1.0 if args.pi is None else args.pi
            if not 0 < pi <= 1.5:
                raise HisloInputError(f"--pi {pi:g} is outside (0, 1.5]")
        source["pi"] = pi
        variant = one_to_one(pi) if config.strut_model == "linear" else condition_from_pi(pi)
    truck = Truck(config)
    response = truck.simulate([variant])
    metrics = response.metrics(0, config.load.window_s)
    report = {
        **metrics,
        "strut_model": config.strut_model,
        **source,
        "window_s": config.load.window_s,
        "fs_hz": response.fs_hz,
    }
    if args.out is not None:
        from hislo.sims.io import save_figure, write_json
        from hislo.sims.plots import seat_figure

        out = Path(args.out)
        fig = seat_figure(response, report)
        accel = response.accel[0]
        write_accel_record(
            out / "seat.csv", response.t_s, {"x": accel[:, 0], "y": accel[:, 1], "z": accel[:, 2]}
        )
        write_json(out / "metrics.json", report)
        save_figure(out / "seat.png", fig)
    if args.json:
        _print_json(report)
        return 0
    print(
        f"simulate: one HISLO event, {config.strut_model} struts, "
        + ", ".join(f"{k}={v}" for k, v in source.items())
    )
    for key in ("rms_vertical", "rms_fore_aft", "aw_z", "aw_x", "vdv_z", "peak_vertical"):
        print(f"  {key:<14} {metrics[key]:8.4f}")
    print(
        f"  (RMS: unweighted over the first {config.load.window_s:g} s, the source's metric; "
        "aw: ISO 2631-1)"
    )
    if args.out is not None:
        print(f"wrote {Path(args.out) / 'seat.csv'} (hislo wbv reads it), metrics.json, seat.png")
    return 0


def _add_simulate(sub: argparse._SubParsersAction) -> None:
    p = sub.add_parser(
        "simulate",
        help="simulate one HISLO event on the MuJoCo truck",
        description="One HISLO event: the seat acceleration of the truck with struts given by "
        "age (the fleet-mean PI at that age under 40-hour SM), by PI, or by a YAML "
        "file (per strut: k_n_per_m and c_n_s_per_m for linear struts; "
        "gas_mass_fraction, oil_loss_m3, orifice_wear for hydropneumatic ones).",
    )
    which = p.add_mutually_exclusive_group()
    which.add_argument("--age-years", type=float, metavar="Y", help="truck age, 0 to 7 years")
    which.add_argument("--pi", type=float, metavar="P", help="performance index (default 1)")
    which.add_argument("--struts", type=Path, metavar="FILE", help="struts YAML file")
    p.add_argument(
        "--strut-model",
        choices=("linear", "hydropneumatic"),
        help="strut model (default: the config's, linear)",
    )
    p.add_argument("--config", type=Path, help="truck config YAML (default: built-in)")
    p.add_argument(
        "--out", type=Path, metavar="DIR", help="write seat.csv, metrics.json and seat.png here"
    )
    p.add_argument("--json", action="store_true", help="print the metrics as one JSON object")
    p.set_defaults(handler=_cmd_simulate)


def _cmd_life(args: argparse.Namespace) -> int:
    from hislo.sims.ageing.process import BASELINE_POLICY, HOURS_PER_YEAR, STRUT_LIFE_H
    from hislo.sims.io import save_figure, write_json
    from hislo.sims.life import strut_life
    from hislo.sims.plots import life_figure
    from hislo.sims.truck.model import Truck

    if args.policy != "fixed-sm-40":
        raise HisloInputError(f"--policy {args.policy!r}: only fixed-sm-40 is available here")
    if not 0 < args.years <= STRUT_LIFE_H / HOURS_PER_YEAR:
        raise HisloInputError(f"--years {args.years:g}: give more than 0 and at most 7")
    config = _truck_config(args)
    hours = round(args.years * HOURS_PER_YEAR)
    life = strut_life(
        Truck(config), hours, BASELINE_POLICY, rng=args.seed, exact=args.exact, progress=True
    )
    summary = {
        "policy": args.policy,
        "years": args.years,
        "seed": args.seed,
        "strut_model": config.strut_model,
        **life.summary(),
    }
    out = Path(args.out)
    fig = life_figure(life.table, summary)
    from hislo.sims.io import atomic_write

    atomic_write(
        out / "life.csv", lambda tmp: life.table.to_csv(tmp, index=False, float_format="%.8g")
    )
    write_json(out / "life.json", summary)
    save_figure(out / "life.png", fig)
    print(
        f"life: {hours} h, {config.strut_model} struts, "
        f"{'exact' if args.exact else 'surrogate'}: seat RMS {summary['rms_vertical_start']:.3f}"
        f" -> {summary['rms_vertical_end']:.3f} m/s^2 ({summary['rms_vertical_change']:+.1%}),"
        f" PI {summary['pi_start']:.3f} -> {summary['pi_end']:.3f}"
    )
    print(f"wrote {out / 'life.csv'}, {out / 'life.json'}, {out / 'life.png'}")
    return 0


def _add_life(sub: argparse._SubParsersAction) -> None:
    p = sub.add_parser(
        "life",
        help="a whole strut life: PI and seat RMS at every working hour",
        description="Age one truck hour by hour under a policy and score a HISLO event at every "
        "working hour (the source's Figure 7.7, computed): surrogate by default, "
        "MuJoCo at every hour with --exact (about 10 minutes for 7 years on 2 cores).",
    )
    p.add_argument("--policy", default="fixed-sm-40", help="maintenance policy (fixed-sm-40)")
    p.add_argument("--years", type=float, default=7.0, help="truck years (default 7)")
    p.add_argument("--exact", action="store_true", help="run MuJoCo at every hour")
    p.add_argument("--seed", type=int, default=0, help="random seed of the ageing process")
    p.add_argument(
        "--strut-model",
        choices=("linear", "hydropneumatic"),
        help="strut model (default: the config's, linear)",
    )
    p.add_argument("--config", type=Path, help="truck config YAML (default: built-in)")
    p.add_argument(
        "--out",
        type=Path,
        metavar="DIR",
        required=True,
        help="write life.csv, life.json and life.png here",
    )
    p.set_defaults(handler=_cmd_life)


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
        _print_json({k: v for k, v in report.items() if k != "per_episode"})
        return 0
    print(f"evaluate: {args.episodes} paired episodes from seed {args.seed}\n")
    print(table)
    print(f"wrote {out / 'report.json'}, report.md, distributions.png, episode.png")
    return 0


def _add_evaluate(sub: argparse._SubParsersAction) -> None:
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
    p.add_argument("--episodes", type=_positive_int, default=30, help="paired episodes")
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


# -- loop --------------------------------------------------------------------------------------
def _run_loop(run: Callable[..., dict[str, Any]], *args: Any, **kwargs: Any) -> dict[str, Any]:
    """Run one loop kind: PySINDy's threshold warnings silenced, bad data as exit-2 errors."""
    import warnings

    try:
        with warnings.catch_warnings():
            warnings.simplefilter("ignore")  # PySINDy warns when the threshold drops every term
            return run(*args, **kwargs)
    except ValueError as e:
        raise HisloInputError(str(e)) from e


def _write_loop_report(args: argparse.Namespace, report: dict[str, Any], fig: Any) -> int:
    """Write report.json, report.md and residual.png (all built first), print or --json."""
    from hislo.sims.io import save_figure, write_json, write_text
    from hislo.sims.loop.report import loop_markdown

    markdown = loop_markdown(report)  # everything is built before anything is written
    out = Path(args.out)
    write_json(out / "report.json", report)
    write_text(out / "report.md", markdown)
    save_figure(out / "residual.png", fig)
    if args.json:
        _print_json(report)
        return 0
    print(markdown)
    print(f"wrote {out / 'report.json'}, report.md, residual.png")
    return 0


def _cmd_loop(args: argparse.Namespace) -> int:

    from hislo.sims.loop.data import parse_slice, read_series, series_parts
    from hislo.sims.loop.report import residual_figure
    from hislo.sims.loop.series import run_series_loop

    if args.kind == "runs":
        return _loop_runs(args)
    if args.kind == "log":
        return _loop_log(args)
    if args.input is None or args.output is None:
        raise HisloInputError("--kind series needs --input COL and --output COL")
    series = read_series(args.data, args.input, args.output, args.fs, args.remove_mean)
    n = len(series.y)
    fit, test = series_parts(
        n,
        parse_slice(args.fit_slice, n, "fit-slice"),
        parse_slice(args.test_slice, n, "test-slice"),
    )
    report = _run_loop(run_series_loop, series, fit, test)
    declared, final = report.pop("_models")
    report = {"kind": "series", "data": str(args.data), **report}
    fig = residual_figure(series, fit, declared, final)
    return _write_loop_report(args, report, fig)


def _loop_log(args: argparse.Namespace) -> int:

    from hislo.sims.ageing.strut_log import read_strut_log
    from hislo.sims.loop.log import run_log_loop
    from hislo.sims.loop.report import log_figure

    log = read_strut_log(args.data)
    report = _run_loop(run_log_loop, log)
    before, after, fit_rows, test_rows = report.pop("_predictions")
    report = {"kind": "log", "data": str(args.data), **report}
    fig = log_figure(log, before, after, fit_rows, test_rows)
    return _write_loop_report(args, report, fig)


def _loop_runs(args: argparse.Namespace) -> int:

    from hislo.sims.loop.report import runs_figure
    from hislo.sims.loop.runs import run_runs_loop
    from hislo.sims.truck.hislo_runs import read_hislo_runs

    runs = read_hislo_runs(args.data)
    report = _run_loop(run_runs_loop, runs, seed=args.seed)
    before, after = report.pop("_predictions")
    report = {"kind": "runs", "data": str(args.data), **report}
    fig = runs_figure(runs, report, before, after)
    return _write_loop_report(args, report, fig)


def _add_loop(sub: argparse._SubParsersAction) -> None:
    p = sub.add_parser(
        "loop",
        help="fit, find the residual, trace it to a missing effect, add it, report",
        description="The closed loop on measured data: fit the declared model on the fit part, "
        "test its residual, rank named physical effects (and a generic sparse "
        "regression), add the supported ones, and report the test error before and "
        "after. --kind series: input/output time series (declared model: a linear "
        "mass-spring-damper); errors are free-run simulation errors.",
    )
    p.add_argument("data", type=Path, metavar="DATA", help="CSV file")
    p.add_argument(
        "--kind",
        choices=("series", "runs", "log"),
        required=True,
        help="kind of data: series (input/output time series), runs (the "
        "data/source/hislo-runs.csv schema), log (a strut log, the hislo fit-ageing format)",
    )
    p.add_argument("--seed", type=int, default=0, help="seed of the held-out 25 %% (runs)")
    p.add_argument("--input", metavar="COL", help="input column (series)")
    p.add_argument("--output", metavar="COL", help="output column (series)")
    p.add_argument(
        "--fs", type=_positive_float, metavar="HZ", help="sampling rate when there is no t_s column"
    )
    p.add_argument("--fit-slice", metavar="A:B", help="sample indices of the fit part")
    p.add_argument("--test-slice", metavar="A:B", help="sample indices of the test part")
    p.add_argument("--remove-mean", action="store_true", help="remove input and output means")
    p.add_argument("--out", type=Path, required=True, metavar="DIR")
    p.add_argument("--json", action="store_true", help="print the report as one JSON object")
    p.set_defaults(handler=_cmd_loop)


# -- entry point -------------------------------------------------------------------------------
_SUBCOMMANDS: tuple[Callable[[argparse._SubParsersAction], None], ...] = (
    _add_fit_ageing,
    _add_fleet,
    _add_wbv,
    _add_simulate,
    _add_life,
    _add_evaluate,
    _add_loop,
)


def build_parser() -> argparse.ArgumentParser:
    """The ``hislo`` argument parser with every subcommand."""
    parser = argparse.ArgumentParser(
        prog="hislo",
        description="hislo-gym: ageing haul-truck suspensions, whole-body vibration under "
        "high-impact shovel loading, and maintenance planning.",
    )
    sub = parser.add_subparsers(dest="command", metavar="COMMAND", required=True)
    for add in _SUBCOMMANDS:
        add(sub)
    return parser


def main(argv: Sequence[str] | None = None) -> int:
    """Run ``hislo``; returns the exit code (0 ok, 2 bad input)."""
    parser = build_parser()
    args = parser.parse_args(argv)
    try:
        handler: Handler = args.handler
        return handler(args)
    except HisloInputError as e:
        print(f"hislo {args.command}: error: {e}", file=sys.stderr)
        return 2


if __name__ == "__main__":
    sys.exit(main())
