"""A response table of the seat metrics over the strut state, built from exact runs.

The state is the truck's strut model's (:meth:`~hislo.sims.struts.base.StrutModel.state`):
one axis (``linear``: the PI, a cubic spline through Chebyshev nodes) or several
(``hydropneumatic``: nitrogen fraction, oil lost, orifice wear on a cubic regular grid). The
nodes are the model's (:meth:`~hislo.sims.struts.base.StrutModel.table_nodes`).

:meth:`SeatSurrogate.validate` measures the largest relative error against exact runs at random
states; the build keeps that figure, and the tests hold it to a bound.
"""

from __future__ import annotations

import hashlib
import os
from collections.abc import Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from hislo.sims.struts import get_strut_model
from hislo.sims.truck.config import TruckConfig
from hislo.sims.truck.model import MODEL_XML, Truck
from hislo.sims.truck.tensor_spline import TensorSpline

# The smooth metrics. Peaks are left out: a sampled maximum jumps between samples as the state
# moves, so no smooth table holds it to 0.05 % (a 33-node spline misses it by 0.09 %).
METRICS: tuple[str, ...] = ("rms_vertical", "rms_fore_aft", "aw_z", "aw_x", "vdv_z")


def exact_metrics(
    truck: Truck, variants: Sequence[Any], chunk: int = 256, progress: bool = False
) -> dict[str, np.ndarray]:
    """The :data:`METRICS` of one exact HISLO event per strut variant, in batches of ``chunk``,
    on the engine in force (:func:`~hislo.sims.truck.engine.use_engine`; serial by default).

    :param progress: a progress bar over the events, with an ETA (shown on a terminal only).
    """
    from tqdm import tqdm

    from hislo.sims.truck.engine import current_engine

    engine = current_engine()
    with tqdm(
        desc=f"exact HISLO runs ({engine.name})", unit="event", disable=None if progress else True
    ) as bar:
        return engine.run(truck, variants, chunk, METRICS, bar)


def state_variants(truck: Truck, states: np.ndarray) -> list[Any]:
    """One strut variant (all four struts alike) per state row of the truck's strut model."""
    n_axes = len(truck.strut_model.state_axes)
    rows = np.asarray(states, dtype=np.float64).reshape(-1, n_axes)
    return [truck.strut_model.variant(row) for row in rows]


def exact_at_states(truck: Truck, states: np.ndarray) -> dict[str, np.ndarray]:
    """The :data:`METRICS` of exact runs at state rows (what the table approximates)."""
    return exact_metrics(truck, state_variants(truck, states))


@dataclass
class SeatSurrogate:
    """Seat metrics as smooth functions of the strut state.

    :param strut_model: name of the strut model whose state the table spans.
    :param axes: nodes per state axis.
    :param values: per metric, the exact values on the node grid.
    """

    strut_model: str
    axes: tuple[np.ndarray, ...]
    values: dict[str, np.ndarray]
    max_rel_error: float | None = None
    _interp: dict[str, TensorSpline] = field(default_factory=dict, repr=False)

    @classmethod
    def build(cls, truck: Truck, axes: tuple[np.ndarray, ...] | None = None) -> SeatSurrogate:
        """Run the exact model at the table's nodes.

        :param truck: the truck (its strut model picks the table's state).
        :param axes: nodes per state axis (default: the strut model's
            :meth:`~hislo.sims.struts.base.StrutModel.table_nodes`).
        """
        nodes = axes if axes is not None else truck.strut_model.table_nodes()
        grid = tuple(len(a) for a in nodes)
        mesh = np.stack(np.meshgrid(*nodes, indexing="ij"), axis=-1).reshape(-1, len(nodes))
        flat = exact_at_states(truck, mesh)
        return cls(truck.config.strut_model, nodes, {m: v.reshape(grid) for m, v in flat.items()})

    def __post_init__(self) -> None:
        self.lower = np.array([a[0] for a in self.axes])
        """Lowest node per axis."""
        self.upper = np.array([a[-1] for a in self.axes])
        """Highest node per axis."""

    def clip(self, states: np.ndarray) -> np.ndarray:
        """States moved onto the table's edge where they lie beyond it (a strut far past its
        failure floor is scored as the table's worst)."""
        s = np.asarray(states, dtype=np.float64).reshape(-1, len(self.axes))
        return np.clip(s, self.lower, self.upper)

    @property
    def spline(self) -> TensorSpline:
        """The tensor-product cubic spline through the table (all metrics stacked last)."""
        if "spline" not in self._interp:
            stacked = np.stack([self.values[m] for m in self.values], axis=-1)
            self._interp["spline"] = TensorSpline.interpolate(self.axes, stacked)
        return self._interp["spline"]

    def _check(self, pts: np.ndarray, axes: slice = slice(None)) -> None:
        """Refuse points off the table: ``pts[..., j]`` on state axis ``axes[j]``."""
        lo, hi = self.lower[axes], self.upper[axes]
        if np.any(pts < lo - 1e-12) or np.any(pts > hi + 1e-12):
            raise ValueError(
                f"state outside the table ({lo} .. {hi}); rebuild it wider or run the exact model"
            )

    def __call__(self, states: np.ndarray) -> dict[str, np.ndarray]:
        """Metrics at state rows (one value per row for a one-axis table)."""
        pts = np.asarray(states, dtype=np.float64).reshape(-1, len(self.axes))
        self._check(pts)
        out = self.spline(pts)
        return {m: out[:, i] for i, m in enumerate(self.values)}

    def spline_of(self, metrics: tuple[str, ...] | None = None) -> TensorSpline:
        """The spline of some metrics only, in the order given (default: all, :attr:`values`
        order); each metric's values are the same as in the spline of all."""
        if metrics is None:
            return self.spline
        key = "spline:" + ",".join(metrics)
        if key not in self._interp:
            names = list(self.values)
            self._interp[key] = self.spline.select([names.index(m) for m in metrics])
        return self._interp[key]

    def line(self, fixed: np.ndarray, metrics: tuple[str, ...] | None = None) -> np.ndarray:
        """Spline coefficients along the first state axis, the others fixed per row (see
        :meth:`~hislo.sims.truck.tensor_spline.TensorSpline.line`), of ``metrics`` (default
        all)."""
        fixed = np.asarray(fixed, dtype=np.float64)
        self._check(fixed, slice(1, None))
        return self.spline_of(metrics).line(fixed)

    def on_line(
        self, line: np.ndarray, first_axis: np.ndarray, metrics: tuple[str, ...] | None = None
    ) -> np.ndarray:
        """Metrics ``(N, H, len(metrics))`` at first-axis values ``(N, H)`` on lines from
        :meth:`line` of the same ``metrics`` (default all, in :attr:`values` order)."""
        x = np.asarray(first_axis, dtype=np.float64)
        self._check(x[..., None], slice(0, 1))
        return self.spline_of(metrics).on_line(line, x)

    def validate(self, truck: Truck, n_states: int = 200, seed: int = 0) -> float:
        """Largest relative error over all metrics at random states, against exact runs."""
        rng = np.random.default_rng(seed)
        states = np.column_stack([rng.uniform(a[0], a[-1], n_states) for a in self.axes])
        exact = exact_at_states(truck, states)
        approx = self(states)
        self.max_rel_error = float(max(np.max(np.abs(approx[m] / exact[m] - 1)) for m in exact))
        return self.max_rel_error


