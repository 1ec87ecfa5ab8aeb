"""Can the exact truck take a coarser step or a cheaper integrator? Seat-metric error and
cost per HISLO event against today's model (2 ms, implicitfast), side by side in one run.

A setting is admissible only if every smooth seat metric stays within 0.05 % of the 2 ms step
(the issue's bar). The WBV filters need at least 400 Hz, so 2.5 ms is the coarsest step tried.

    python benchmarks/bench_physics_step.py [--events 8]
"""

from __future__ import annotations

import argparse
import time
from collections.abc import Callable

import mujoco
import numpy as np
from mujoco import rollout

from hislo.sims.truck.config import TruckConfig
from hislo.sims.truck.hislo_load import G_M_S2, bed_force_n
from hislo.sims.truck.model import Truck, batch_seat_metrics, diverged_runs
from hislo.sims.truck.surrogate import METRICS


def run(
    truck: Truck, variants: list, change: Callable[[mujoco.MjModel], None]
) -> tuple[float, dict[str, np.ndarray]]:
    """Milliseconds per event and the seat metrics, with ``change`` applied to each model."""
    joints = [truck.strut_joints(v) for v in variants]
    models = [truck.mj_model(v) for v in variants]
    for model in models:
        change(model)
    states = np.stack([truck.initial_state(m, j) for m, j in zip(models, joints, strict=True)])
    dt = float(models[0].opt.timestep)
    n_steps = int(round(truck.duration_s / dt))
    force = bed_force_n(truck.config.load, np.arange(n_steps) * dt, truck.duration_s)
    control = np.broadcast_to(force[None, :, None], (len(models), n_steps, 1)).copy()
    datas = [mujoco.MjData(models[0]) for _ in range(2)]
    t0 = time.perf_counter()
    _, sensordata = rollout.rollout(models, datas, states, control, nstep=n_steps)
    ms = (time.perf_counter() - t0) / len(models) * 1e3
    if diverged_runs(sensordata[:, :, int(models[0].sensor("clock").adr[0])]).any():
        raise SystemExit("a run diverged under this setting: its seat metrics would mean nothing")
    adr = int(models[0].sensor("seat_accel").adr[0])
    accel = sensordata[:, :, adr : adr + 3] - np.array([0.0, 0.0, G_M_S2])
    return ms, batch_seat_metrics(accel, 1.0 / dt, truck.config.load.window_s)


def euler(model: mujoco.MjModel) -> None:
    model.opt.integrator = mujoco.mjtIntegrator.mjINT_EULER


def step_2_5_ms(model: mujoco.MjModel) -> None:
    model.opt.timestep = 0.0025


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--events", type=int, default=8)
    args = parser.parse_args()
    truck = Truck(TruckConfig(strut_model="hydropneumatic"))
    pi = np.linspace(0.55, 1.0, args.events)
    shock = np.resize([0.0, 0.0, 0.05, 0.0, 0.1], args.events)
    variants = [truck.strut_model.variant(s) for s in truck.strut_model.state(pi, shock)]
    base_ms, ref = run(truck, variants, lambda m: None)
    print("| setting | ms/event | ratio | largest error | admissible (<= 0.05 %) |")
    print("|---|---|---|---|---|")
    print(f"| 2 ms, implicitfast (today) | {base_ms:.1f} | 1 | 0 | yes |")
    for name, change in (
        ("2 ms, Euler", euler),
        ("2.5 ms, implicitfast", step_2_5_ms),
        ("2.5 ms, Euler", lambda m: (euler(m), step_2_5_ms(m))),
    ):
        ms, metrics = run(truck, variants, change)
        err = max(float(np.max(np.abs(metrics[k] / ref[k] - 1))) for k in METRICS)
        print(
            f"| {name} | {ms:.1f} | {ms / base_ms:.2f} | {err:.3%} | "
            f"{'yes' if err <= 5e-4 else 'no'} |"
        )


if __name__ == "__main__":
    main()
