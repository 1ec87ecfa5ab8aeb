"""Closed loop on a table of HISLO runs: seat RMS measured against strut settings.

Declared model: the MuJoCo truck with ``linear`` struts at each run's values, **calibrated** on
the fit rows: a level factor and three stated parameters of the truck, as log factors on this
truck's values (:data:`CALIBRATION`): tyre stiffness (all four corners), cab-mount damping
(heave, pitch, roll) and seat damping. A user's runs come from another truck; the calibration
absorbs what differs before any residual is read, and its fit error is reported.

**Speed.** Every simulation is one batched ``mujoco.rollout`` (:meth:`Truck.simulate` with an
``edit`` per run). The calibration and the strut effects are fitted on a **response surface**:
log seat RMS, quadratic in the three calibration factors and the common log factors of the strut
rates and dampings (linear in any other direction the table's struts span), from one batch of
exact runs around the current calibration (a trust region: the surface is rebuilt around the
fitted calibration when it reaches the edge). The surface's error is measured (held-out design
runs, and the final predictions against exact runs) and reported. Every error in ``before`` and
``after`` comes from exact runs.

Candidate effects (:func:`candidate_effects`), each fitted with the calibration on the
estimation rows. Every covariate is tried on the strut **stiffness** and on the strut
**damping**:

- ``temperature_stiffness[col]`` / ``temperature_damping[col]``: rates scale as ``(T_ref/T)^g``
  (P0 V0 = m R T: warm gas is soft, g = 1; warm oil is thin); Celsius below 150;
- ``payload_stiffness[col]`` / ``payload_damping[col]``: ``(W/W_ref)^g`` (eq 3.19);
- ``covariate_stiffness[col]`` / ``covariate_damping[col]``: ``exp(g z)`` with ``z`` the column
  standardised on the fit rows (any other column, the age too);
- ``other_component_ageing[col]``: the cab-mount and seat damping fall as ``exp(-g age)``
  (something other than the struts ageing), simulated exactly per age group;
- ``generic``: tried only when no named effect is admitted: a sparse regression (PySINDy) of the
  residual on each column (and its square) times the surface's sensitivity to the strut
  stiffness and to the damping, so the terms it keeps act on either; refitted through the
  surface.

**Selection.** The test rows are whole groups of the grouping column (``age_y``, when it has
at least three values shared by several rows), else a seeded 25 %. The fit rows are cut the
same way into estimation and validation rows. BIC on the estimation rows ranks the candidates;
the first that lowers it by more than :data:`.criteria.RUNS_BIC_MARGIN` **and** whose validation
error falls (:func:`.criteria.validation_gain_p`, one run a block: runs are separate events) at
the Bonferroni level of :func:`.criteria.per_test_alpha` over every candidate is added, then
refitted with the calibration on all fit rows. The report also gives the error of the same
procedure on a random-row split (``splits``), read from the surface.
"""

from __future__ import annotations

import itertools
from dataclasses import dataclass, field
from typing import TYPE_CHECKING, Any, ClassVar

import numpy as np
from scipy import optimize, stats
from scipy.stats import qmc

from hislo.sims.loop.common import diagnostic_row, sparse_terms
from hislo.sims.loop.criteria import (
    RUNS_BIC_MARGIN,
    VALIDATION_FRACTION,
    bic,
    per_test_alpha,
    validation_gain_p,
)
from hislo.sims.loop.effects import AGE_COLUMN, PAYLOAD_COLUMN, TEMPERATURE_COLUMN, effect_entry
from hislo.sims.loop.report import LoopResult, Residuals
from hislo.sims.struts.base import STRUT_NAMES
from hislo.sims.struts.linear import NOMINAL_C_N_S_PER_M, NOMINAL_K_N_PER_M, StrutParameters
from hislo.sims.truck.config import TruckConfig
from hislo.sims.truck.hislo_runs import REQUIRED, STRUT_COLUMNS_C, STRUT_COLUMNS_K, HisloRuns
from hislo.sims.truck.model import Truck

if TYPE_CHECKING:
    import mujoco
    from matplotlib.figure import Figure

CALIBRATION = ("tyre_stiffness", "cab_mount_damping", "seat_damping")
"""The truck parameters calibrated on the fit rows (log factors on this truck's values)."""
CALIBRATION_LIMIT = float(np.log(4.0))
"""The calibration factors stay within 1/4..4 of this truck's values."""
TRUST_RADIUS = 0.3
"""Half-width (log) of the response surface's box in each calibration factor: a quadratic holds
the seat RMS to about 0.4 % (rms) there, and to 6-20 % over +-0.7 (measured)."""
STRUT_MARGIN = 0.3
"""How far (log) an effect may move the strut rates or dampings beyond the table's range."""
DESIGN_PER_COEFFICIENT = 3
"""Exact runs per coefficient of the surface, at least (rounded up to a power of 2 for the Sobol
design; a quarter of them held out to measure its error)."""
REBUILD_RSS_GAIN = 0.01
"""A rebuild that lowers the calibrated fit's RSS by less than this share ends the walk."""
REBUILDS = 6
"""The surface is rebuilt around the fitted calibration at most this many times: enough for a
factor to walk from this truck's value to :data:`CALIBRATION_LIMIT` (at most TRUST_RADIUS a
step), with one to spare."""
GROUP_COLUMN = "age_y"


