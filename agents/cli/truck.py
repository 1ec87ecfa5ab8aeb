"""Truck and whole-body-vibration subcommands: ``hislo wbv``, ``hislo simulate``, ``hislo life``."""

from __future__ import annotations

import argparse
from pathlib import Path
from typing import Any

import numpy as np

from hislo.agents.cli.common import (
    add_engine_options,
    engine_from_args,
    positive_float,
    positive_int,
    print_json,
    seed_arg,
    shown_out,
)
from hislo.sims.errors import HisloInputError
from hislo.sims.struts import DEFAULT_STRUT_MODEL, STRUT_MODELS, strut_model_names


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
        print_json(report)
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
        print(f"wrote {shown_out(args) / 'wbv.json'} and {shown_out(args) / 'wbv.png'}")
    return 0


def add_wbv(sub: argparse._SubParsersAction) -> None:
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
        type=positive_float,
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
        type=positive_float,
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
    from hislo.sims.struts import STRUT_NAMES, get_strut_model

    model = get_strut_model(strut_model)
    fields = model.variant_fields
    raw = read_yaml(path, "struts")
    if not isinstance(raw, dict):
        raise HisloInputError(f"{path}: expected a mapping strut -> values, got {raw!r}")
    unknown = sorted(map(str, set(raw) - set(STRUT_NAMES)))
    if unknown:
        raise HisloInputError(
            f"{path}: struts must be exactly {', '.join(STRUT_NAMES)}; "
            f"unknown: {', '.join(unknown)}"
        )
    # The fields of the struts given are checked before the struts left out: a typo in a key
    # is the likelier mistake, and naming it says what to fix.
    for name in (n for n in STRUT_NAMES if n in raw):
        entry = raw[name]
        if not isinstance(entry, dict):
            raise HisloInputError(
                f"{path}: `{name}` needs {', '.join(fields)} for the {strut_model} strut "
                f"model, got {entry!r}"
            )
        wrong = sorted(map(str, set(entry) - set(fields)))
        absent = [f for f in fields if f not in entry]
        if wrong or absent:
            raise HisloInputError(
                f"{path}: `{name}` needs exactly {', '.join(fields)} for the {strut_model} "
                "strut model"
                + (f"; unknown: {', '.join(wrong)}" if wrong else "")
                + (f"; missing: {', '.join(absent)}" if absent else "")
            )
    missing = [n for n in STRUT_NAMES if n not in raw]
    if missing:
        raise HisloInputError(
            f"{path}: struts must be exactly {', '.join(STRUT_NAMES)}; "
            f"missing: {', '.join(missing)}"
        )
    values: dict[str, list[float]] = {f: [] for f in fields}
    for name in STRUT_NAMES:
        for f in fields:
            try:
                values[f].append(float(raw[name][f]))
            except (TypeError, ValueError):
                raise HisloInputError(
                    f"{path}: `{name}.{f}` is not a number: {raw[name][f]!r}"
                ) from None
    try:
        return model.variant_from_fields({f: np.array(v) for f, v in values.items()})
    except ValueError as e:
        raise HisloInputError(f"{path}: {e}") from e


def _pi_at_age(years: float) -> float:
    from hislo.sims.ageing.process import HOURS_PER_YEAR, simulate_fleet

    hours = round(years * HOURS_PER_YEAR)
    history = simulate_fleet(200, hours, rng=0, record_every_h=max(hours, 1))
    return float(history.mean_pi()[-1])


def _cmd_simulate(args: argparse.Namespace) -> int:
    from hislo.sims.ageing.process import HOURS_PER_YEAR, STRUT_LIFE_H
    from hislo.sims.errors import NoStaticEquilibriumError, SimulationDivergedError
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
    truck = Truck(config)
    if args.struts is None:
        model = truck.strut_model  # the one link from PI to struts, as in the env and life
        variant = model.variant(model.state(np.array([pi]), 0.0)[0])
    try:
        response = truck.simulate([variant])
        metrics = response.metrics(0, config.load.window_s)
    except (NoStaticEquilibriumError, SimulationDivergedError) as e:
        given = f"--struts {args.struts}" if args.struts is not None else f"the struts at PI {pi:g}"
        raise HisloInputError(f"{given} ({config.strut_model} strut model): {e.why}") from e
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
        print_json(report)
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
        print(f"wrote {shown_out(args) / 'seat.csv'} (hislo wbv reads it), metrics.json, seat.png")
    return 0


def _add_truck_options(p: argparse.ArgumentParser) -> None:
    """``--strut-model`` and ``--config``, read back by :func:`_truck_config`."""
    p.add_argument(
        "--strut-model",
        choices=strut_model_names(),
        help=f"strut model (default: the config's strut_model; {DEFAULT_STRUT_MODEL} where it "
        "names none)",
    )
    p.add_argument("--config", type=Path, help="truck config YAML (default: built-in)")


