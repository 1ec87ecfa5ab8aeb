"""Truck benchmarks, each measured side by side in one run.

(a) exact cost per HISLO event on the serial engine (struts, model copies, equilibria,
    rollout of the events four to a MuJoCo model, ISO 2631-1 metrics; pipelined) against the raw
    ``mujoco.rollout`` stepping of the same events on the same threads, one to a model (the
    plain call, and one recording the sensors alone) and four to a model, and against the same
    work chunk by chunk, not pipelined: medians of 3 interleaved rounds (``--tune``: over chunk
    sizes and thread counts; ``--trucks-per-model``: the layout);
(b) the exact 7-year life (34,651 events) wall time (``--life``; about 8 minutes on 2 cores),
    against raw stepping of a sample of the life's own events on the same threads;
(c) the surrogate life wall time, and the surrogate's largest relative error against exact runs
    at 200 random strut states.

    python benchmarks/bench_truck.py [--events 768] [--tune] [--life] [--strut-model linear]
"""

from __future__ import annotations

import argparse
import os
import time
from typing import Any

import mujoco
import numpy as np
from mujoco import rollout
from tqdm import tqdm

from hislo.sims.ageing.process import STRUT_LIFE_H, FixedSchedule
from hislo.sims.life import EXACT_CHUNK, age_one_truck, strut_life
from hislo.sims.struts import strut_model_names
from hislo.sims.truck.config import TruckConfig
from hislo.sims.truck.engine import SerialEngine, chunk_metrics
from hislo.sims.truck.model import TRUCKS_PER_MODEL, Truck
from hislo.sims.truck.surrogate import METRICS, SeatSurrogate, state_variants


def life_variants(truck: Truck, n: int, seed: int = 0) -> list[Any]:
    """``n`` strut variants spread over a 7-year life under the 40-hour schedule."""
    frame = age_one_truck(STRUT_LIFE_H, FixedSchedule(), np.random.default_rng(seed), None)
    states = truck.strut_model.state(frame["pi"].to_numpy(), frame["loss_shock"].to_numpy())
    rows = np.linspace(0, len(frame) - 1, n).round().astype(int)
    return state_variants(truck, np.asarray(states)[rows])