# -- the truck, exactly -------------------------------------------------------------------------
class RunsPhysics:
    """Exact seat RMS of runs of a calibrated truck: one batched rollout per call.

    :param truck: the declared truck (linear struts).
    """

    def __init__(self, truck: Truck) -> None:
        self.truck = truck
        self.events = 0
        """Exact runs simulated so far."""

    def rms(self, cal: np.ndarray, strut_log: np.ndarray) -> np.ndarray:
        """Seat RMS of one run per row.

        :param cal: (m, 3) log factors of :data:`CALIBRATION`, per run.
        :param strut_log: (m, 8) log of ``k_fl..k_rr, c_fl..c_rr`` over the nominal struts.
        """
        cal = np.atleast_2d(cal)
        strut_log = np.atleast_2d(strut_log)
        struts = [
            StrutParameters(NOMINAL_K_N_PER_M * np.exp(s[:4]), NOMINAL_C_N_S_PER_M * np.exp(s[4:]))
            for s in strut_log
        ]
        factors = np.exp(cal)

        def edit(i: int, model: mujoco.MjModel) -> None:
            tyre, cab, seat = factors[i]
            for corner in STRUT_NAMES:
                model.tendon_stiffness[model.tendon(f"tyre_{corner}").id] *= tyre
            for joint in ("cab_heave", "cab_pitch", "cab_roll"):
                model.dof_damping[model.jnt_dofadr[model.joint(joint).id]] *= cab
            model.dof_damping[model.jnt_dofadr[model.joint("seat_heave").id]] *= seat

        self.events += len(struts)
        response = self.truck.simulate(struts, edit=edit)
        return response.all_metrics(self.truck.config.load.window_s)["rms_vertical"]


def strut_logs(runs: HisloRuns) -> np.ndarray:
    """(n, 8) log of every run's strut rates and dampings over the nominal struts."""
    k = runs.table[list(STRUT_COLUMNS_K)].to_numpy(dtype=np.float64)
    c = runs.table[list(STRUT_COLUMNS_C)].to_numpy(dtype=np.float64)
    return np.hstack([np.log(k / NOMINAL_K_N_PER_M), np.log(c / NOMINAL_C_N_S_PER_M)])


E_K = np.r_[np.ones(4), np.zeros(4)]
"""Direction of a common log factor on the four strut rates."""
E_C = np.r_[np.zeros(4), np.ones(4)]
"""Direction of a common log factor on the four strut dampings."""


# -- the response surface -----------------------------------------------------------------------
@dataclass
class Surface:
    """Log seat RMS, quadratic in (calibration, common strut factors), linear in the other
    directions the table's struts span.

    :param centre: the calibration it was built around.
    :param extra: (8, r) orthonormal directions of the struts beyond the common factors.
    :param coef: the least-squares coefficients.
    :param cv_rms: rms relative error on held-out design runs.
    :param cv_max: largest relative error there.
    :param events: exact runs it took.
    """

    centre: np.ndarray
    extra: np.ndarray
    coef: np.ndarray
    cv_rms: float
    cv_max: float
    events: int

    def coordinates(self, cal: np.ndarray, strut_log: np.ndarray) -> np.ndarray:
        """The surface's inputs: calibration, the two common factors, the extra directions."""
        s = np.atleast_2d(strut_log)
        cal = np.broadcast_to(cal, (len(s), 3))
        return np.column_stack([cal, s[:, :4].mean(1), s[:, 4:].mean(1), s @ self.extra])

    def __call__(self, cal: np.ndarray, strut_log: np.ndarray) -> np.ndarray:
        """Seat RMS at each row's calibration and struts."""
        return np.exp(_features(self.coordinates(cal, strut_log)) @ self.coef)

    def at_edge(self, cal: np.ndarray) -> np.ndarray:
        """Per calibration factor: whether ``cal`` lies at the edge of the box, where the
        quadratic was not fitted beyond and another build is needed."""
        return np.abs(cal - self.centre) >= 0.9 * TRUST_RADIUS

    def at_limit(self, cal: np.ndarray) -> np.ndarray:
        """Per calibration factor: whether ``cal`` lies at :data:`CALIBRATION_LIMIT`, where no
        rebuild can move it (the data ask for more than the limit allows)."""
        return np.abs(cal) >= 0.99 * CALIBRATION_LIMIT

    def inside(self, cal: np.ndarray) -> bool:
        """Whether a calibration is settled: each factor well inside the box or at the limit."""
        return bool(np.all(~self.at_edge(cal) | self.at_limit(cal)))


def _features(x: np.ndarray) -> np.ndarray:
    main = x[:, :5]
    cols = [np.ones(len(x)), *main.T]
    cols += [
        main[:, i] * main[:, j] for i, j in itertools.combinations_with_replacement(range(5), 2)
    ]
    cols += list(x[:, 5:].T)
    return np.column_stack(cols)