def cache_dir() -> Path:
    """Where built surrogates are kept: ``$HISLO_CACHE_DIR`` or ``~/.cache/hislo-gym``."""
    return Path(os.environ.get("HISLO_CACHE_DIR", Path.home() / ".cache" / "hislo-gym"))


_MEMORY: dict[str, SeatSurrogate] = {}
TABLE_LAYOUT_VERSION = 3
"""Bump when the way a table is built changes (what the nodes mean, how metrics are computed)."""


def table_key(config: TruckConfig) -> str:
    """A hash of everything that changes the default table of a truck: its configuration, the
    model XML, the strut model's nodes, the metrics, this module's layout version, and the
    versions of hislo-gym and MuJoCo."""
    from importlib.metadata import PackageNotFoundError, version

    h = hashlib.sha256()
    for package in ("hislo-gym", "mujoco"):
        try:
            h.update(f"{package}=={version(package)}".encode())
        except PackageNotFoundError:  # running from a source tree that is not installed
            h.update(f"{package}==?".encode())
    h.update(config.model_dump_json().encode())
    h.update(MODEL_XML.read_bytes())
    for axis in get_strut_model(config.strut_model).table_nodes():
        h.update(np.ascontiguousarray(axis, dtype=np.float64).tobytes())
    h.update(repr((METRICS, TABLE_LAYOUT_VERSION)).encode())
    return h.hexdigest()[:16]


def forget_cached_tables() -> None:
    """Drop the tables kept in memory (the next :func:`cached_surrogate` reads the disk)."""
    _MEMORY.clear()


CHECK_NODES = 3
"""Nodes of a cached table re-simulated when it is loaded (first, middle and last)."""


def _agrees_with_exact(truck: Truck, table: SeatSurrogate, rtol: float = 1e-9) -> bool:
    """Whether a loaded table holds, at a few of its nodes, what the exact model gives now
    (the spline passes through its nodes, so they must agree to rounding)."""
    mesh = np.stack(np.meshgrid(*table.axes, indexing="ij"), axis=-1).reshape(-1, len(table.axes))
    picks = np.unique(np.linspace(0, len(mesh) - 1, CHECK_NODES).round().astype(int))
    exact = exact_at_states(truck, mesh[picks])
    return all(
        np.allclose(table.values[m].reshape(-1)[picks], exact[m], rtol=rtol, atol=0.0)
        for m in METRICS
    )


def cached_surrogate(truck: Truck | TruckConfig) -> SeatSurrogate:
    """The default surrogate of a truck, built once per truck configuration.

    Kept in memory and on disk (keyed by a hash of the configuration and this module's table
    layout), so many environments, in many processes, build it once.

    :param truck: the truck, or its configuration: then the MuJoCo truck is built only when the
        table is not in memory yet (to check the file on disk against it, or to build the
        table), so the environments after the first in a process skip its 0.1-0.2 s build.
    """
    key = table_key(truck if isinstance(truck, TruckConfig) else truck.config)
    if key in _MEMORY:
        return _MEMORY[key]
    if isinstance(truck, TruckConfig):
        truck = Truck(truck)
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
        if table is not None and not _agrees_with_exact(truck, table):
            table = None  # stale (a change the key does not see): rebuilt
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