def add_simulate(sub: argparse._SubParsersAction) -> None:
    p = sub.add_parser(
        "simulate",
        help="simulate one HISLO event on the MuJoCo truck",
        description="One HISLO event: the seat acceleration of the truck with struts given by "
        "age (the fleet-mean PI at that age under 40-hour SM), by PI, or by a YAML "
        "file (per strut: "
        + "; ".join(
            f"{', '.join(m.variant_fields)} for {n} struts" for n, m in STRUT_MODELS.items()
        )
        + ").",
    )
    which = p.add_mutually_exclusive_group()
    which.add_argument("--age-years", type=float, metavar="Y", help="truck age, 0 to 7 years")
    which.add_argument("--pi", type=float, metavar="P", help="performance index (default 1)")
    which.add_argument("--struts", type=Path, metavar="FILE", help="struts YAML file")
    _add_truck_options(p)
    p.add_argument(
        "--out", type=Path, metavar="DIR", help="write seat.csv, metrics.json and seat.png here"
    )
    p.add_argument("--json", action="store_true", help="print the metrics as one JSON object")
    p.set_defaults(handler=_cmd_simulate)


def _cmd_life(args: argparse.Namespace) -> int:
    from hislo.sims.ageing.process import BASELINE_POLICY, HOURS_PER_YEAR, STRUT_LIFE_H
    from hislo.sims.io import atomic_write, save_figure, write_json
    from hislo.sims.life import fleet_life
    from hislo.sims.plots import life_figure
    from hislo.sims.truck.engine import use_engine
    from hislo.sims.truck.model import Truck

    if args.policy != "fixed-sm-40":
        raise HisloInputError(f"--policy {args.policy!r}: only fixed-sm-40 is available here")
    if not 0 < args.years <= STRUT_LIFE_H / HOURS_PER_YEAR:
        raise HisloInputError(f"--years {args.years:g}: give more than 0 and at most 7")
    if args.engine != "serial" and not args.exact:
        raise HisloInputError(f"--engine {args.engine} runs exact physics: add --exact")
    engine = engine_from_args(args)
    config = _truck_config(args)
    hours = round(args.years * HOURS_PER_YEAR)
    truck = Truck(config)
    with use_engine(engine):
        lives = fleet_life(
            truck, hours, args.trucks, BASELINE_POLICY, args.seed, exact=args.exact, progress=True
        )
    head = {
        "policy": args.policy,
        "years": args.years,
        "seed": args.seed,
        "strut_model": config.strut_model,
    }
    if args.exact:
        head["engine"] = args.engine
    trend = {"seat_trend": truck.strut_model.seat_trend}
    summaries = [{**head, **life.summary(), **trend} for life in lives]
    if args.trucks == 1:
        summary, table = summaries[0], lives[0].table
    else:
        import pandas as pd

        summary = {**head, "trucks": args.trucks, "exact": args.exact}
        for key in ("rms_vertical_start", "rms_vertical_end", "rms_vertical_change", "pi_end"):
            summary[f"fleet_mean_{key}"] = float(np.mean([s[key] for s in summaries]))
        summary["per_truck"] = [
            {"truck": i, "seed": args.seed + i, **life.summary()} for i, life in enumerate(lives)
        ]
        summary |= trend
        table = pd.concat(
            [life.table.assign(truck=i) for i, life in enumerate(lives)], ignore_index=True
        )
        table = table[["truck", *[c for c in table.columns if c != "truck"]]]
    out = Path(args.out)
    fig = life_figure(table, summary)
    atomic_write(out / "life.csv", lambda tmp: table.to_csv(tmp, index=False, float_format="%.8g"))
    write_json(out / "life.json", summary)
    save_figure(out / "life.png", fig)
    first = summaries[0]
    who = "" if args.trucks == 1 else f"{args.trucks} trucks (truck 0 shown), "
    print(
        f"life: {hours} h, {who}{config.strut_model} struts, "
        f"{'exact' if args.exact else 'surrogate'}: seat RMS {first['rms_vertical_start']:.3f}"
        f" -> {first['rms_vertical_end']:.3f} m/s^2 ({first['rms_vertical_change']:+.1%}),"
        f" PI {first['pi_start']:.3f} -> {first['pi_end']:.3f}"
    )
    print(f"why: {truck.strut_model.seat_trend}")
    print(f"wrote {shown_out(args) / 'life.csv'}, life.json, life.png")
    return 0


def add_life(sub: argparse._SubParsersAction) -> None:
    p = sub.add_parser(
        "life",
        help="a whole strut life: PI and seat RMS at every working hour",
        description="Age one truck hour by hour under a policy and score a HISLO event at every "
        "working hour (the source's Figure 7.7, computed): surrogate by default, "
        "MuJoCo at every hour with --exact (5 to 8 minutes for 7 years on 2 cores).",
    )
    p.add_argument("--policy", default="fixed-sm-40", help="maintenance policy (fixed-sm-40)")
    p.add_argument("--years", type=float, default=7.0, help="truck years (default 7)")
    p.add_argument("--exact", action="store_true", help="run MuJoCo at every hour")
    p.add_argument("--seed", type=seed_arg, default=0, help="random seed of the ageing process")
    p.add_argument(
        "--trucks",
        type=positive_int,
        default=1,
        metavar="N",
        help="trucks, truck i seeded SEED + i; life.csv gains a truck column when N > 1",
    )
    add_engine_options(p)
    _add_truck_options(p)
    p.add_argument(
        "--out",
        type=Path,
        metavar="DIR",
        required=True,
        help="write life.csv, life.json and life.png here",
    )
    p.set_defaults(handler=_cmd_life)
