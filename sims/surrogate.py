"""A response table of the seat metrics over the strut state, built from exact runs.

- ``linear`` struts with the one-to-one mapping: the state is the truck's PI, and every metric is
  a cubic spline through exact runs at Chebyshev points of ``[pi_min, 1]``.
- ``hydropneumatic`` struts: the state is (nitrogen fraction, oil lost, orifice wear), all four
  struts alike, on a cubic regular grid.

:meth:`SeatSurrogate.validate` measures the largest relative error against exact runs at random
states; the build keeps that figure, and the tests hold it to a bound.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np
from scipy.interpolate import CubicSpline, RegularGridInterpolator

from hislo.sims.strut_models import StrutCondition
from hislo.sims.struts import one_to_one
from hislo.sims.truck import Truck

# The smooth metrics. Peaks are left out: a sampled maximum jumps between samples as the state
# moves, so no smooth table holds it to 0.05 % (a 33-node spline misses it by 0.09 %).
METRICS: tuple[str, ...] = ("rms_vertical", "rms_fore_aft", "aw_z", "aw_x", "vdv_z")
CONDITION_AXES: tuple[str, ...] = ("gas_mass_fraction", "oil_loss_m3", "orifice_wear")
# Inside these ranges no strut reaches its end stop during the event; beyond them the response
# has kinks (stop contact) that a cubic table cannot follow: run the exact model there.
CONDITION_RANGES: dict[str, tuple[float, float]] = {
    "gas_mass_fraction": (0.5, 1.0),
    "oil_loss_m3": (0.0, 0.002),
    "orifice_wear": (0.0, 0.5),
}


def _exact(truck: Truck, variants: list, chunk: int = 256) -> dict[str, np.ndarray]:
    out: dict[str, list[float]] = {m: [] for m in METRICS}
    for start in range(0, len(variants), chunk):
        response = truck.simulate(variants[start : start + chunk])
        for i in range(response.accel.shape[0]):
            metrics = response.metrics(i, truck.config.load.window_s)
            for m in METRICS:
                out[m].append(metrics[m])
    return {m: np.array(v) for m, v in out.items()}


def pi_variants(pi: np.ndarray) -> list:
    """Linear strut parameters for truck-level PI values."""
    return [one_to_one(np.array([p])) for p in np.asarray(pi).ravel()]


def condition_variants(states: np.ndarray) -> list:
    """Hydro-pneumatic conditions, all struts alike, from rows (gas, oil, wear)."""
    return [
        StrutCondition(np.full(4, g), np.full(4, o), np.full(4, w))
        for g, o, w in np.atleast_2d(states)
    ]


@dataclass
class SeatSurrogate:
    """Seat metrics as smooth functions of the strut state."""

    strut_model: str
    axes: tuple[np.ndarray, ...]
    values: dict[str, np.ndarray]
    max_rel_error: float | None = None
    _interp: dict[str, object] = field(default_factory=dict, repr=False)

    @classmethod
    def build(
        cls,
        truck: Truck,
        n_points: int = 25,
        pi_min: float = 0.3,
        grid: tuple[int, int, int] = (11, 5, 7),
    ) -> SeatSurrogate:
        """Run the exact model at the table's nodes.

        :param truck: the truck (its strut model picks the table's state).
        :param n_points: PI nodes (linear struts).
        :param pi_min: lowest PI in the table.
        :param grid: nodes per condition axis (hydro-pneumatic struts).
        """
        if truck.config.strut_model == "linear":
            k = np.arange(n_points)
            nodes = np.sort(pi_min + (1 - pi_min) * (1 - np.cos(np.pi * k / (n_points - 1))) / 2)
            return cls("linear", (nodes,), _exact(truck, pi_variants(nodes)))
        axes = tuple(
            np.linspace(*CONDITION_RANGES[a], n) for a, n in zip(CONDITION_AXES, grid, strict=True)
        )
        mesh = np.stack(np.meshgrid(*axes, indexing="ij"), axis=-1).reshape(-1, 3)
        flat = _exact(truck, condition_variants(mesh))
        return cls("hydropneumatic", axes, {m: v.reshape(grid) for m, v in flat.items()})

    def _interpolator(self, metric: str) -> object:
        if metric not in self._interp:
            if self.strut_model == "linear":
                self._interp[metric] = CubicSpline(self.axes[0], self.values[metric])
            else:
                self._interp[metric] = RegularGridInterpolator(
                    self.axes, self.values[metric], method="cubic"
                )
        return self._interp[metric]

    def __call__(self, states: np.ndarray) -> dict[str, np.ndarray]:
        """Metrics at states: PI values (linear) or rows (gas, oil, wear) (hydro-pneumatic)."""
        s = np.asarray(states, dtype=np.float64)
        lo = np.array([a[0] for a in self.axes])
        hi = np.array([a[-1] for a in self.axes])
        pts = s.reshape(-1, 1) if self.strut_model == "linear" else np.atleast_2d(s)
        if np.any(pts < lo - 1e-12) or np.any(pts > hi + 1e-12):
            raise ValueError(
                f"state outside the table ({lo} .. {hi}); rebuild it wider or run the exact model"
            )
        out = {}
        for m in self.values:
            f = self._interpolator(m)
            out[m] = np.asarray(f(pts[:, 0] if self.strut_model == "linear" else pts))  # type: ignore[operator]
        return out

    def validate(self, truck: Truck, n_states: int = 200, seed: int = 0) -> float:
        """Largest relative error over all metrics at random states, against exact runs."""
        rng = np.random.default_rng(seed)
        if self.strut_model == "linear":
            states = rng.uniform(self.axes[0][0], self.axes[0][-1], n_states)
            exact = _exact(truck, pi_variants(states))
        else:
            states = np.column_stack([rng.uniform(a[0], a[-1], n_states) for a in self.axes])
            exact = _exact(truck, condition_variants(states))
        approx = self(states)
        self.max_rel_error = float(max(np.max(np.abs(approx[m] / exact[m] - 1)) for m in exact))
        return self.max_rel_error
