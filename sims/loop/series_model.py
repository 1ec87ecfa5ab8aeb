"""The series loop's model: data, structures, simulation and fits.

Two declared models (``kind``):

- ``"forward"``: a linear mass-spring-damper driven by the input, in discrete time, a difference
  equation of order ``n`` (the exact discretisation of ``m y'' + d y' + k y = u`` has ``n = 2``;
  a circuit or a sampled band-limited input may need more):

      y[k] = a1 y[k-1] + ... + an y[k-n] + b0 u[k] + ... + bn u[k-n] + c

  Its errors are **free-run simulation** errors (from the first ``n`` measured outputs of a part).
- ``"inverse"``: the force from the measured motion (an inverse dynamic model, IDIM): the input
  column is the position q (m), the output the force, ``F = M q'' + Fv q' + off``, with q' and q''
  from zero-phase low-pass filtered central differences. Its errors are prediction errors.

A model is extended by :class:`TermEffect` s, each adding regressor terms (the library is in
:mod:`.series_effects`).
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass, field
from itertools import pairwise
from typing import Any, Literal

import numpy as np

OE_SAMPLES = 15_000
"""Output-error fits use at most this many samples of a part (the simulation is sequential)."""
OE_MAX_NFEV = 200
"""Evaluation budget of one output-error start (converged fits stop after 5 to 30)."""
CONVERGED_RTOL = 1e-3
"""Two starts agree when their final costs differ by less than this fraction."""
INVERSE_CUTOFF_FRACTION = 0.1
"""Low-pass cut-off of the inverse model's derivatives as a fraction of the sampling rate
(100 Hz at 1 kHz, as the EMPS publishers filter)."""

INVERSE_PARALLEL_DECIMATION = 10
"""Parallel filtering of the inverse model (as IDIM does): the force and every regressor
column, ``sign(q')`` included, pass the same low-pass, the anti-aliasing filter of a
decimation by this factor (``scipy.signal.decimate``'s Chebyshev I, order 8, at 0.8 / 10 of
Nyquist: 40 Hz at 1 kHz), zero-phase. A term that is nonlinear in the motion is filtered after
the nonlinearity, so model and measured force see the same band; rows stay at full rate."""

ModelKind = Literal["forward", "inverse"]


@dataclass
class Series:
    """Input, output and covariates as float arrays of equal length.

    :param segments: start indices of separately recorded parts (e.g. ``--test-data``): filters
        and simulations never cross a segment boundary.
    """

    u: np.ndarray
    y: np.ndarray
    covariates: dict[str, np.ndarray]
    fs_hz: float
    input_name: str = "u"
    output_name: str = "y"
    segments: tuple[int, ...] = (0,)


# A term maps the state signals to one regressor column. Forward: (y[k-1], y[k-2], u[k-1],
# u[k-2], covariates at k-1); inverse: (q, q', q'', F unused = 0, covariates at k).
Term = Callable[[Any, Any, Any, Any, dict[str, Any]], Any]


@dataclass
class TermEffect:
    """An effect that extends the model by extra regressor terms.

    :param name: the effect's name in the report.
    :param terms: the extra terms, by parameter name.
    :param penalty: added to its BIC change before ranking (the generic search's handicap).
    """

    name: str
    terms: dict[str, Term]
    penalty: float = 0.0

    @property
    def parameters(self) -> tuple[str, ...]:
        """The parameters it adds: one coefficient per term."""
        return tuple(self.terms)


@dataclass
class Structure:
    """Which terms a model has: its kind, the linear order, the effects added."""

    kind: ModelKind
    order: int
    effects: tuple[TermEffect, ...] = ()

    def linear_names(self) -> list[str]:
        """The linear part's parameter names."""
        if self.kind == "inverse":
            return ["M", "Fv", "off"]
        n = self.order
        return [f"a{i}" for i in range(1, n + 1)] + [f"b{j}" for j in range(n + 1)] + ["c"]

    def names(self) -> list[str]:
        """Every parameter name, linear part first."""
        return self.linear_names() + [p for e in self.effects for p in e.terms]

    def with_effect(self, effect: TermEffect) -> Structure:
        """This structure with one more effect."""
        return Structure(self.kind, self.order, (*self.effects, effect))

    def with_order(self, order: int) -> Structure:
        """This structure at another linear order."""
        return Structure(self.kind, order, self.effects)

    @property
    def seed(self) -> int:
        """Measured samples a free-run simulation starts from (none for the inverse model)."""
        return 0 if self.kind == "inverse" else max(self.order, 2)


@dataclass
class FittedModel:
    """A structure with its parameters fitted on one part, and how the fit converged."""

    structure: Structure
    theta: np.ndarray
    stderr: np.ndarray | None = None
    convergence: dict[str, Any] = field(default_factory=dict)

    @property
    def effects(self) -> tuple[TermEffect, ...]:
        """The effects added to the declared model."""
        return self.structure.effects

    @property
    def params(self) -> dict[str, float]:
        """Parameter values by name."""
        return {k: float(v) for k, v in zip(self.structure.names(), self.theta, strict=True)}

    def simulate(self, series: Series, start: int, stop: int) -> np.ndarray:
        """The model's output over ``[start, stop)``: a free-run simulation seeded by the first
        measured outputs of the window (forward), or the predicted force (inverse); NaN
        everywhere when the simulation diverges."""
        s = self.structure
        if s.kind == "inverse":
            signals = inverse_signals(series)
            idx = np.arange(start, stop)
            return design(s, series, idx, signals) @ self.theta
        return simulate_forward(s, self.theta, series, start, stop)


def simulate_forward(
    structure: Structure, theta: np.ndarray, series: Series, start: int, stop: int
) -> np.ndarray:
    """Free-run simulation of a forward structure over ``[start, stop)``.

    Plain Python floats in the sample loop: for one trajectory they are several times faster
    than numpy's per-call overhead on scalars.

    :param structure: a forward structure.
    :param theta: its parameters.
    :param series: the data (inputs, covariates, and the measured outputs that seed the run).
    :param start: first sample of the window; the first ``structure.seed`` outputs are measured.
    :param stop: end of the window.
    :return: the simulated output, NaN everywhere when the simulation diverges.
    """
    n, m = structure.order, structure.seed
    a = [float(t) for t in theta[:n]]
    exo = np.full(stop - start, float(theta[2 * n + 1]))
    for j in range(n + 1):  # every input lag lies inside the window: nothing from before it
        exo[m:] += theta[n + j] * series.u[start + m - j : stop - j]
    funcs = [f for e in structure.effects for f in e.terms.values()]
    coef = [float(t) for t in theta[2 * n + 2 :]]
    u = series.u[start:stop].tolist()
    cov = {k: v[start:stop].tolist() for k, v in series.covariates.items()}
    out = series.y[start : start + m].astype(np.float64).tolist()
    exo_l = exo.tolist()
    bound = 1e3 * (float(np.max(np.abs(series.y))) + 1e-12)
    empty: dict[str, Any] = {}
    for i in range(m, stop - start):
        value = exo_l[i]
        for lag in range(n):
            value += a[lag] * out[i - 1 - lag]
        if funcs:
            c_i = {k: v[i - 1] for k, v in cov.items()} if cov else empty
            y1, y2, u1, u2 = out[i - 1], out[i - 2], u[i - 1], u[i - 2]
            for th, f in zip(coef, funcs, strict=True):
                value += th * float(f(y1, y2, u1, u2, c_i))
        if not abs(value) < bound:  # diverged (or NaN): an unstable model, not a number
            return np.full(stop - start, np.nan)
        out.append(value)
    return np.asarray(out)


def inverse_signals(series: Series) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    """Position, velocity and acceleration, zero-phase low-pass filtered per segment
    (Butterworth, 4th order, at :data:`INVERSE_CUTOFF_FRACTION` of fs; central differences),
    and the force through the parallel filter (:func:`parallel_filter`)."""
    from scipy.signal import butter, filtfilt

    b, a = butter(4, 2 * INVERSE_CUTOFF_FRACTION)
    q, v, acc = (np.empty(len(series.y)) for _ in range(3))
    bounds = [*series.segments, len(series.y)]
    dt = 1.0 / series.fs_hz
    for lo, hi in pairwise(bounds):
        qf = filtfilt(b, a, series.u[lo:hi])
        q[lo:hi] = qf
        v[lo:hi] = np.gradient(qf, dt)
        acc[lo:hi] = np.gradient(v[lo:hi], dt)
    return q, v, acc, parallel_filter(series.y, series)


def parallel_filter(column: np.ndarray, series: Series) -> np.ndarray:
    """``column`` through :data:`INVERSE_PARALLEL_DECIMATION`'s anti-aliasing low-pass,
    zero-phase, per segment of ``series``."""
    from scipy.signal import cheby1, filtfilt

    b, a = cheby1(8, 0.05, 0.8 / INVERSE_PARALLEL_DECIMATION)
    out = np.empty(len(column))
    for lo, hi in pairwise([*series.segments, len(column)]):
        out[lo:hi] = filtfilt(b, a, column[lo:hi])
    return out


def _inverse_columns(
    structure: Structure, series: Series, signals: tuple[np.ndarray, ...], extra: list[Any]
) -> np.ndarray:
    """Regressor columns of the inverse model over the whole series, parallel filtered:
    ``M``, ``Fv`` and offset, then ``extra`` terms of the motion state."""
    full = np.arange(len(series.y))
    _, v, acc, _ = signals
    args = term_state(structure, series, full, signals)
    cols = [acc, v, np.ones(len(full))] + [np.broadcast_to(f(*args), full.shape) for f in extra]
    return np.column_stack([parallel_filter(np.asarray(c, float), series) for c in cols])


def term_state(
    structure: Structure, series: Series, idx: np.ndarray, signals: tuple[np.ndarray, ...] | None
) -> tuple[Any, ...]:
    """The arguments of a :data:`Term` at samples ``idx``.

    :param signals: the inverse model's :func:`inverse_signals` (None for a forward model).
    """
    if structure.kind == "inverse":
        assert signals is not None
        q, v, acc, _ = signals
        return (
            q[idx],
            v[idx],
            acc[idx],
            np.zeros(len(idx)),
            {k: x[idx] for k, x in series.covariates.items()},
        )
    return (
        series.y[idx - 1],
        series.y[idx - 2],
        series.u[idx - 1],
        series.u[idx - 2],
        {k: x[idx - 1] for k, x in series.covariates.items()},
    )


def design(
    structure: Structure,
    series: Series,
    idx: np.ndarray,
    signals: tuple[np.ndarray, ...] | None = None,
) -> np.ndarray:
    """The regressor matrix of the equation-error (one-step) fit at samples ``idx``."""
    if structure.kind == "inverse":
        assert signals is not None
        terms = [f for e in structure.effects for f in e.terms.values()]
        return _inverse_columns(structure, series, signals, terms)[idx]
    n = structure.order
    cols = [series.y[idx - i] for i in range(1, n + 1)]
    cols += [series.u[idx - j] for j in range(n + 1)] + [np.ones(len(idx))]
    args = term_state(structure, series, idx, signals)
    cols += [
        np.broadcast_to(f(*args), (len(idx),)) for e in structure.effects for f in e.terms.values()
    ]
    return np.column_stack(cols)


def target(
    structure: Structure, series: Series, idx: np.ndarray, signals: tuple[np.ndarray, ...] | None
) -> np.ndarray:
    """What the model predicts at samples ``idx``: the output, or the filtered force (inverse)."""
    return signals[3][idx] if structure.kind == "inverse" and signals is not None else series.y[idx]


def fit_rows(structure: Structure, part: slice) -> np.ndarray:
    """Samples of a part an equation-error fit can use (the first ``seed`` start the lags)."""
    return np.arange((part.start or 0) + structure.seed, part.stop)


def ols(phi: np.ndarray, y: np.ndarray) -> tuple[np.ndarray, np.ndarray, float]:
    """Ordinary least squares of ``y`` on ``phi``: coefficients, standard errors, RSS."""
    theta, *_ = np.linalg.lstsq(phi, y, rcond=None)
    resid = y - phi @ theta
    rss = float(resid @ resid)
    dof = max(len(y) - phi.shape[1], 1)
    cov = np.linalg.pinv(phi.T @ phi) * rss / dof
    return theta, np.sqrt(np.maximum(np.diag(cov), 0.0)), rss


class SeriesFitter:
    """Fits structures on parts of one series (the inverse model's filtered signals once)."""

    def __init__(self, series: Series, kind: ModelKind) -> None:
        self.series = series
        self.kind = kind
        self.signals = inverse_signals(series) if kind == "inverse" else None

    def equation_error(
        self, structure: Structure, part: slice
    ) -> tuple[np.ndarray, np.ndarray, float, int]:
        """One-step least squares on a part: parameters, standard errors, RSS, samples."""
        idx = fit_rows(structure, part)
        phi = design(structure, self.series, idx, self.signals)
        theta, se, rss = ols(phi, target(structure, self.series, idx, self.signals))
        return theta, se, rss, len(idx)

    def residual(self, model: FittedModel, part: slice) -> np.ndarray:
        """The equation-error residual of ``model`` at ``fit_rows(model.structure, part)``."""
        s = model.structure
        idx = fit_rows(s, part)
        return target(s, self.series, idx, self.signals) - (
            design(s, self.series, idx, self.signals) @ model.theta
        )

    def output(self, model: FittedModel, part: slice) -> np.ndarray:
        """The model's output on a part (free run or prediction); NaN when it diverges."""
        return model.simulate(self.series, part.start or 0, part.stop)

    def errors(self, model: FittedModel, part: slice) -> np.ndarray | None:
        """Measured minus model output on a part (after the seed samples); None if unstable."""
        start = (part.start or 0) + model.structure.seed
        out = self.output(model, part)[model.structure.seed :]
        y = target(model.structure, self.series, np.arange(start, part.stop), self.signals)
        err = y - out
        return err if np.all(np.isfinite(err)) else None

    def fit(self, structure: Structure, part: slice, prior: FittedModel | None) -> FittedModel:
        """The structure fitted on a part to convergence, with the convergence stated.

        Inverse: least squares (convex: the unique optimum). Forward: least squares on the
        free-run error over the first :data:`OE_SAMPLES` samples of the part, from the
        equation-error solution and from ``prior``'s optimum with the new terms at zero (or
        the equation-error solution perturbed by 5 % when there is no prior); the best is kept.
        """
        from scipy.optimize import least_squares

        theta_ee, se, _, _ = self.equation_error(structure, part)
        if structure.kind == "inverse":
            return FittedModel(
                structure, theta_ee, se, {"method": "least squares (convex)", "converged": True}
            )
        start = part.start or 0
        oe_part = slice(start, min(part.stop, start + OE_SAMPLES))
        seed = structure.seed
        measured = self.series.y[oe_part][seed:]
        penalty = 10.0 * float(np.std(measured))

        def residual(theta: np.ndarray) -> np.ndarray:
            out = simulate_forward(structure, theta, self.series, oe_part.start, oe_part.stop)
            r = measured - out[seed:]
            return np.where(np.isfinite(r), r, penalty)  # a diverging trial is a bad fit

        starts = [theta_ee, _prior_start(structure, prior, theta_ee)]
        runs = []
        for x0 in starts:
            sol = least_squares(residual, x0, x_scale="jac", max_nfev=OE_MAX_NFEV)
            runs.append(sol)
        best = min(runs, key=lambda s: s.cost)
        agree = sum(
            abs(s.cost - best.cost) <= CONVERGED_RTOL * max(best.cost, 1e-300) for s in runs
        )
        dof = max(len(measured) - len(best.x), 1)
        cov = np.linalg.pinv(best.jac.T @ best.jac) * (2 * best.cost / dof)
        convergence = {
            "method": "output-error least squares (free-run simulation)",
            "starts": len(runs),
            "starts_agreeing": int(agree),
            "costs": [float(s.cost) for s in runs],
            "evaluations": [int(s.nfev) for s in runs],
            "converged": bool(best.status > 0 and agree >= 2),
        }
        return FittedModel(structure, best.x, np.sqrt(np.maximum(np.diag(cov), 0.0)), convergence)


def _prior_start(
    structure: Structure, prior: FittedModel | None, theta_ee: np.ndarray
) -> np.ndarray:
    """A second start: the prior's parameters mapped onto this structure (new terms at 0)."""
    if prior is None:
        rng = np.random.default_rng(0)
        return theta_ee * (1.0 + 0.05 * rng.standard_normal(len(theta_ee)))
    values = prior.params
    names = structure.names()
    return np.array([values.get(k, 0.0) for k in names])