def build_surface(
    physics: RunsPhysics, strut_log: np.ndarray, centre: np.ndarray, seed: int = 0
) -> Surface:
    """The surface from one batch of exact runs around ``centre``.

    The struts are sampled as the table's rows moved by up to :data:`STRUT_MARGIN` along the
    common factors (a Sobol design); the calibration within :data:`TRUST_RADIUS` of ``centre``.
    The design depends on the strut columns alone, never on the measured seat RMS.
    """
    dev = strut_log - strut_log.mean(0)
    dev -= np.outer(dev @ E_K, E_K) / 4 + np.outer(dev @ E_C, E_C) / 4
    _, sv, vt = np.linalg.svd(dev, full_matrices=False)
    extra = vt[sv > 1e-6].T if len(sv) else np.zeros((8, 0))
    n_coef = 21 + extra.shape[1]
    power = int(np.ceil(np.log2(DESIGN_PER_COEFFICIENT * n_coef)))
    n = 2**power
    rng = np.random.default_rng(seed)
    unit = qmc.Sobol(5, seed=seed).random_base2(power)
    cal = centre + TRUST_RADIUS * (2 * unit[:, :3] - 1)
    rows = strut_log[rng.integers(0, len(strut_log), n)]
    struts = rows + np.outer(STRUT_MARGIN * (2 * unit[:, 3] - 1), E_K)
    struts += np.outer(STRUT_MARGIN * (2 * unit[:, 4] - 1), E_C)
    y = np.log(physics.rms(cal, struts))
    surf = Surface(centre, extra, np.zeros(n_coef), 0.0, 0.0, n)
    x = _features(surf.coordinates(cal, struts))
    held = np.arange(n) % 4 == 3
    coef, *_ = np.linalg.lstsq(x[~held], y[~held], rcond=None)
    err = np.exp(x[held] @ coef - y[held]) - 1
    surf.coef, *_ = np.linalg.lstsq(x, y, rcond=None)
    surf.cv_rms, surf.cv_max = float(np.sqrt(np.mean(err**2))), float(np.max(np.abs(err)))
    return surf


# -- models and effects -------------------------------------------------------------------------
@dataclass
class RunsEffect:
    """A named effect: what one parameter ``g`` does to each run.

    ``strut`` effects move each run's log strut rates (``direction`` = :data:`E_K`) or
    dampings (:data:`E_C`) by ``g h[i]``; ``component`` effects move its cab-mount and seat
    damping by ``-g h[i]`` (``h`` the age).

    :param name: the effect's name in the report.
    :param h: per run, what ``g`` multiplies.
    :param direction: the strut direction (``strut`` effects).
    :param component: whether it acts on the cab and seat instead.
    :param bounds: the search interval of ``g``.
    """

    name: str
    h: np.ndarray
    direction: np.ndarray | None
    bounds: tuple[float, float]
    component: bool = False
    parameters: tuple[str, ...] = ("exponent_or_rate",)


