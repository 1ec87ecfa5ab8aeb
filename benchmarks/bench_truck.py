"""Truck benchmarks, each measured side by side in one run.

(a) exact batch cost per HISLO event (Truck.simulate: models, equilibria, rollout, metrics) vs
    the raw stepping of the same steps on the same threads (mujoco.rollout alone);
(b) the exact 7-year life (34,650 events) wall time (``--life``; about 10 minutes on 2 cores);
(c) the surrogate life wall time, and the surrogate's largest relative error against exact runs
    at 200 random strut states.

    python benchmarks/bench_truck.py [--events 200] [--life] [--strut-model linear]
"""

from __future__ import annotations

import argparse
import os
import time

import mujoco
import numpy as np
from mujoco import rollout

from hislo.sims.ageing.process import STRUT_LIFE_H
from hislo.sims.life import strut_life
from hislo.sims.struts.linear import one_to_one
from hislo.sims.truck.config import TruckConfig
from hislo.sims.truck.model import Truck
from hislo.sims.truck.surrogate import SeatSurrogate


def batch_overhead(truck: Truck, n: int, threads: int) -> tuple[float, float, float]:
    """Seconds per event: Truck.simulate (models, equilibria, rollout, sensor extraction), the
    seat metrics of the batch, and rollout stepping alone on the same models and threads."""
    variants = [one_to_one(np.array([p])) for p in np.linspace(0.7, 1.0, n)]
    t0 = time.perf_counter()
    response = truck.simulate(variants, nthread=threads)
    sim = (time.perf_counter() - t0) / n
    t0 = time.perf_counter()
    response.all_metrics()
    metrics = (time.perf_counter() - t0) / n
    models = [truck.mj_model(v) for v in variants]
    states = np.stack(
        [
            truck.initial_state(m, truck.strut_joints(v))
            for m, v in zip(models, variants, strict=True)
        ]
    )
    datas = [mujoco.MjData(models[0]) for _ in range(threads)]
    control = np.broadcast_to(truck.bed_force_n[None, :, None], (n, truck.n_steps, 1)).copy()
    t0 = time.perf_counter()
    rollout.rollout(models, datas, states, control, nstep=truck.n_steps)
    raw = (time.perf_counter() - t0) / n
    return sim, metrics, raw


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--events", type=int, default=200)
    parser.add_argument("--life", action="store_true", help="also time the exact 7-year life")
    parser.add_argument("--strut-model", default="linear", choices=("linear", "hydropneumatic"))
    args = parser.parse_args()
    threads = os.cpu_count() or 1
    truck = Truck(TruckConfig(strut_model=args.strut_model))

    if args.strut_model == "linear":
        sim, metrics, raw = batch_overhead(truck, args.events, threads)
        print(
            f"(a) {args.events} events, {truck.n_steps} steps each, {threads} threads: "
            f"simulate {sim * 1e3:.1f} ms/event vs raw rollout stepping {raw * 1e3:.1f} "
            f"ms/event: overhead {sim / raw - 1:+.1%}; with the ISO 2631-1 seat metrics "
            f"({metrics * 1e3:.1f} ms/event) {(sim + metrics) / raw - 1:+.1%}"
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
        diff = np.max(np.abs(life.table["rms_vertical"] / exact.table["rms_vertical"] - 1))
        print(
            f"(b) exact 7-year life: {exact_s:.0f} s ({exact_s / 60:.1f} min), "
            f"{exact_s / (STRUT_LIFE_H + 1) * 1e3:.1f} ms/event; surrogate life vs exact: "
            f"max relative difference in seat RMS {diff:.2e}; ratio exact/surrogate "
            f"{exact_s / life_s:.0f}x"
        )


if __name__ == "__main__":
    main()