def raw_stepping_s(
    truck: Truck,
    variants: list[Any],
    chunk: int,
    threads: int,
    sensors_only: bool = False,
    side_by_side: bool = False,
) -> float:
    """Seconds of ``mujoco.rollout`` alone on the chunks' prepared models (preparation untimed):
    the plain call, or (``sensors_only``) recording the sensors alone, as the engine does; one
    event a model, or (``side_by_side``) the truck's blocks of several (``Truck.trucks_per_model``),
    the models the engine steps."""
    total = 0.0
    for start in range(0, len(variants), chunk):
        batch = truck.prepare(variants[start : start + chunk], pool=0 if side_by_side else None)
        models, initial_state = batch.models, batch.initial_state
        if side_by_side:
            assert batch.blocks is not None, "this truck steps one event a model"
            models, initial_state = batch.blocks.models, batch.blocks.initial_state
        datas = [mujoco.MjData(models[0]) for _ in range(threads)]
        n = len(models)
        ctrl = np.broadcast_to(
            truck.bed_force_n[None, :, None], (n, truck.n_steps, models[0].nu)
        ).copy()
        if sensors_only:
            out = np.empty((n, truck.n_steps, models[0].nsensordata))
            t0 = time.perf_counter()
            rollout.rollout(
                models,
                datas,
                initial_state,
                ctrl,
                nstep=truck.n_steps,
                skip_checks=True,
                state=None,
                sensordata=out,
                chunk_size=max(1, n // (threads * 10)),
            )
        else:
            t0 = time.perf_counter()
            rollout.rollout(models, datas, initial_state, ctrl, nstep=truck.n_steps)
        total += time.perf_counter() - t0
    return total


def engine_s(truck: Truck, variants: list[Any], chunk: int, threads: int) -> float:
    """Seconds of the serial engine (pipelined) for every metric of every event."""
    t0 = time.perf_counter()
    with tqdm(disable=True) as bar:
        SerialEngine(nthread=threads).run(truck, variants, chunk, METRICS, bar)
    return time.perf_counter() - t0


def unpipelined_s(truck: Truck, variants: list[Any], chunk: int, threads: int) -> float:
    """Seconds of the same work chunk by chunk (prepare, step, score, in turn)."""
    t0 = time.perf_counter()
    for start in range(0, len(variants), chunk):
        chunk_metrics(truck, variants[start : start + chunk], threads)
    return time.perf_counter() - t0


def per_event_ms(
    truck: Truck,
    variants: list[Any],
    chunk: int,
    threads: int,
    unpipelined: bool = True,
    rounds: int = 3,
) -> dict[str, float]:
    """Median ms per event over ``rounds`` interleaved rounds (this machine is noisy): raw
    stepping (plain, and sensors alone), the engine and (optionally) the unpipelined loop."""
    n = len(variants)
    runs: dict[str, Any] = {
        "raw": lambda: raw_stepping_s(truck, variants, chunk, threads),
        "raw_sensors": lambda: raw_stepping_s(truck, variants, chunk, threads, True),
        "engine": lambda: engine_s(truck, variants, chunk, threads),
    }
    if truck.trucks_per_model > 1:
        runs["raw_side_by_side"] = lambda: raw_stepping_s(
            truck, variants, chunk, threads, sensors_only=True, side_by_side=True
        )
    if unpipelined:
        runs["unpipelined"] = lambda: unpipelined_s(truck, variants, chunk, threads)
    times: dict[str, list[float]] = {k: [] for k in runs}
    for _ in range(rounds):
        for k, run in runs.items():
            times[k].append(run() / n * 1e3)
    return {k: float(np.median(v)) for k, v in times.items()}


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--events", type=int, default=768)
    parser.add_argument("--tune", action="store_true", help="(a) over chunk sizes and threads")
    parser.add_argument("--life", action="store_true", help="also time the exact 7-year life")
    parser.add_argument(
        "--strut-model",
        default="linear",
        choices=strut_model_names(),
        help="the strut model of the events (default: %(default)s, as the recorded runs)",
    )
    parser.add_argument("--trucks-per-model", type=int, default=TRUCKS_PER_MODEL)
    args = parser.parse_args()
    threads = os.cpu_count() or 1
    truck = Truck(TruckConfig(strut_model=args.strut_model), args.trucks_per_model)

    variants = life_variants(truck, args.events)
    ms = per_event_ms(truck, variants, EXACT_CHUNK, threads)
    print(
        f"(a) {args.events} events of {truck.n_steps} steps, chunk {EXACT_CHUNK}, {threads} "
        f"threads: engine {ms['engine']:.2f} ms/event, raw rollout stepping {ms['raw']:.2f} "
        f"({ms['engine'] / ms['raw']:.3f}x raw); raw recording the sensors alone "
        f"{ms['raw_sensors']:.2f} ({ms['engine'] / ms['raw_sensors']:.3f}x); not pipelined "
        f"{ms['unpipelined']:.2f} ({ms['unpipelined'] / ms['raw']:.3f}x raw)"
    )
    if "raw_side_by_side" in ms:
        print(
            f"(a) the same models {truck.trucks_per_model} to a MuJoCo model (what the engine "
            f"steps), raw, sensors alone: {ms['raw_side_by_side']:.2f} ms/event; the engine is "
            f"{ms['engine'] / ms['raw_side_by_side']:.3f}x that"
        )
    if args.tune:
        grid = [(c, threads) for c in (256, 512, 1024)] + [(EXACT_CHUNK, t) for t in (1, 3)]
        for chunk, nthread in grid:
            ms = per_event_ms(truck, variants, chunk, nthread, unpipelined=False)
            print(
                f"(a) chunk {chunk}, {nthread} threads: engine {ms['engine']:.2f} ms/event, "
                f"raw {ms['raw']:.2f} ({ms['engine'] / ms['raw']:.3f}x raw), sensors alone "
                f"{ms['raw_sensors']:.2f} ({ms['engine'] / ms['raw_sensors']:.3f}x)"
            )

    t0 = time.perf_counter()
    table = SeatSurrogate.build(truck)
    build_s = time.perf_counter() - t0
    err = table.validate(truck, n_states=200, seed=0)
    t0 = time.perf_counter()
    life = strut_life(truck, STRUT_LIFE_H, surrogate=table, rng=0)
    life_s = time.perf_counter() - t0
    print(
        f"(c) surrogate ({args.strut_model}): built in {build_s:.1f} s; max relative error "
        f"vs exact at 200 random states {err:.2e} ({err:.4%}); 7-year life "
        f"({STRUT_LIFE_H} h) in {life_s:.2f} s"
    )

    if args.life:
        t0 = time.perf_counter()
        exact = strut_life(truck, STRUT_LIFE_H, rng=0, exact=True, progress=True)
        exact_s = time.perf_counter() - t0
        events = STRUT_LIFE_H + 1
        sample = life_variants(truck, 2 * EXACT_CHUNK)
        raw = raw_stepping_s(truck, sample, EXACT_CHUNK, threads) / len(sample)
        diff = np.max(np.abs(life.table["rms_vertical"] / exact.table["rms_vertical"] - 1))
        print(
            f"(b) exact 7-year life: {exact_s:.0f} s ({exact_s / 60:.1f} min), "
            f"{exact_s / events * 1e3:.2f} ms/event; raw rollout stepping of {len(sample)} of its "
            f"events on {threads} threads, one a model, {raw * 1e3:.2f} ms/event: "
            f"{exact_s / events / raw:.3f}x raw (raw alone for the life: "
            f"{raw * events / 60:.1f} min); surrogate life vs exact: max relative difference in "
            f"seat RMS {diff:.2e}; ratio exact/surrogate {exact_s / life_s:.0f}x"
        )
        if truck.trucks_per_model > 1:
            raw_blocks = raw_stepping_s(truck, sample, EXACT_CHUNK, threads, True, True)
            raw_blocks /= len(sample)
            print(
                f"(b) the same sample {truck.trucks_per_model} to a MuJoCo model, raw, sensors "
                f"alone: {raw_blocks * 1e3:.2f} ms/event; the life is "
                f"{exact_s / events / raw_blocks:.3f}x that"
            )


if __name__ == "__main__":
    main()
