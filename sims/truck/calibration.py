"""Calibrate what the source does not give so a brand-new truck scores like the source's.

Targets (chapter 7): seat vertical RMS 3.29 m/s^2 over the 10 s after the pass, 3.56 m/s^2 over
the first 7 s (Figure 7.3), fore-aft RMS 0.304 m/s^2 over 10 s. Free parameters, each inside a
stated plausible range: the dump duration of the pass (the source calls its load an "impulse"
and does not give its duration), the cab's pitch mount stiffness and damping (they carry the
fore-aft motion), and the seat suspension's damping. The strut values are the source's and are
never touched: calibration must not force the ageing trend. It is done with the source's struts,
the ``linear`` strut model at Table 6.1 (:data:`CALIBRATION_STRUT_MODEL`), whatever the default
strut model is.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from scipy import optimize

from hislo.sims.truck.config import TruckConfig
from hislo.sims.truck.model import Truck

CALIBRATION_STRUT_MODEL = "linear"
"""The strut model of :func:`calibrate`'s default truck: the source's k and c (Table 6.1)."""
TARGETS: dict[str, float] = {
    "rms_vertical_10s": 3.29,
    "rms_vertical_7s": 3.56,
    "rms_fore_aft_10s": 0.304,
}
# The 7-s value weighs less: it is read off a figure, the 10-s values are tabled.
WEIGHTS: dict[str, float] = {
    "rms_vertical_10s": 1.0,
    "rms_vertical_7s": 0.3,
    "rms_fore_aft_10s": 1.0,
}
# name: (where it lives, lower bound, upper bound, searched on a log scale)
FREE: dict[str, tuple[str, float, float, bool]] = {
    "dump_duration_s": ("load", 0.1, 3.0, True),
    "landing_x_m": ("load", -3.5, 1.0, False),
    "k_pitch_n_m_per_rad": ("cab", 2e5, 1e8, True),
    "c_pitch_n_m_s_per_rad": ("cab", 1e3, 1e6, True),
    "k_seat_n_per_m": ("cab", 5e3, 2e5, True),
    "c_seat_n_s_per_m": ("cab", 100.0, 5e3, True),
}


def with_values(config: TruckConfig, values: dict[str, float]) -> TruckConfig:
    """A copy of ``config`` with the free parameters set."""
    load = {k: v for k, v in values.items() if FREE[k][0] == "load"}
    cab = {k: v for k, v in values.items() if FREE[k][0] == "cab"}
    return config.model_copy(
        update={
            "load": config.load.model_copy(update=load),
            "cab": config.cab.model_copy(update=cab),
        }
    )


def new_truck_scores(config: TruckConfig) -> dict[str, float]:
    """The three target quantities for a new truck under ``config`` (new struts of its strut
    model: Table 6.1's for ``linear``)."""
    truck = Truck(config)
    response = truck.simulate([truck.strut_model.new_variant()])
    m10 = response.metrics(0, 10.0)  # raises for a config the model cannot step
    m7 = response.metrics(0, 7.0)
    return {
        "rms_vertical_10s": m10["rms_vertical"],
        "rms_vertical_7s": m7["rms_vertical"],
        "rms_fore_aft_10s": m10["rms_fore_aft"],
    }


@dataclass
class Calibration:
    """Fitted values, the scores they give and the relative residuals."""

    values: dict[str, float]
    scores: dict[str, float]
    residual: dict[str, float]


def calibrate(config: TruckConfig | None = None, max_evaluations: int = 60) -> Calibration:
    """Least squares on the weighted relative errors of the targets (log-scaled parameters),
    starting from ``config``'s values (default: the built-in truck with
    :data:`CALIBRATION_STRUT_MODEL` struts)."""
    base = config or TruckConfig(strut_model=CALIBRATION_STRUT_MODEL)
    names = list(FREE)
    is_log = np.array([FREE[n][3] for n in names])

    def to_x(v: np.ndarray) -> np.ndarray:
        return np.where(is_log, np.log(np.abs(v)), v)

    def from_x(x: np.ndarray) -> np.ndarray:
        return np.where(is_log, np.exp(x), x)

    lower = to_x(np.array([FREE[n][1] for n in names]))
    upper = to_x(np.array([FREE[n][2] for n in names]))
    start = to_x(
        np.array(
            [np.clip(getattr(getattr(base, FREE[n][0]), n), FREE[n][1], FREE[n][2]) for n in names]
        )
    )

    def residual(x: np.ndarray) -> np.ndarray:
        scores = new_truck_scores(with_values(base, dict(zip(names, from_x(x), strict=True))))
        return np.array([WEIGHTS[k] * (scores[k] / v - 1.0) for k, v in TARGETS.items()])

    sol = optimize.least_squares(
        residual, start, bounds=(lower, upper), diff_step=1e-2, max_nfev=max_evaluations
    )
    values = {n: float(v) for n, v in zip(names, from_x(sol.x), strict=True)}
    scores = new_truck_scores(with_values(base, values))
    return Calibration(
        values=values, scores=scores, residual={k: scores[k] / v - 1.0 for k, v in TARGETS.items()}
    )
