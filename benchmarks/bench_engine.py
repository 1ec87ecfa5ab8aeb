"""Exact HISLO events on the serial engine and on Ray with 1 and 2 workers, same events.

    python benchmarks/bench_engine.py [--events 512] [--chunk 32] [--json]

Measures, side by side in one run, wall time and CPU time (this process and every process
below it), hydro-pneumatic struts at random states (PI 0.4-1.0, shock loss 0-0.1):

- serial, one rollout thread (the per-event cost of one core);
- serial, default threads, in chunks of 512 events (``hislo life --exact`` without Ray runs
  the same engine in chunks of ``hislo.sims.life.EXACT_CHUNK``, 128);
- Ray with 1 and with 2 worker CPUs, warm (each worker has built its truck once before the
  clock starts; the warm-up, Ray's start and the workers' first truck, is reported apart).

and checks that every engine gives the same metrics bit for bit. Overhead of Ray = Ray with 1
worker against serial on 1 thread, per event, in wall time and in CPU time (the CPU figure holds
on a shared machine, where wall times depend on the share other jobs leave).
"""

from __future__ import annotations

import argparse
import json
import os
import time

import numpy as np


def _load() -> str:
    return " ".join(f"{x:.2f}" for x in os.getloadavg())


def _cpu_s() -> float:
    """CPU seconds of this process and of every process below it (a local Ray's raylet, GCS
    and workers are): the cost of a run whatever share of the CPUs other jobs leave it."""
    tick = os.sysconf("SC_CLK_TCK")
    parent: dict[int, int] = {}
    used: dict[int, float] = {}
    for p in os.listdir("/proc"):
        if not p.isdigit():
            continue
        try:
            with open(f"/proc/{p}/stat") as fh:
                fields = fh.read().rsplit(")", 1)[1].split()
        except OSError:
            continue
        parent[int(p)] = int(fields[1])
        used[int(p)] = (int(fields[11]) + int(fields[12])) / tick
    me = os.getpid()

    def below(pid: int) -> bool:
        while pid > 1:
            if pid == me:
                return True
            pid = parent.get(pid, 1)
        return False

    return sum(cpu for pid, cpu in used.items() if below(pid))


def main() -> None:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--events", type=int, default=512)
    p.add_argument("--chunk", type=int, default=32, help="events per Ray task")
    p.add_argument("--repeat", type=int, default=2, help="runs per engine, the best kept")
    p.add_argument("--json", action="store_true")
    args = p.parse_args()

    import ray

    from hislo.sims.truck.config import TruckConfig
    from hislo.sims.truck.engine import RayEngine, SerialEngine, use_engine
    from hislo.sims.truck.model import Truck
    from hislo.sims.truck.surrogate import exact_metrics, state_variants

    truck = Truck(TruckConfig(strut_model="hydropneumatic"))
    rng = np.random.default_rng(0)
    n = args.events
    states = truck.strut_model.state(rng.uniform(0.4, 1.0, n), rng.uniform(0.0, 0.1, n))
    variants = state_variants(truck, states)
    rows: dict[str, dict[str, float]] = {}
    results = {}

    def timed(name: str, engine: object, chunk: int) -> None:
        """Best of ``--repeat`` runs (the machine is shared: the least disturbed run)."""
        for _ in range(args.repeat):
            load = _load()
            c0, t0 = _cpu_s(), time.perf_counter()
            with use_engine(engine):  # type: ignore[arg-type]
                results[name] = exact_metrics(truck, variants, chunk)
            wall = time.perf_counter() - t0
            cpu = _cpu_s() - c0
            if name not in rows or wall < rows[name]["wall_s"]:
                rows[name] = {
                    "wall_s": wall,
                    "ms_per_event": 1e3 * wall / n,
                    "cpu_ms_per_event": 1e3 * cpu / n,
                    "load_before": load,
                }

    exact_metrics(truck, variants[: args.chunk], args.chunk)  # first-touch costs out of the clock
    timed("serial, 1 thread", SerialEngine(nthread=1), args.chunk)
    timed("serial, default threads", SerialEngine(), 512)
    for cpus in (1, 2):
        name = f"ray, {cpus} worker{'s' if cpus > 1 else ''}"
        t0 = time.perf_counter()
        ray.init(num_cpus=cpus, include_dashboard=False, log_to_driver=False)
        # Every worker builds its truck (and imports MuJoCo) once, before the clock starts.
        with use_engine(RayEngine(chunk=1)):
            exact_metrics(truck, variants[: 2 * cpus], 1)
        warmup = time.perf_counter() - t0
        timed(name, RayEngine(chunk=args.chunk), 512)
        rows[name]["warmup_s"] = warmup
        ray.shutdown()
    ref = results["serial, 1 thread"]
    same = {k: all(v[m].tobytes() == ref[m].tobytes() for m in ref) for k, v in results.items()}
    s1 = rows["serial, 1 thread"]["ms_per_event"]
    r1 = rows["ray, 1 worker"]["ms_per_event"]
    r2 = rows["ray, 2 workers"]["ms_per_event"]
    summary = {
        "events": n,
        "chunk": args.chunk,
        "rows": rows,
        "identical_to_serial": same,
        "ray_overhead_per_event": r1 / s1 - 1.0,
        "ray_cpu_overhead_per_event": rows["ray, 1 worker"]["cpu_ms_per_event"]
        / rows["serial, 1 thread"]["cpu_ms_per_event"]
        - 1.0,
        "speedup_2_vs_1_worker": r1 / r2,
        "speedup_2_workers_vs_serial_default": rows["serial, default threads"]["ms_per_event"] / r2,
        "load_after": _load(),
    }
    if args.json:
        print(json.dumps(summary, indent=1))
        return
    print(f"{n} events, {args.chunk} per Ray task and serial 1-thread chunk, best of {args.repeat}")
    print(
        f"{'engine':<26} {'wall s':>8} {'ms/event':>9} {'CPU ms/event':>13} {'warm-up s':>10}"
        "  load before  same"
    )
    for name, r in rows.items():
        w = f"{r['warmup_s']:.1f}" if "warmup_s" in r else ""
        print(
            f"{name:<26} {r['wall_s']:8.2f} {r['ms_per_event']:9.2f} "
            f"{r['cpu_ms_per_event']:13.2f} {w:>10}  {r['load_before']}  {same[name]}"
        )
    overhead = summary["ray_overhead_per_event"]
    print(f"Ray overhead per event (1 worker vs serial 1 thread), wall: {overhead:+.1%}")
    cpu_overhead = summary["ray_cpu_overhead_per_event"]
    print(f"  in CPU time (raylet, GCS, workers and driver counted): {cpu_overhead:+.1%}")
    print(f"speed-up 2 workers vs 1: {summary['speedup_2_vs_1_worker']:.2f}x")
    print(f"load after: {summary['load_after']}")


if __name__ == "__main__":
    main()