@dataclass
class RunsModel:
    """A calibrated truck with effects: calibration, level, and strut shifts per run."""

    cal: np.ndarray
    level: float = 1.0
    strut_shift: np.ndarray | None = None
    """(n, 8) log shifts of each run's struts (strut effects, generic terms)."""
    component_shift: np.ndarray | None = None
    """(n,) log shift of each run's cab-mount and seat damping."""
    values: dict[str, float] = field(default_factory=dict)

    def run_inputs(self, strut_log: np.ndarray, rows: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """Per-run calibration and log struts of ``rows`` (``strut_log``: every run's)."""
        cal = np.tile(self.cal, (len(rows), 1))
        if self.component_shift is not None:
            cal[:, 1:] += self.component_shift[rows, None]
        s = strut_log[rows]
        return cal, s if self.strut_shift is None else s + self.strut_shift[rows]


def candidate_effects(runs: HisloRuns, fit: np.ndarray) -> list[RunsEffect]:
    """Every covariate on the strut stiffness and on the damping (and the cab and seat for an
    age column); reference values and standardisation from the fit rows alone."""
    table = runs.table
    out: list[RunsEffect] = []
    for col in [c for c in [*runs.covariates, GROUP_COLUMN] if c in table]:
        x = table[col].to_numpy(dtype=np.float64)
        if np.ptp(x[fit]) == 0:
            continue
        if TEMPERATURE_COLUMN.search(col):
            kelvin = x + 273.15 if x.max() < 150 else x
            h, kind = np.log(np.mean(kelvin[fit]) / kelvin), "temperature"
        elif PAYLOAD_COLUMN.search(col) and x.min() > 0:
            h, kind = np.log(x / np.mean(x[fit])), "payload"
        else:
            h, kind = (x - x[fit].mean()) / x[fit].std(), "covariate"
        g_max = STRUT_MARGIN / float(np.max(np.abs(h)))
        for what, direction in (("stiffness", E_K), ("damping", E_C)):
            out.append(RunsEffect(f"{kind}_{what}[{col}]", h, direction, (-g_max, g_max)))
        if AGE_COLUMN.search(col) and x.min() >= 0:
            out.append(
                RunsEffect(f"other_component_ageing[{col}]", x, None, (0.0, 1.0), component=True)
            )
    return out


@dataclass
class RunsFitter:
    """Fits calibrated models on rows: strut effects through the surface, component ageing by
    exact runs per age group."""

    physics: RunsPhysics
    surface: Surface
    strut_log: np.ndarray
    measured: np.ndarray

    def predict(self, model: RunsModel, rows: np.ndarray) -> np.ndarray:
        """Seat RMS of ``rows`` from the surface (component shifts: exact per group)."""
        cal, s = model.run_inputs(self.strut_log, rows)
        if model.component_shift is None:
            return model.level * self.surface(cal, s)
        return model.level * self._grouped_exact(cal, s)

    def _grouped_exact(self, cal: np.ndarray, s: np.ndarray) -> np.ndarray:
        """Exact runs at each distinct calibration's mean struts; each run's own struts by the
        surface's relative change (the struts within a group differ by a few per cent)."""
        keys, inverse = np.unique(np.round(cal, 12), axis=0, return_inverse=True)
        inverse = inverse.ravel()
        centres = np.array([s[inverse == j].mean(0) for j in range(len(keys))])
        exact = self.physics.rms(keys, centres)
        ratio = self.surface(self.surface.centre, s) / self.surface(
            self.surface.centre, centres[inverse]
        )
        return exact[inverse] * ratio

    def fit(
        self, rows: np.ndarray, effect: RunsEffect | None = None, terms: np.ndarray | None = None
    ) -> tuple[RunsModel, float]:
        """The calibration (and the effect's ``g``, or the generic terms' coefficients) that fit
        ``rows`` best; the level in closed form. Returns the model and its RSS.

        :param terms: (n, 8, t) strut shifts per unit coefficient of each generic term.
        """
        y = self.measured[rows]
        box = self._box()
        if effect is not None and effect.component:
            return self._fit_component(rows, effect)
        n_extra = 1 if effect is not None else (0 if terms is None else terms.shape[2])
        if effect is not None:
            lo_e, hi_e = np.array([effect.bounds[0]]), np.array([effect.bounds[1]])
        elif terms is not None:
            reach = np.max(np.abs(terms[rows]).sum(1), axis=0) + 1e-12
            hi_e = STRUT_MARGIN / reach
            lo_e = -hi_e
        else:
            lo_e = hi_e = np.zeros(0)

        def residual(theta: np.ndarray) -> np.ndarray:
            pred = self.predict(_strut_model(theta, effect, terms), rows)
            return y - _level(pred, y) * pred

        lower = np.r_[box[0], lo_e]
        upper = np.r_[box[1], hi_e]
        best = None
        for start in (self.surface.centre, np.clip(np.zeros(3), box[0], box[1])):
            x0 = np.clip(np.r_[start, np.zeros(n_extra)], lower + 1e-9, upper - 1e-9)
            sol = optimize.least_squares(residual, x0, bounds=(lower, upper), x_scale=0.1)
            if best is None or sol.cost < best.cost:
                best = sol
        assert best is not None
        model = _strut_model(best.x, effect, terms)
        pred = self.predict(model, rows)
        model.level = _level(pred, y)
        model.values = {n: float(np.exp(v)) for n, v in zip(CALIBRATION, best.x[:3], strict=True)}
        if effect is not None:
            model.values["exponent_or_rate"] = float(best.x[3])
        elif terms is not None:
            model.values |= {f"beta_{i}": float(v) for i, v in enumerate(best.x[3:])}
        model.values["level"] = model.level
        return model, float(np.sum((y - model.level * pred) ** 2))

    def _box(self) -> tuple[np.ndarray, np.ndarray]:
        c = self.surface.centre
        lo = np.maximum(c - TRUST_RADIUS, -CALIBRATION_LIMIT)
        return lo, np.minimum(c + TRUST_RADIUS, CALIBRATION_LIMIT)

    def _fit_component(self, rows: np.ndarray, effect: RunsEffect) -> tuple[RunsModel, float]:
        """Ageing of the cab and seat: a bounded scalar search over ``g`` with the calibration
        held at the declared fit's (each step one batch of exact runs, one per age group)."""
        declared, _ = self.fit(rows)
        y = self.measured[rows]

        def model_of(g: float) -> RunsModel:
            return replace_model(declared, component_shift=-g * effect.h)

        def rss(g: float) -> float:
            pred = self.predict(model_of(g), rows)
            return float(np.sum((y - _level(pred, y) * pred) ** 2))

        sol = optimize.minimize_scalar(
            rss, bounds=effect.bounds, method="bounded", options={"xatol": 2e-3, "maxiter": 20}
        )
        model = model_of(float(sol.x))
        pred = self.predict(model, rows)
        model.level = _level(pred, y)
        model.values = {**declared.values, "exponent_or_rate": float(sol.x), "level": model.level}
        return model, float(sol.fun)


def _strut_model(
    theta: np.ndarray, effect: RunsEffect | None, terms: np.ndarray | None
) -> RunsModel:
    """The model of :meth:`RunsFitter.fit`'s parameters: calibration ``theta[:3]``, then the
    strut effect's ``g`` or the generic terms' coefficients (level 1)."""
    shift = None
    if effect is not None and effect.direction is not None:
        shift = np.outer(theta[3] * effect.h, effect.direction)
    elif terms is not None:
        shift = terms @ theta[3:]
    return RunsModel(theta[:3].copy(), 1.0, shift)


def replace_model(model: RunsModel, **changes: Any) -> RunsModel:
    """A copy of a model with some fields changed."""
    from dataclasses import replace

    return replace(model, **changes)


def _level(sim: np.ndarray, measured: np.ndarray) -> float:
    return float(sim @ measured / (sim @ sim))


def _errors(pred: np.ndarray, measured: np.ndarray) -> dict[str, float | None]:
    rmse = float(np.sqrt(np.mean((pred - measured) ** 2)))
    std = float(np.std(measured))
    return {"rmse": rmse, "nrmse": rmse / std if std > 0 else None}


# -- splits -------------------------------------------------------------------------------------
def grouping(runs: HisloRuns) -> np.ndarray | None:
    """The grouping column's values when it groups the runs (three or more values, each on
    several runs on average), else None."""
    if GROUP_COLUMN not in runs.table:
        return None
    x = runs.table[GROUP_COLUMN].to_numpy(dtype=np.float64)
    n_groups = len(np.unique(x))
    return x if 3 <= n_groups <= len(x) / 2 else None


def split_rows(
    rows: np.ndarray, seed: int, groups: np.ndarray | None = None
) -> tuple[np.ndarray, np.ndarray]:
    """``rows`` cut into kept and held-out rows: whole groups (in a seeded order, groups of fewer
    than a quarter of the wanted rows last, until at least :data:`.criteria.VALIDATION_FRACTION`
    of the rows, leaving two groups) or a seeded 25 %."""
    rng = np.random.default_rng(seed)
    want = max(1, round(VALIDATION_FRACTION * len(rows)))
    if groups is not None:
        values, sizes = np.unique(groups[rows], return_counts=True)
        order = rng.permutation(len(values))
        # groups too small to weigh anything go last (the source's single new truck)
        order = order[np.argsort(sizes[order] < want / 4, kind="stable")]
        held: list[float] = []
        for v in values[order][:-2]:
            held.append(float(v))
            if np.isin(groups[rows], held).sum() >= want:
                break
        out = rows[np.isin(groups[rows], held)]
    else:
        out = np.sort(rng.choice(rows, size=want, replace=False))
    return np.setdiff1d(rows, out), out


# -- selection ----------------------------------------------------------------------------------
@dataclass
class Selection:
    """One split's choice: the declared and final models fitted on its fit rows, and the log."""

    fit: np.ndarray
    test: np.ndarray
    declared: RunsModel
    final: RunsModel
    added: list[dict[str, Any]]
    history: list[dict[str, Any]]
    alpha: float
    findings: list[str]
    """What the declared model's validation error says before any effect."""


def select(
    fitter: RunsFitter, runs: HisloRuns, fit: np.ndarray, test: np.ndarray, seed: int
) -> Selection:
    """Rank on the estimation rows, admit on the validation rows, refit on the fit rows."""
    groups = grouping(runs)
    est, val = split_rows(fit, seed + 1, groups)
    effects = candidate_effects(runs, fit)
    alpha = per_test_alpha(len(effects) + 1, 1)
    y = fitter.measured
    current, rss0 = fitter.fit(est)
    err0 = y[val] - fitter.predict(current, val)
    findings = inadequacy(runs, y, est, val, float(np.sqrt(np.mean(err0**2))))
    bic0 = bic(rss0, len(est), 4)
    scored = []
    for effect in effects:
        model, rss = fitter.fit(est, effect)
        scored.append((bic(rss, len(est), 5) - bic0, effect, model))
    history: list[dict[str, Any]] = []
    chosen: tuple[RunsEffect | None, np.ndarray | None, str] | None = None
    for delta, effect, model in sorted(scored, key=lambda x: x[0]):
        row = weigh_candidate(fitter, val, err0, model, effect.name, delta, alpha)
        history.append(row)
        if row["admitted"]:
            chosen = (effect, None, effect.name)
            break
    if chosen is None:
        generic = generic_terms(fitter, runs, fit, est, current)
        if generic is not None:
            name, terms = generic
            model, rss = fitter.fit(est, terms=terms)
            delta = bic(rss, len(est), 4 + terms.shape[2]) - bic0
            row = weigh_candidate(fitter, val, err0, model, name, delta, alpha)
            history.append(row)
            if row["admitted"]:
                chosen = (None, terms, name)
    declared, _ = fitter.fit(fit)
    added: list[dict[str, Any]] = []
    final = declared
    if chosen is not None:
        named, gen_terms, name = chosen
        final, _ = fitter.fit(fit, named, gen_terms)
        ci = _profile_ci(fitter, fit, named, final) if named is not None else {}
        params = {k: v for k, v in final.values.items() if k not in CALIBRATION}
        added.append(effect_entry(name, history[-1]["evidence"], params, ci))
    return Selection(fit, test, declared, final, added, history, alpha, findings)


def inadequacy(
    runs: HisloRuns, y: np.ndarray, est: np.ndarray, val: np.ndarray, declared_rmse: float
) -> list[str]:
    """The model-inadequacy finding: the calibrated declared truck's validation RMSE against
    two plain baselines fitted on the estimation rows, their mean and a least-squares line in
    every numeric input column (strut rates, age, covariates).

    :return: one line when the declared model does no better than the better baseline.
    """
    table = runs.table
    columns = [c for c in table.columns if c != "run_id" and not c.startswith("rms")]
    design = np.column_stack([np.ones(len(y)), table[columns].to_numpy(dtype=np.float64)])
    mean_rmse = float(np.sqrt(np.mean((y[val] - y[est].mean()) ** 2)))
    coef, *_ = np.linalg.lstsq(design[est], y[est], rcond=None)
    linear_rmse = float(np.sqrt(np.mean((y[val] - design[val] @ coef) ** 2)))
    best = min(mean_rmse, linear_rmse)
    if declared_rmse < best:
        return []
    return [
        "model inadequacy: the calibrated declared truck predicts the validation rows no better "
        f"(RMSE {declared_rmse:.3g}) than a plain baseline fitted on the estimation rows (their "
        f"mean: {mean_rmse:.3g}; a line in the {len(columns)} input columns: {linear_rmse:.3g}); "
        "candidates are weighed against a model that misses more than they may name"
    ]


def weigh_candidate(
    fitter: RunsFitter,
    val: np.ndarray,
    err0: np.ndarray,
    model: RunsModel,
    name: str,
    delta_bic: float,
    alpha: float,
) -> dict[str, Any]:
    """A candidate's row: admitted when BIC falls by more than :data:`.criteria.RUNS_BIC_MARGIN`
    on the estimation rows and the validation rows' error falls at level ``alpha``."""
    y = fitter.measured[val]
    err = y - fitter.predict(model, val)
    p = validation_gain_p(err0, err, n_blocks=len(err))  # runs are independent: one a block
    sd = float(np.std(y)) or 1.0
    now, cand = float(np.sqrt(np.mean(err0**2))) / sd, float(np.sqrt(np.mean(err**2))) / sd
    evidence = (
        f"BIC {delta_bic:+.1f} on the estimation rows; validation NRMSE {now:.2%} -> "
        f"{cand:.2%}, block t-test p = {p:.2g} (level {alpha:.2g})"
    )
    admitted = bool(p < alpha and delta_bic < -RUNS_BIC_MARGIN)
    if p < alpha and not admitted:
        evidence += f"; BIC does not fall by more than {RUNS_BIC_MARGIN:g}"
    return {"name": name, "delta_bic": delta_bic, "admitted": admitted, "evidence": evidence}


def generic_terms(
    fitter: RunsFitter, runs: HisloRuns, fit: np.ndarray, est: np.ndarray, current: RunsModel
) -> tuple[str, np.ndarray] | None:
    """The sparse search: the declared residual on each column (and its square) times the
    surface's sensitivity of the seat RMS to a common strut-rate and a common damping factor.

    :return: the name and (n, 8, t) strut shifts per unit coefficient, or None.
    """
    table = runs.table
    n = len(table)
    all_rows = np.arange(n)
    base = fitter.predict(current, all_rows)
    step = 1e-3
    sens = {}
    for what, d in (("k", E_K), ("c", E_C)):
        moved = replace_model(current, strut_shift=np.tile(step * d, (n, 1)))
        sens[what] = (fitter.predict(moved, all_rows) - base) / step
    labels, cols, shifts = [], [], []
    for col in [c for c in table.columns if c not in REQUIRED or c == GROUP_COLUMN]:
        x = table[col].to_numpy(dtype=np.float64)
        if np.ptp(x[fit]) == 0:
            continue
        z = (x - x[fit].mean()) / x[fit].std()
        for power, label in ((z, col), (z**2, f"{col}^2")):
            for what, d in (("k", E_K), ("c", E_C)):
                labels.append(f"{what}*{label}")
                cols.append(sens[what] * power)
                shifts.append(np.outer(power, d))
    if not cols:
        return None
    resid = fitter.measured[est] - base[est]
    found = sparse_terms(labels, np.column_stack(cols), est, resid)
    if found is None:
        return None
    name, chosen = found
    picked = [j for j in range(len(cols)) if any(np.array_equal(cols[j], c) for c in chosen.T)]
    return name, np.stack([shifts[j] for j in picked], axis=2)


def _profile_ci(
    fitter: RunsFitter, fit: np.ndarray, effect: RunsEffect, model: RunsModel
) -> dict[str, list[float]]:
    """95 % interval of ``g``: where the RSS (calibration held) rises by the F(1, n-5) quantile."""
    y = fitter.measured[fit]
    g = model.values["exponent_or_rate"]

    def rss(x: float) -> float:
        if effect.component:
            m = replace_model(model, component_shift=-x * effect.h)
        else:
            assert effect.direction is not None
            m = replace_model(model, strut_shift=np.outer(x * effect.h, effect.direction))
        pred = fitter.predict(m, fit)
        return float(np.sum((y - _level(pred, y) * pred) ** 2))

    dof = max(len(fit) - 5, 1)
    limit = rss(g) * (1 + stats.f.ppf(0.95, 1, dof) / dof)
    lo, hi = effect.bounds
    ends = []
    for edge in (lo, hi):
        if edge == g or rss(edge) <= limit:
            ends.append(edge)  # the data do not bound it on this side
        else:
            ends.append(
                float(optimize.brentq(lambda x: rss(x) - limit, *sorted((g, edge)), xtol=1e-3))
            )
    return {"exponent_or_rate": [min(ends), max(ends)]}


# -- diagnostics --------------------------------------------------------------------------------
def diagnose(
    runs: HisloRuns, rows: np.ndarray, resid: np.ndarray, pred: np.ndarray
) -> list[dict[str, Any]]:
    """Residual against every numeric column, a RESET test, group differences."""
    table = runs.table.iloc[rows]
    out = []
    for col in [c for c in table.columns if c not in ("run_id", "rms_vertical", "rms_fore_aft")]:
        x = table[col].to_numpy(dtype=np.float64)
        if np.ptp(x) == 0:
            continue
        r, p = stats.pearsonr(x, resid)
        out.append(diagnostic_row(f"corr_residual_{col}", float(r), float(p)))
        groups = [resid[x == v] for v in np.unique(x)]
        if 2 <= len(groups) <= 10 and all(len(g) >= 2 for g in groups):
            f, p = stats.f_oneway(*groups)
            out.append(diagnostic_row(f"anova_residual_by_{col}", float(f), float(p)))
    aug = np.column_stack([np.ones_like(pred), pred, pred**2, pred**3])
    coef, *_ = np.linalg.lstsq(aug, resid, rcond=None)
    rss1 = float(np.sum((resid - aug @ coef) ** 2))
    rss0 = float(np.sum((resid - resid.mean()) ** 2))
    df2 = max(len(resid) - 4, 1)
    f_stat = ((rss0 - rss1) / 3) / (rss1 / df2) if rss1 > 0 else 0.0
    out.append(diagnostic_row("reset_f", float(f_stat), float(stats.f.sf(f_stat, 3, df2))))
    return out


@dataclass
class RunsLoopResult(LoopResult):
    """The loop on a runs table: the report, and the declared and final seat RMS of every run."""

    runs: HisloRuns
    test_rows: np.ndarray
    before: np.ndarray
    after: np.ndarray
    kind: ClassVar[str] = "runs"

    def figure(self) -> Figure:
        """Residual of every run against its age, declared model and with the effects."""
        return runs_figure(self.runs, self.test_rows, self.before, self.after)

    def residuals(self) -> Residuals:
        """Seat RMS residual of every run against its age (or row)."""
        measured = self.runs.table["rms_vertical"].to_numpy()
        aged = "age_y" in self.runs.table
        test = np.zeros(len(measured), dtype=bool)
        test[self.test_rows] = True
        return Residuals(
            x_label="truck age y" if aged else "run (row)",
            y_label="measured - modelled seat RMS m/s²",
            x=self.runs.table["age_y"].to_numpy() if aged else np.arange(len(measured)),
            before=measured - self.before,
            after=measured - self.after,
            test=test,
        )


def runs_figure(
    runs: HisloRuns, test_rows: np.ndarray, before: np.ndarray, after: np.ndarray
) -> Figure:
    """Residual of every run against its age (or row), before and after.

    :param runs: the runs table.
    :param test_rows: the held-out rows.
    :param before: the declared model's seat RMS, every run.
    :param after: the extended model's seat RMS, every run.
    """
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    measured = runs.table["rms_vertical"].to_numpy()
    x = runs.table["age_y"].to_numpy() if "age_y" in runs.table else np.arange(len(measured))
    test = np.zeros(len(measured), dtype=bool)
    test[test_rows] = True
    fig, ax = plt.subplots(1, 2, figsize=(10, 4), sharey=True)
    for axis, pred, label in ((ax[0], before, "declared model"), (ax[1], after, "with effects")):
        axis.plot(x[~test], (measured - pred)[~test], "o", ms=4, label="fit rows")
        axis.plot(x[test], (measured - pred)[test], "s", ms=5, mfc="none", label="test rows")
        axis.axhline(0, color="0.5", lw=0.8)
        axis.set_xlabel("age_y")
        axis.set_title(label)
        axis.grid(alpha=0.3)
    ax[0].set_ylabel("seat RMS residual m/s²")
    ax[0].legend(fontsize=8)
    fig.tight_layout()
    return fig


def _calibrated_surface(
    physics: RunsPhysics, strut_log: np.ndarray, measured: np.ndarray, fit: np.ndarray
) -> tuple[Surface, dict[str, Any]]:
    """The surface rebuilt around the declared calibration of ``fit`` until it settles (each
    factor inside the box or at the limit) or the fit's RSS stops falling by
    :data:`REBUILD_RSS_GAIN` (a flat valley, where the walk would wander from edge to edge),
    and how it settled. The build with the lowest RSS is kept."""
    centre = np.zeros(3)
    trail: list[dict[str, Any]] = []
    best: tuple[float, int, Surface, RunsModel] | None = None
    stop = "the most rebuilds allowed"
    for i in range(REBUILDS + 1):
        surface = build_surface(physics, strut_log, centre, seed=i)
        model, rss = RunsFitter(physics, surface, strut_log, measured).fit(fit)
        trail.append(
            {
                "centre": dict(zip(CALIBRATION, np.exp(centre).tolist(), strict=True)),
                "exact_runs": surface.events,
                "held_out_rms_rel_error": surface.cv_rms,
                "held_out_max_rel_error": surface.cv_max,
                "fit_rss": rss,
            }
        )
        stalled = best is not None and rss > (1 - REBUILD_RSS_GAIN) * best[0]
        if best is None or rss < best[0]:
            best = (rss, i, surface, model)
        if surface.inside(model.cal):
            stop = "inside the box or at the limit"
            break
        if stalled:
            stop = f"the fit's RSS fell by less than {REBUILD_RSS_GAIN:.0%} on the last rebuild"
            break
        centre = np.clip(model.cal, -CALIBRATION_LIMIT, CALIBRATION_LIMIT)
    assert best is not None
    _, kept, surface, model = best
    names = np.array(CALIBRATION)
    at_limit = surface.at_limit(model.cal)
    return surface, {
        "rebuilds": trail,
        "kept_build": kept,
        "stopped": stop,
        "settled": surface.inside(model.cal),
        "at_box_edge": names[surface.at_edge(model.cal) & ~at_limit].tolist(),
        "at_limit": names[at_limit].tolist(),
    }


def run_runs_loop(runs: HisloRuns, seed: int = 0, truck: Truck | None = None) -> RunsLoopResult:
    """The loop on a runs table (see the module docstring).

    :param runs: the runs table.
    :param seed: seed of the held-out groups or rows (and of the validation part).
    :param truck: the declared truck (default: linear struts).
    :return: the report and the declared and final predictions (exact runs).
    """
    truck = truck or Truck(TruckConfig(strut_model="linear"))
    measured = runs.table["rms_vertical"].to_numpy(dtype=np.float64)
    n = len(measured)
    if n < 8:
        raise ValueError(f"{runs.source}: {n} runs; at least 8 are needed to fit and hold out")
    groups = grouping(runs)
    fit, test = split_rows(np.arange(n), seed, groups)
    physics = RunsPhysics(truck)
    strut_log = strut_logs(runs)
    surface, settling = _calibrated_surface(physics, strut_log, measured, fit)
    fitter = RunsFitter(physics, surface, strut_log, measured)
    chosen = select(fitter, runs, fit, test, seed)
    before_pred, after_pred, surf_err = exact_predictions(fitter, chosen)
    splits, notes = split_summaries(fitter, runs, chosen, groups, seed)
    settling = {**settling, "max_rel_error_vs_exact": surf_err, "exact_runs": physics.events}
    report = runs_report(
        runs, chosen, groups is not None, settling, before_pred, after_pred, splits, notes
    )
    return RunsLoopResult(report, runs, test, before_pred, after_pred)


def exact_predictions(
    fitter: RunsFitter, chosen: Selection
) -> tuple[np.ndarray, np.ndarray, float]:
    """Exact runs of the declared and the final model, every row, in one batch.

    :return: the declared and the final model's seat RMS, and the surface's largest relative
        error against them.
    """
    all_rows = np.arange(len(fitter.measured))
    models = [chosen.declared] + ([chosen.final] if chosen.added else [])
    inputs = [m.run_inputs(fitter.strut_log, all_rows) for m in models]
    exact = fitter.physics.rms(
        np.vstack([c for c, _ in inputs]), np.vstack([s for _, s in inputs])
    ).reshape(len(models), len(all_rows))
    before_pred = chosen.declared.level * exact[0]
    after_pred = chosen.final.level * exact[-1]
    surf_pred = [fitter.predict(m, all_rows) for m in models]
    surf_err = max(
        float(np.max(np.abs(sp / (m.level * e) - 1)))
        for sp, m, e in zip(surf_pred, models, exact, strict=True)
    )
    return before_pred, after_pred, surf_err


def split_summaries(
    fitter: RunsFitter, runs: HisloRuns, chosen: Selection, groups: np.ndarray | None, seed: int
) -> tuple[dict[str, Any], list[str]]:
    """The primary split's summary and, for a grouped split, the same procedure on a random-row
    split (read from the surface); a note when there is no grouping column."""
    splits = {
        "primary": _split_summary(
            fitter, chosen, "grouped" if groups is not None else "random rows"
        )
    }
    notes = []
    if groups is not None:
        r_fit, r_test = split_rows(np.arange(len(fitter.measured)), seed)
        splits["random_rows"] = _split_summary(
            fitter, select(fitter, runs, r_fit, r_test, seed), "random rows"
        )
    else:
        notes.append(
            f"no grouping column ({GROUP_COLUMN} with three or more shared values): the test "
            "rows are a seeded 25 %"
        )
    return splits, notes


def runs_report(
    runs: HisloRuns,
    chosen: Selection,
    grouped: bool,
    surface: dict[str, Any],
    before_pred: np.ndarray,
    after_pred: np.ndarray,
    splits: dict[str, Any],
    notes: list[str],
) -> dict[str, Any]:
    """The runs loop's report.

    :param chosen: the primary split's selection.
    :param grouped: whether the test rows are whole groups.
    :param surface: how the response surface settled, and its error against exact runs.
    :param before_pred: the declared model's seat RMS, every run (exact).
    :param after_pred: the final model's, every run (exact).
    :param splits: the splits' summaries (:func:`split_summaries`).
    :param notes: the report's notes.
    """
    fit, test = chosen.fit, chosen.test
    measured = runs.table["rms_vertical"].to_numpy(dtype=np.float64)
    fit_err = _errors(before_pred[fit], measured[fit])
    report = {
        "declared_model": "MuJoCo truck with linear struts (k, c per strut), calibrated on the "
        "fit rows: level, " + ", ".join(CALIBRATION),
        "n_fit": len(fit),
        "n_test": len(test),
        "split": "whole groups of " + GROUP_COLUMN if grouped else "seeded 25 % of rows",
        "test_rows": test.tolist(),
        "calibration": {
            "params": {k: v for k, v in chosen.declared.values.items()},
            "fit_rmse": fit_err["rmse"],
            "fit_nrmse": fit_err["nrmse"],
        },
        "surface": surface,
        "before": {**_errors(before_pred[test], measured[test]), "params": chosen.declared.values},
        "diagnostics": diagnose(runs, fit, measured[fit] - before_pred[fit], before_pred[fit]),
        "selection": {
            "rule": "BIC on the estimation rows ranks; admitted when it falls by more than "
            f"{RUNS_BIC_MARGIN:g} and the validation rows' error "
            "falls (block t-test of log MSE ratios), Bonferroni over "
            f"{len(candidate_effects(runs, fit)) + 1} candidates: per-test level "
            f"{chosen.alpha:.3g} (family-wise 0.05); the chosen model "
            "refitted with the calibration on all fit rows",
            "candidates": chosen.history,
        },
        "findings": chosen.findings,
        "effects_added": chosen.added,
        "after": {**_errors(after_pred[test], measured[test]), "params": chosen.final.values},
        "splits": splits,
        "notes": notes,
    }
    diag_after = diagnose(runs, fit, measured[fit] - after_pred[fit], after_pred[fit])
    report["diagnostics_after"] = diag_after
    report["residual_structure_left"] = any(d["verdict"] == "structure" for d in diag_after)
    return report


def _split_summary(fitter: RunsFitter, sel: Selection, how: str) -> dict[str, Any]:
    """A split's test error before and after, from the surface (comparable across splits)."""
    y = fitter.measured[sel.test]
    return {
        "split": how,
        "n_test": len(sel.test),
        "effects_added": [e["name"] for e in sel.added],
        "before_nrmse": _errors(fitter.predict(sel.declared, sel.test), y)["nrmse"],
        "after_nrmse": _errors(fitter.predict(sel.final, sel.test), y)["nrmse"],
    }
