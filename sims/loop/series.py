"""Closed loop on a measured input/output series: fit, diagnose, trace, add, report.

Two declared models (``model=``):

- ``"forward"`` (default): a linear mass-spring-damper driven by the input, in discrete time,
  a difference equation of order ``n`` (the exact discretisation of ``m y'' + d y' + k y = u``
  has ``n = 2``; a circuit or a sampled band-limited input may need more):

      y[k] = a1 y[k-1] + ... + an y[k-n] + b0 u[k] + ... + bn u[k-n] + c

  Errors are **free-run simulation** errors (from the first ``n`` measured outputs of a part).
  The order starts at 2 and grows while the validation part supports it.
- ``"inverse"``: the force from the measured motion (an inverse dynamic model, IDIM): the input
  column is the position q (m), the output the force, ``F = M q'' + Fv q' + off``, with q' and q''
  from zero-phase low-pass filtered central differences. Errors are prediction errors.

Candidate effects (extra terms; forward ``v = y[k-1] - y[k-2]``, inverse ``v = q'``):

- ``cubic_stiffness``: ``y[k-1]^3`` (a hardening spring); inverse: ``q^3``;
- ``quadratic_damping``: ``v |v|`` (orifice damping);
- ``coulomb_friction``: ``tanh(v / v0)`` (dry friction, smoothed; v0 a tenth of the fit part's
  velocity scale);
- ``bump_stop``: ``max(0, y - s_hi)^3`` and ``min(0, y - s_lo)^3`` (the fit part's 5th / 95th
  percentiles); forward only;
- ``temperature_stiffness`` / ``payload_stiffness``: ``x[k-1] y[k-1]`` for a column named like
  a temperature or a load (forward only);
- ``generic``: a sparse regression (PySINDy's STLSQ) over polynomial terms of the state, the
  input and every other column, naming the terms (with a BIC handicap).

How an effect is admitted (all on the fit part; the test part only gives the reported error):
the fit part is split in time into an estimation part (first 75 %) and a validation part (last
25 %, :data:`.criteria.VALIDATION_FRACTION`). Every model is fitted on the estimation part to
convergence from two starts (the equation-error least squares, and the current model's own
optimum with the new terms at zero, so an extension can only do better than the converged
current fit), and the convergence is reported. BIC of the equation-error fit **ranks** the
candidates (and drops those below ``SERIES_BIC_MARGIN``); a candidate is **admitted** only when
its error on the validation part is lower than the current model's by a block t-test at
the Bonferroni level of :func:`.criteria.per_test_alpha` over every order step, candidate and
round. A candidate whose free-run simulation diverges there is rejected as unstable. The model
tested is the one validated (fitted on the estimation part): nothing is refitted after the choice.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass, field
from itertools import pairwise
from typing import TYPE_CHECKING, Any, ClassVar, Literal

import numpy as np

from hislo.sims.loop.common import diagnostic_row
from hislo.sims.loop.criteria import (
    SERIES_BIC_MARGIN,
    SERIES_DIAGNOSTIC_ALPHA,
    SERIES_GENERIC_PENALTY,
    VALIDATION_FRACTION,
    bic,
    per_test_alpha,
    validation_gain_p,
)
from hislo.sims.loop.effects import PAYLOAD_COLUMN, TEMPERATURE_COLUMN, Extension, effect_entry
from hislo.sims.loop.report import LoopResult

if TYPE_CHECKING:
    from matplotlib.figure import Figure

MAX_EFFECTS = 3
"""At most this many effects (rounds) are added."""
DECLARED_ORDER = 2
"""The mass-spring-damper's order, where the order search starts."""
MAX_ORDER = 6
"""The highest order of the linear part the validation part may ask for."""
OE_SAMPLES = 15_000
"""Output-error fits use at most this many samples of a part (the simulation is sequential)."""
OE_MAX_NFEV = 200
"""Evaluation budget of one output-error start (converged fits stop after 5 to 30)."""
CONVERGED_RTOL = 1e-3
"""Two starts agree when their final costs differ by less than this fraction."""
INVERSE_CUTOFF_FRACTION = 0.1
"""Low-pass cut-off of the inverse model's derivatives as a fraction of the sampling rate
(100 Hz at 1 kHz, as the EMPS publishers filter)."""

