"""A response table of the seat metrics over the strut state, built from exact runs.

- ``linear`` struts with the one-to-one mapping: the state is the truck's PI, and every metric is
  a cubic spline through exact runs at Chebyshev points of ``[pi_min, 1]``.
- ``hydropneumatic`` struts: the state is (nitrogen fraction, oil lost, orifice wear), all four
  struts alike, on a cubic regular grid.

:meth:`SeatSurrogate.validate` measures the largest relative error against exact runs at random
states; the build keeps that figure, and the tests hold it to a bound.
"""

from __future__ import annotations

import hashlib
import os
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np
from scipy.interpolate import CubicSpline, RegularGridInterpolator

from hislo.sims.struts.hydropneumatic import StrutCondition
from hislo.sims.struts.linear import one_to_one
from hislo.sims.truck.model import Truck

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
    parts = []
    for start in range(0, len(variants), chunk):
        response = truck.simulate(variants[start : start + chunk])
        parts.append(response.all_metrics(truck.config.load.window_s))
    return {m: np.concatenate([p[m] for p in parts]) for m in METRICS}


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

    def _interpolator(self) -> object:
        # One interpolator over all metrics stacked on a last axis: one call per evaluation.
        if "all" not in self._interp:
            stacked = np.stack([self.values[m] for m in self.values], axis=-1)
            if self.strut_model == "linear":
                self._interp["all"] = CubicSpline(self.axes[0], stacked, axis=0)
            else:
                self._interp["all"] = RegularGridInterpolator(self.axes, stacked, method="cubic")
        return self._interp["all"]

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
        f = self._interpolator()
        out = np.asarray(f(pts[:, 0] if self.strut_model == "linear" else pts))  # type: ignore[operator]
        return {m: out[:, i] for i, m in enumerate(self.values)}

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


def cache_dir() -> Path:
    """Where built surrogates are kept: ``$HISLO_CACHE_DIR`` or ``~/.cache/hislo-gym``."""
    return Path(os.environ.get("HISLO_CACHE_DIR", Path.home() / ".cache" / "hislo-gym"))


_MEMORY: dict[str, SeatSurrogate] = {}


def cached_surrogate(truck: Truck) -> SeatSurrogate:
    """The default surrogate of ``truck``, built once per truck configuration.

    Kept in memory and on disk (keyed by a hash of the configuration and this module's table
    layout), so many environments, in many processes, build it once.
    """
    key = hashlib.sha256(
        (truck.config.model_dump_json() + repr(METRICS) + repr(CONDITION_RANGES)).encode()
    ).hexdigest()[:16]
    if key in _MEMORY:
        return _MEMORY[key]
    path = cache_dir() / f"surrogate-{truck.config.strut_model}-{key}.npz"
    table: SeatSurrogate | None = None
    if path.exists():
        try:
            with np.load(path) as data:
                axes = tuple(data[f"axis{i}"] for i in range(int(data["n_axes"])))
                values = {m: data[f"value_{m}"] for m in METRICS}
            table = SeatSurrogate(truck.config.strut_model, axes, values)
        except (OSError, KeyError, ValueError):
            table = None  # a damaged cache file is rebuilt
    if table is None:
        table = SeatSurrogate.build(truck)
        arrays = {f"axis{i}": a for i, a in enumerate(table.axes)}
        arrays |= {f"value_{m}": v for m, v in table.values.items()}
        try:
            path.parent.mkdir(parents=True, exist_ok=True)
            from hislo.sims.io import atomic_write

            def _save(tmp: str) -> None:
                with open(tmp, "wb") as fh:
                    np.savez(fh, n_axes=np.array(len(table.axes)), **arrays)  # type: ignore[arg-type]

            atomic_write(path, _save)
        except OSError:
            pass  # no writable cache: keep it in memory only
    _MEMORY[key] = table
    return table
