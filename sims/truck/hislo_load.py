"""The HISLO load: the force that shovel passes put on the bed, as a function of time.

A pass of mass ``m`` leaves the dipper over ``T`` seconds and falls ``h`` metres. While it lands,
the bed carries the weight of what has landed, ``g m(t)``, plus the momentum flux of the stream,
``(m / T) sqrt(2 g h)``. That is the source's "three-step" force: the impact switches on, the
landed weight ramps up, the impact switches off, leaving the pass's weight. Steps are smoothed
with the cubic STEP function of ADAMS (the source's simulator) over ``step_s``.

The truck model carries the mass of every simulated pass from the start; the part not yet landed
is held up by the shovel, so the force returned here is the downward force on the bed *minus*
the weight of material still in the air (negative before a pass lands).
"""

from __future__ import annotations

import numpy as np

from hislo.sims.truck.config import HisloLoad

G_M_S2 = 9.81


def adams_step(t: np.ndarray, t0: float, t1: float) -> np.ndarray:
    """ADAMS ``STEP(t, t0, 0, t1, 1)``: 0 before ``t0``, 1 after ``t1``, cubic in between."""
    x = np.clip((np.asarray(t, dtype=np.float64) - t0) / (t1 - t0), 0.0, 1.0)
    return x * x * (3.0 - 2.0 * x)


def pass_starts_s(load: HisloLoad, duration_s: float) -> np.ndarray:
    """Start times of the passes that begin within ``duration_s``."""
    starts = np.arange(load.n_passes) * load.pass_spacing_s
    return starts[starts < duration_s]


def simulated_payload_kg(load: HisloLoad, duration_s: float) -> float:
    """Payload mass the model carries: the initial load plus every pass that starts in time."""
    return load.initial_payload_kg + load.pass_mass_kg * len(pass_starts_s(load, duration_s))


def bed_force_n(load: HisloLoad, t_s: np.ndarray, duration_s: float) -> np.ndarray:
    """Net downward force on the bed at the landing point (N), see the module docstring."""
    t = np.asarray(t_s, dtype=np.float64)
    rate = load.pass_mass_kg / load.dump_duration_s
    impact = rate * np.sqrt(2.0 * G_M_S2 * load.drop_height_m)
    force = np.zeros_like(t)
    for t0 in pass_starts_s(load, duration_s):
        t_end = t0 + load.dump_duration_s
        landed = np.clip((t - t0) / load.dump_duration_s, 0.0, 1.0) * load.pass_mass_kg
        stream = adams_step(t, t0, t0 + load.step_s) - adams_step(t, t_end, t_end + load.step_s)
        # Weight still held by the shovel (negative) plus the stream's impact.
        force += -G_M_S2 * (load.pass_mass_kg - landed) + impact * stream
    return force