INVERSE_V0_FRACTION = 0.001
"""The inverse model's Coulomb term ``tanh(v / v0)`` takes v0 as this fraction of the fit
part's velocity spread: measured velocities are smooth (filtered), so a nearly sharp sign
function is identifiable (on EMPS the validation part's error is 4.10 % at 0.001, 4.33 % at
0.01); the forward model keeps a tenth (its velocity is simulated)."""

INVERSE_PARALLEL_DECIMATION = 10
"""Parallel filtering of the inverse model (as IDIM does): the force and every regressor
column, ``sign(q')`` included, pass the same low-pass, the anti-aliasing filter of a
decimation by this factor (``scipy.signal.decimate``'s Chebyshev I, order 8, at 0.8 / 10 of
Nyquist: 40 Hz at 1 kHz), zero-phase. A term that is nonlinear in the motion is filtered after
the nonlinearity, so model and measured force see the same band; rows stay at full rate."""

INVERSE_BORDER = 50
"""Samples left out at each end of every part of the inverse model, where the zero-phase
filters and the central differences see the record's ends."""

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


def _covariate_stiffness(column: str) -> Term:
    """A stiffness term modulated by a covariate: ``x[k-1] y[k-1]``."""
    return lambda y1, y2, u1, u2, c: c[column] * y1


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
            signals = _inverse_signals(series)
            idx = np.arange(start, stop)
            return _design(s, series, idx, signals) @ self.theta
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


def _inverse_signals(series: Series) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    """Position, velocity and acceleration, zero-phase low-pass filtered per segment
    (Butterworth, 4th order, at :data:`INVERSE_CUTOFF_FRACTION` of fs; central differences),
    and the force through the parallel filter (:func:`_parallel_filter`)."""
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
    return q, v, acc, _parallel_filter(series.y, series)


def _parallel_filter(column: np.ndarray, series: Series) -> np.ndarray:
    """``column`` through :data:`INVERSE_PARALLEL_DECIMATION`'s anti-aliasing low-pass,
    zero-phase, per segment."""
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
    state = _state(structure, series, full, signals)
    cols = [acc, v, np.ones(len(full))] + [np.broadcast_to(f(*state), full.shape) for f in extra]
    return np.column_stack([_parallel_filter(np.asarray(c, float), series) for c in cols])


def _state(
    structure: Structure, series: Series, idx: np.ndarray, signals: tuple[np.ndarray, ...] | None
) -> tuple[Any, ...]:
    """The arguments of a term at samples ``idx``."""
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


def _design(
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
    state = _state(structure, series, idx, signals)
    cols += [
        np.broadcast_to(f(*state), (len(idx),)) for e in structure.effects for f in e.terms.values()
    ]
    return np.column_stack(cols)


def _target(
    structure: Structure, series: Series, idx: np.ndarray, signals: tuple[np.ndarray, ...] | None
) -> np.ndarray:
    return signals[3][idx] if structure.kind == "inverse" and signals is not None else series.y[idx]


def _rows(structure: Structure, part: slice) -> np.ndarray:
    """Samples of a part an equation-error fit can use (the first ``seed`` start the lags)."""
    return np.arange((part.start or 0) + structure.seed, part.stop)


def _ls(phi: np.ndarray, target: np.ndarray) -> tuple[np.ndarray, np.ndarray, float]:
    theta, *_ = np.linalg.lstsq(phi, target, rcond=None)
    resid = target - phi @ theta
    rss = float(resid @ resid)
    dof = max(len(target) - phi.shape[1], 1)
    cov = np.linalg.pinv(phi.T @ phi) * rss / dof
    return theta, np.sqrt(np.maximum(np.diag(cov), 0.0)), rss


class SeriesFitter:
    """Fits structures on parts of one series (the inverse model's filtered signals once)."""

    def __init__(self, series: Series, kind: ModelKind) -> None:
        self.series = series
        self.kind = kind
        self.signals = _inverse_signals(series) if kind == "inverse" else None

    def equation_error(
        self, structure: Structure, part: slice
    ) -> tuple[np.ndarray, np.ndarray, float, int]:
        """One-step least squares on a part: parameters, standard errors, RSS, samples."""
        idx = _rows(structure, part)
        phi = _design(structure, self.series, idx, self.signals)
        theta, se, rss = _ls(phi, _target(structure, self.series, idx, self.signals))
        return theta, se, rss, len(idx)

    def output(self, model: FittedModel, part: slice) -> np.ndarray:
        """The model's output on a part (free run or prediction); NaN when it diverges."""
        return model.simulate(self.series, part.start or 0, part.stop)

    def errors(self, model: FittedModel, part: slice) -> np.ndarray | None:
        """Measured minus model output on a part (after the seed samples); None if unstable."""
        start = (part.start or 0) + model.structure.seed
        out = self.output(model, part)[model.structure.seed :]
        target = _target(model.structure, self.series, np.arange(start, part.stop), self.signals)
        err = target - out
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
        target = self.series.y[oe_part][seed:]
        penalty = 10.0 * float(np.std(target))

        def residual(theta: np.ndarray) -> np.ndarray:
            out = simulate_forward(structure, theta, self.series, oe_part.start, oe_part.stop)
            r = target - out[seed:]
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
        dof = max(len(target) - len(best.x), 1)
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


def named_effects(series: Series, fit: slice, kind: ModelKind = "forward") -> list[TermEffect]:
    """The named effect library for this series (covariate effects only where a column fits)."""
    if kind == "inverse":
        _, v, _, _ = _inverse_signals(series)
        v0 = INVERSE_V0_FRACTION * (float(np.std(v[fit])) or 1.0)
        return [
            TermEffect("coulomb_friction", {"Fc": lambda q, v, a, _, c: np.tanh(v / v0)}),
            TermEffect("quadratic_damping", {"c2": lambda q, v, a, _, c: v * np.abs(v)}),
            TermEffect("position_stiffness", {"k": lambda q, v, a, _, c: q}),
            TermEffect("cubic_stiffness", {"k3": lambda q, v, a, _, c: q**3}),
        ]
    y_fit = series.y[fit]
    v_scale = float(np.std(np.diff(y_fit))) or 1.0
    lo, hi = (float(x) for x in np.percentile(y_fit, [5, 95]))
    effects = [
        TermEffect("cubic_stiffness", {"k3": lambda y1, y2, u1, u2, c: y1**3}),
        TermEffect("quadratic_damping", {"c2": lambda y1, y2, u1, u2, c: (y1 - y2) * abs(y1 - y2)}),
        TermEffect(
            "coulomb_friction",
            {"f_c": lambda y1, y2, u1, u2, c: np.tanh((y1 - y2) / (0.1 * v_scale))},
        ),
        TermEffect(
            "bump_stop",
            {
                "k_stop_hi": lambda y1, y2, u1, u2, c: np.maximum(0.0, y1 - hi) ** 3,
                "k_stop_lo": lambda y1, y2, u1, u2, c: np.minimum(0.0, y1 - lo) ** 3,
            },
        ),
    ]
    for name in series.covariates:
        if TEMPERATURE_COLUMN.search(name):
            effects.append(
                TermEffect(
                    f"temperature_stiffness[{name}]", {f"k_T[{name}]": _covariate_stiffness(name)}
                )
            )
        if PAYLOAD_COLUMN.search(name):
            effects.append(
                TermEffect(
                    f"payload_stiffness[{name}]", {f"k_W[{name}]": _covariate_stiffness(name)}
                )
            )
    return effects


def generic_effect(
    fitter: SeriesFitter, structure: Structure, part: slice, residual: np.ndarray
) -> TermEffect | None:
    """Sparse regression (PySINDy STLSQ) of the residual on polynomial terms of the state.

    Columns are standardised with the part's own spread (the estimation part: nothing from the
    validation or test part shapes the search).

    :param fitter: the series and its signals.
    :param structure: the current structure (its kind decides the state variables).
    :param part: the part the residual is on.
    :param residual: the current model's equation-error residual at ``_rows(structure, part)``.
    :return: the terms found as an effect named after them (with the generic handicap), or None
        when no term survives the threshold.
    """
    import pysindy as ps

    series = fitter.series
    idx = _rows(structure, part)
    inverse = structure.kind == "inverse"
    # Inverse: the candidate columns pass the parallel filter, as the model's own columns do.
    rows = np.arange(len(series.y)) if inverse else idx
    x1, x2, x3, _, cov = _state(structure, series, rows, fitter.signals)
    if inverse:
        base = {"q": x1, "v": x2, "a": x3, **cov}
        skip_cube = "q"
    else:
        base = {
            "y[n-1]": x1,
            "v": x1 - x2,
            "u[n-1]": x3,
            **{f"{k}[n-1]": v for k, v in cov.items()},
        }
        skip_cube = "y[n-1]"
    names = list(base)
    cols, labels = [], []
    for i, a in enumerate(names):
        for b in names[i:]:
            cols.append(base[a] * base[b])
            labels.append(f"{a}*{b}")
        if a != skip_cube:  # the cube of the displacement is the named cubic stiffness
            cols.append(base[a] ** 3)
            labels.append(f"{a}^3")
    if inverse:
        cols = [_parallel_filter(c, series)[idx] for c in cols]
    theta = np.column_stack(cols)
    scale = theta.std(axis=0)
    scale[scale == 0] = 1.0
    opt = ps.STLSQ(threshold=0.05, alpha=1e-3)
    opt.fit(theta / scale, residual / (float(np.std(residual)) or 1.0))
    chosen = np.flatnonzero(np.abs(np.asarray(opt.coef_).ravel()) > 0)
    if not len(chosen):
        return None
    terms = {f"g[{labels[j]}]": _generic_term(labels[j], structure.kind) for j in chosen}
    return TermEffect(
        "generic: " + " + ".join(labels[j] for j in chosen), terms, penalty=SERIES_GENERIC_PENALTY
    )


def _generic_term(label: str, kind: ModelKind) -> Term:
    def column(name: str, x1: Any, x2: Any, x3: Any, c: dict[str, Any]) -> Any:
        if kind == "inverse":
            return {"q": x1, "v": x2, "a": x3}[name] if name in ("q", "v", "a") else c[name]
        if name == "y[n-1]":
            return x1
        if name == "v":
            return x1 - x2
        if name == "u[n-1]":
            return x3
        return c[name[: -len("[n-1]")]]

    if label.endswith("^3"):
        base = label[:-2]
        return lambda x1, x2, x3, x4, c: column(base, x1, x2, x3, c) ** 3
    a, b = label.split("*")
    return lambda x1, x2, x3, x4, c: column(a, x1, x2, x3, c) * column(b, x1, x2, x3, c)


def diagnose(
    fitter: SeriesFitter, part: slice, model: FittedModel, effects: list[TermEffect]
) -> list[dict[str, Any]]:
    """Residual tests of the equation-error residual on a part: whiteness, input correlation,
    RESET, correlation with each named effect's feature."""
    from scipy import stats
    from statsmodels.stats.diagnostic import acorr_ljungbox

    s = model.structure
    idx = _rows(s, part)
    phi = _design(s, fitter.series, idx, fitter.signals)
    pred = phi @ model.theta
    resid = _target(s, fitter.series, idx, fitter.signals) - pred
    out: list[dict[str, Any]] = []
    lb = acorr_ljungbox(resid, lags=[20], return_df=True)
    out.append(
        _row("ljung_box_lag20", float(lb["lb_stat"].iloc[0]), float(lb["lb_pvalue"].iloc[0]))
    )
    state = _state(s, fitter.series, idx, fitter.signals)
    u1 = state[2]
    r = float(np.corrcoef(resid, u1)[0, 1]) if np.std(u1) > 0 else 0.0
    out.append(_row("residual_input_xcorr_lag1", r, _corr_p(r, len(resid))))
    # RESET: do powers of the prediction explain the residual beyond the regressors?
    aug = np.column_stack([phi, pred**2, pred**3])
    _, _, rss_aug = _ls(aug, resid + pred)
    rss = float(resid @ resid)
    df1, df2 = 2, max(len(resid) - aug.shape[1], 1)
    f_stat = ((rss - rss_aug) / df1) / (rss_aug / df2) if rss_aug > 0 else 0.0
    out.append(_row("reset_f", float(f_stat), float(stats.f.sf(f_stat, df1, df2))))
    for effect in effects:
        feature = np.broadcast_to(next(iter(effect.terms.values()))(*state), (len(idx),))
        if np.std(feature) == 0:
            continue
        r = float(np.corrcoef(resid, feature)[0, 1])
        out.append(_row(f"corr_residual_{effect.name}", r, _corr_p(r, len(resid))))
    return out


def _corr_p(r: float, n: int) -> float:
    from scipy import stats

    if abs(r) >= 1:
        return 0.0
    t = r * np.sqrt((n - 2) / (1 - r * r))
    return float(2 * stats.t.sf(abs(t), n - 2))


def _row(test: str, statistic: float, p: float) -> dict[str, Any]:
    return diagnostic_row(test, statistic, p, alpha=SERIES_DIAGNOSTIC_ALPHA)


def structure_left(diagnostics: list[dict[str, Any]]) -> bool:
    """Whether the residual still shows structure: RESET or an effect-feature correlation."""
    return any(
        d["verdict"] == "structure"
        for d in diagnostics
        if d["test"] == "reset_f" or d["test"].startswith("corr_residual_")
    )


def errors(
    fitter: SeriesFitter, model: FittedModel, part: slice, windows: tuple[slice, ...] = ()
) -> dict[str, Any]:
    """RMSE, NRMSE (RMSE / std of the measured output) and relative error (||e|| / ||y||) on
    a part, and on windows of it (relative to its start) read from the same run over the whole
    part; every error None, with ``stable`` false, when the free-run simulation diverges."""
    err = fitter.errors(model, part)
    seed = model.structure.seed
    start = (part.start or 0) + seed
    target = _target(model.structure, fitter.series, np.arange(start, part.stop), fitter.signals)
    out: dict[str, Any] = {**_error_stats(err, target), "stable": err is not None}
    if windows:
        out["windows"] = [
            {
                "window": f"{w.start}:{w.stop}",
                **_error_stats(
                    None if err is None else err[max(w.start - seed, 0) : w.stop - seed],
                    target[max(w.start - seed, 0) : w.stop - seed],
                ),
            }
            for w in windows
        ]
    return out


def _error_stats(err: np.ndarray | None, target: np.ndarray) -> dict[str, float | None]:
    if err is None or not len(err):
        return {"rmse": None, "nrmse": None, "relative_error": None}
    rmse = float(np.sqrt(np.mean(err**2)))
    std, norm = float(np.std(target)), float(np.sqrt(np.mean(target**2)))
    return {
        "rmse": rmse,
        "nrmse": rmse / std if std > 0 else None,
        "relative_error": rmse / norm if norm > 0 else None,
    }


@dataclass
class SeriesContext:
    """What a series candidate is weighed against: the fitter, the estimation and validation
    parts, the current converged fit, its validation errors, and the test level."""

    fitter: SeriesFitter
    estimation: slice
    validation: slice
    model: FittedModel
    val_errors: np.ndarray
    alpha: float

    def delta_bic(self, structure: Structure, penalty: float = 0.0) -> float:
        """BIC change of the equation-error fit on the estimation part, plus ``penalty``."""
        f, est = self.fitter, self.estimation
        _, _, rss_now, n_now = f.equation_error(self.model.structure, est)
        theta, _, rss, n = f.equation_error(structure, est)
        # on the same number of samples: a higher order starts a few samples later
        now = bic(rss_now * n / n_now, n, len(self.model.theta))
        return bic(rss, n, len(theta)) - now + penalty

    def weigh(
        self, structure: Structure, name: str, penalty: float = 0.0
    ) -> Extension[FittedModel]:
        """Rank by BIC (equation error, estimation part); admit by the validation test.

        :param structure: the candidate's structure (the current one extended).
        :param name: the candidate's name in the report.
        :param penalty: added to the BIC change (the generic handicap).
        """
        f, est = self.fitter, self.estimation
        delta_bic = self.delta_bic(structure, penalty)
        new = [p for p in structure.names() if p not in self.model.structure.names()]
        ext = Extension(name, tuple(new), self.model, delta_bic, False, "", {})
        if not delta_bic < -SERIES_BIC_MARGIN:
            ext.evidence = f"BIC {delta_bic:+.1f} (equation error): not ranked"
            return ext
        fitted = f.fit(structure, est, self.model)
        ext.model, ext.values = fitted, {p: fitted.params[p] for p in new}
        err = f.errors(fitted, self.validation)
        if err is None:
            ext.evidence = (
                f"BIC {delta_bic:+.1f}; free-run simulation unstable on the validation part"
            )
            return ext
        now = _nrmse(self.val_errors, f, self.validation, fitted)
        cand = _nrmse(err, f, self.validation, fitted)
        n_common = min(len(err), len(self.val_errors))
        p = validation_gain_p(self.val_errors[-n_common:], err[-n_common:])
        ext.admitted = p < self.alpha
        ext.evidence = (
            f"BIC {delta_bic:+.1f} on the estimation part (equation error); validation NRMSE "
            f"{now:.2%} -> {cand:.2%}, block t-test p = {p:.2g} (level {self.alpha:.2g})"
        )
        return ext


def _nrmse(err: np.ndarray, fitter: SeriesFitter, part: slice, model: FittedModel) -> float:
    idx = np.arange(part.stop - len(err), part.stop)
    std = float(np.std(_target(model.structure, fitter.series, idx, fitter.signals))) or 1.0
    return float(np.sqrt(np.mean(err**2))) / std


def _candidate_row(ext: Extension[FittedModel]) -> dict[str, Any]:
    return {
        "name": ext.name,
        "delta_bic": ext.delta_bic,
        "admitted": ext.admitted,
        "evidence": ext.evidence,
    }


@dataclass
class SeriesLoopResult(LoopResult):
    """The loop on a series: the report, and the declared and final models for the figure."""

    series: Series
    fit: slice
    declared: FittedModel
    final: FittedModel
    kind: ClassVar[str] = "series"

    def figure(self) -> Figure:
        """Residual on the fit part, declared model and with the effects."""
        from hislo.sims.loop.report import residual_figure

        return residual_figure(self.series, self.fit, self.declared, self.final)


def split_fit(fit: slice) -> tuple[slice, slice]:
    """The fit part's estimation part (first 75 %) and validation part (last 25 %)."""
    start = fit.start or 0
    cut = start + int(round((1 - VALIDATION_FRACTION) * (fit.stop - start)))
    return slice(start, cut), slice(cut, fit.stop)


def run_series_loop(
    series: Series,
    fit: slice,
    test: slice,
    model: ModelKind = "forward",
    windows: tuple[slice, ...] = (),
) -> SeriesLoopResult:
    """The whole loop on a series (see the module docstring).

    :param series: input, output and covariates.
    :param fit: the part every choice is made on (split into estimation and validation).
    :param test: the part the errors are reported on.
    :param model: ``"forward"`` (free-run simulation) or ``"inverse"`` (force from motion).
    :param windows: parts of the test part (sample indices from its start) whose errors are
        reported too, read from the run over the whole test part.
    :return: the report and the declared and final models.
    """
    if model == "inverse":  # the filters' and the differences' edges stay out of every part
        n = len(series.y)
        fit, test = (
            slice(
                (p.start or 0) + INVERSE_BORDER, (n if p.stop is None else p.stop) - INVERSE_BORDER
            )
            for p in (fit, test)
        )
    fitter = SeriesFitter(series, model)
    est, val = split_fit(fit)
    named = named_effects(series, est, model)
    order_steps = MAX_ORDER - DECLARED_ORDER if model == "forward" else 0
    alpha = per_test_alpha(order_steps + (len(named) + 1) * MAX_EFFECTS, 1)
    declared_structure = Structure(model, DECLARED_ORDER)
    current = fitter.fit(declared_structure, est, None)
    val_err = fitter.errors(current, val)
    if val_err is None:
        raise ValueError(
            "the declared linear model's free-run simulation diverges on the validation part; "
            "the fit part does not determine a stable linear model"
        )
    history: list[dict[str, Any]] = []
    # The linear part's order: one more while the validation part supports it.
    while current.structure.order < DECLARED_ORDER + order_steps:
        context = SeriesContext(fitter, est, val, current, val_err, alpha)
        step = context.weigh(
            current.structure.with_order(current.structure.order + 1),
            f"linear_order_{current.structure.order + 1}",
        )
        history.append(_candidate_row(step))
        step_err = fitter.errors(step.model, val) if step.admitted else None
        if step_err is None:
            break
        current, val_err = step.model, step_err
    linear = declared = current
    before = errors(fitter, declared, test, windows)
    diagnostics = diagnose(fitter, est, linear, named)
    added: list[dict[str, Any]] = []
    for _ in range(MAX_EFFECTS):
        if not structure_left(diagnose(fitter, est, current, named)):
            break
        context = SeriesContext(fitter, est, val, current, val_err, alpha)
        candidates: list[tuple[Structure, str, float]] = [
            (current.structure.with_effect(e), e.name, 0.0)
            for e in named
            if all(x.name != e.name for x in current.effects)
        ]
        if not any(x.name.startswith("generic") for x in current.effects):
            idx = _rows(current.structure, est)
            resid = _target(current.structure, series, idx, fitter.signals) - (
                _design(current.structure, series, idx, fitter.signals) @ current.theta
            )
            found = generic_effect(fitter, current.structure, est, resid)
            if found is not None:
                candidates.append((current.structure.with_effect(found), found.name, found.penalty))
        # BIC ranks (cheap: equation error); the validation test runs in that order and the
        # first candidate it admits is added.
        ranked = sorted(candidates, key=lambda c: context.delta_bic(c[0], c[2]))
        chosen = None
        for s, name, pen in ranked:
            ext = context.weigh(s, name, pen)
            history.append(_candidate_row(ext))
            if ext.admitted:
                chosen = ext
                break
        if chosen is None:
            break
        current = chosen.model
        new_err = fitter.errors(current, val)
        assert new_err is not None  # admitted candidates were stable on the validation part
        val_err = new_err
        added.append({"name": chosen.name, "evidence": chosen.evidence})
    final = current
    after = errors(fitter, final, test, windows)
    entries = []
    for e, effect in zip(added, final.effects, strict=True):
        se = final.stderr if final.stderr is not None else np.zeros(len(final.theta))
        names = final.structure.names()
        params = {p: final.params[p] for p in effect.terms}
        ci = {
            p: [
                params[p] - 1.96 * float(se[names.index(p)]),
                params[p] + 1.96 * float(se[names.index(p)]),
            ]
            for p in effect.terms
        }
        entries.append(effect_entry(e["name"], e["evidence"], params, ci))
    final_diag = diagnose(fitter, fit, final, named)
    report = {
        "declared_model": (
            f"linear mass-spring-damper, difference equation of order {linear.structure.order} "
            "(order 2 declared, higher orders only where the validation part supports them)"
            if model == "forward"
            else "inverse dynamic model F = M q'' + Fv q' + off (force from the measured motion)"
        ),
        "model": model,
        "n_fit": int(fit.stop - (fit.start or 0)),
        "n_estimation": int(est.stop - est.start),
        "n_validation": int(val.stop - val.start),
        "n_test": int(test.stop - (test.start or 0)),
        "selection": {
            "rule": "BIC ranks; admitted when the validation error falls (block t-test of "
            "log MSE ratios), "
            f"Bonferroni over {order_steps} order steps and {len(named) + 1} candidates x "
            f"{MAX_EFFECTS} rounds: per-test level {alpha:.3g} (family-wise 0.05)",
            "candidates": history,
        },
        "linear_order": linear.structure.order,
        "before": {**before, "params": declared.params, "convergence": declared.convergence},
        "diagnostics": diagnostics,
        "effects_added": entries,
        "after": {**after, "params": final.params, "convergence": final.convergence},
        "diagnostics_after": final_diag,
        "residual_structure_left": structure_left(final_diag),
    }
    return SeriesLoopResult(report, series, fit, declared, final)
