"""Configuration of the strut ageing process: parameters, their spreads, maintenance quality.

Everything here is validated at load (pydantic, unknown keys rejected), so a mistyped key in
``configs/ageing.yaml`` fails with its name instead of being silently ignored.

Symbols follow the source study (chapter 4): type I ageing drops PI by ``a * t**b`` over an ageing
cycle of ``t`` hours, a shock cycle drops it by ``c * t**d``; scheduled maintenance (SM) restores
``CSM``, corrective maintenance (CM) restores ``CCM``.
"""

from __future__ import annotations

from pathlib import Path
from typing import Any, Literal

import numpy as np
from pydantic import ConfigDict, Field, model_validator

from hislo.sims.io import ConfigModel, load_yaml_model

DistKind = Literal["fixed", "normal", "lognormal", "uniform"]
QualityPreset = Literal[
    "as_good_as_new", "as_bad_as_old", "better_than_old", "worse_than_old", "better_than_new"
]

# Solution No. 36 of the source (Table 5.3): the point it carried into its truck experiments.
SOLUTION_36: dict[str, float] = {
    "a": 2.20401e-07,
    "b": 2.425427407,
    "c": 4.61505e-06,
    "d": 2.192802,
    "csm": 0.001352,
    "ccm": 0.0023,
}
# The source's 95 % intervals of the same parameters (Table 5.6).
TABLE_5_6_CI95: dict[str, tuple[float, float]] = {
    "a": (2.1e-07, 2.3e-07),
    "b": (2.377515, 2.439908),
    "c": (4.57e-06, 6.82e-06),
    "d": (2.308597, 2.424415),
    "csm": (0.001281, 0.001467),
    "ccm": (0.002292, 0.009156),
}
_Z95 = 1.959963984540054
# Calibrated so the fleet-mean PI under 40-hour SM follows Table 6.4 (docs/ageing.md): solution
# No. 36 alone ages linearly (0.92 at 3 y but 0.82 at 7 y), Table 6.4 accelerates. CSM stays
# inside its Table 5.6 interval; the virtual-age factor is the one parameter the source lacks.
CALIBRATED_CSM = 0.00144
CALIBRATED_VIRTUAL_AGE_FACTOR = 1.3e-4


class ParamDist(ConfigModel):
    """One ageing parameter: a centre value and how each cycle's draw spreads around it.

    ``value`` is the fixed value, the normal mean, the lognormal median, or the uniform midpoint.
    ``spread`` is the normal standard deviation, the standard deviation of the log (lognormal),
    or the half-width (uniform); it is ignored for ``fixed``.
    """

    model_config = ConfigDict(extra="forbid", frozen=True)

    value: float
    dist: DistKind = "fixed"
    spread: float = Field(default=0.0, ge=0.0)

    @model_validator(mode="after")
    def _check(self) -> ParamDist:
        if not np.isfinite(self.value):
            raise ValueError(f"`value` must be finite, got {self.value}")
        if not np.isfinite(self.spread):
            raise ValueError(f"`spread` must be finite, got {self.spread}")
        if self.dist == "lognormal" and self.value <= 0:
            raise ValueError(f"a lognormal needs a positive median `value`, got {self.value}")
        return self

    def sample(self, rng: np.random.Generator, shape: tuple[int, ...]) -> np.ndarray:
        """Draw an array of ``shape`` values (float64)."""
        if not self.random:
            return np.full(shape, self.value, dtype=np.float64)
        if self.dist == "uniform":
            return rng.uniform(self.value - self.spread, self.value + self.spread, size=shape)
        # The same arithmetic as draws read ahead (sims/ageing/streams.py), on every platform:
        # numpy's own normal(loc, scale) may fuse loc + scale * z into one FMA (aarch64).
        return self.from_standard_normal(rng.standard_normal(shape))

    @property
    def random(self) -> bool:
        """Whether :meth:`sample` draws (a fixed value or zero spread does not)."""
        return self.dist != "fixed" and self.spread != 0.0

    def from_standard_normal(self, z: np.ndarray) -> np.ndarray:
        """What :meth:`sample` gives from the standard normal draws ``z`` it makes (normal:
        ``value + spread * z``; lognormal: ``value * exp(spread * z)``). Uniform draws come from
        another kind of draw: a ``ValueError``."""
        if not self.random:
            return np.full(np.shape(z), self.value, dtype=np.float64)
        if self.dist == "normal":
            return self.value + self.spread * z
        if self.dist == "lognormal":
            return self.value * np.exp(0.0 + self.spread * z)
        raise ValueError("uniform draws are not made from standard normal values")

    def lowest(self) -> float:
        """The smallest value a draw can take (-inf for an unbounded normal)."""
        if self.dist == "fixed" or self.spread == 0.0:
            return self.value
        if self.dist == "normal":
            return -np.inf
        if self.dist == "lognormal":
            return 0.0
        return self.value - self.spread

    @classmethod
    def from_ci95(cls, value: float, low: float, high: float, dist: DistKind) -> ParamDist:
        """A distribution centred on ``value`` whose 95 % interval is as wide as ``[low, high]``."""
        if dist == "lognormal":
            return cls(value=value, dist=dist, spread=float(np.log(high / low) / (2 * _Z95)))
        if dist == "normal":
            return cls(value=value, dist=dist, spread=(high - low) / (2 * _Z95))
        if dist == "uniform":
            return cls(value=value, dist=dist, spread=(high - low) / 2 / 0.95)
        return cls(value=value)


class Restoration(ConfigModel):
    """What one maintenance action gives back.

    - ``absolute``: ``amount`` PI points (the source's CSM or CCM), drawn per cycle.
    - ``relative``: ``amount`` times the loss of the cycle it ends (1 = back to the level after
      the previous maintenance, the source's "as bad as old").
    - ``renew``: all loss of the mechanism it addresses is removed (``amount`` unused).
    """

    model_config = ConfigDict(extra="forbid", frozen=True)

    mode: Literal["absolute", "relative", "renew"] = "absolute"
    amount: ParamDist = ParamDist(value=0.0)

    @model_validator(mode="after")
    def _check(self) -> Restoration:
        if self.mode != "renew" and self.amount.lowest() < 0:
            raise ValueError(
                f"`amount` must not go below 0 (restoration never adds damage), got "
                f"{self.amount.dist} around {self.amount.value} with spread {self.amount.spread}"
            )
        return self


def quality_preset(name: str, ratio: float = 1.5) -> dict[str, Any]:
    """The SM/CM restorations of one of the source's five maintenance-quality cases (4.1.2).

    The source states each case as inequalities between a restoration and the loss of the cycle
    it ends (``CSM`` vs ``a*TS**b``, ``CCM`` vs ``c*TC**d``); here each becomes a rule:

    ========================  ===============================  ==============================
    case                      source inequality (SM; CM alike)  rule used here
    ========================  ===============================  ==============================
    ``as_good_as_new``        CSM > a TS^b (4.12)              ``renew``: loss of that kind -> 0
    ``as_bad_as_old``         CSM = a TS^b (4.14)              ``relative`` 1.0
    ``better_than_old``       a TS^b < CSM < 1 (4.16)          ``relative`` ``ratio`` (> 1), PI <= 1
    ``worse_than_old``        0 < CSM < a TS^b (4.18)          ``relative`` 1 / ``ratio``
    ``better_than_new``       PI may exceed 1 (case v)         ``relative`` ``ratio``, PI <= 1.05
    ========================  ===============================  ==============================

    :param name: one of the five case names.
    :param ratio: how far better (or worse) than the cycle's own loss, for the relative cases.
    """
    if ratio <= 1.0:
        raise ValueError(f"`ratio` must be above 1, got {ratio}")
    rel = {
        "as_bad_as_old": 1.0,
        "better_than_old": ratio,
        "worse_than_old": 1.0 / ratio,
        "better_than_new": ratio,
    }
    if name == "as_good_as_new":
        renew = {"mode": "renew"}
        return {"sm": renew, "cm": renew, "pi_max": 1.0}
    if name not in rel:
        raise ValueError(
            f"unknown maintenance-quality preset {name!r}; use one of as_good_as_new, "
            "as_bad_as_old, better_than_old, worse_than_old, better_than_new"
        )
    r = {"mode": "relative", "amount": {"value": rel[name]}}
    return {"sm": r, "cm": r, "pi_max": 1.05 if name == "better_than_new" else 1.0}


TRUCK_YEAR_H = 4950.0
"""Working hours in a truck year (``process.HOURS_PER_YEAR``: 330 days of 15 hours); the
default period of a season."""


class SeasonalCovariate(ConfigModel):
    """An exogenous covariate that follows the seasons (the ambient temperature, say), and what
    it does to the ageing process.

    At working hour ``t`` of the process (``AgeingState.age_h``: rebuilds do not reset the
    calendar) the covariate is ``mean + amplitude sin(2 pi (t + phase_h) / period_h)``: the
    season, not the day's weather. Its effects are log-linear per standard deviation of the
    covariate as the log recorded it (``z = (value - centre) / scale``), as the closed loop fits
    them (:class:`hislo.sims.loop.log.CovariateFactor`): the type I ageing rate is scaled by
    ``exp(ageing_rate_per_sd z)`` hour by hour, and what an SM gives back by
    ``exp(sm_quality_per_sd z)`` at the hour it is done.
    """

    model_config = ConfigDict(extra="forbid", frozen=True)

    name: str = "ambient_temp_c"
    """The log column it stands for (the observation and the reports name it so)."""
    mean: float = 0.0
    amplitude: float = Field(default=0.0, ge=0.0)
    period_h: float = Field(default=TRUCK_YEAR_H, gt=0.0)
    phase_h: float = 0.0
    centre: float = 0.0
    scale: float = Field(default=1.0, gt=0.0)
    ageing_rate_per_sd: float = Field(default=0.0, ge=-3.0, le=3.0)
    sm_quality_per_sd: float = Field(default=0.0, ge=-3.0, le=3.0)

    @model_validator(mode="after")
    def _check(self) -> SeasonalCovariate:
        for name in ("mean", "phase_h", "centre"):
            if not np.isfinite(getattr(self, name)):
                raise ValueError(f"`{name}` must be finite, got {getattr(self, name)}")
        return self

    def value(self, t_h: np.ndarray) -> np.ndarray:
        """The covariate at working hours ``t_h`` of the process."""
        t = np.asarray(t_h, dtype=np.float64)
        return self.mean + self.amplitude * np.sin(2 * np.pi * (t + self.phase_h) / self.period_h)

    def z(self, t_h: np.ndarray) -> np.ndarray:
        """The covariate standardised as its effects read it."""
        return (self.value(t_h) - self.centre) / self.scale

    @property
    def active(self) -> bool:
        """Whether it changes the process at all."""
        return self.ageing_rate_per_sd != 0.0 or self.sm_quality_per_sd != 0.0


class FittedFrom(ConfigModel):
    """Where a fitted ageing config came from. No step of the process reads it: it is carried
    so that a plan made on the config can say what it rests on."""

    model_config = ConfigDict(extra="forbid", frozen=True)

    log: str
    """The strut log (or logs) fitted."""
    by: str
    """What fitted it (``hislo fit-ageing``, ``hislo loop --kind log``)."""
    ci95: dict[str, tuple[float, float]] = Field(default_factory=dict)
    """95 % intervals of the fitted values (estimation uncertainty; the draws above are fixed
    at the point estimates)."""
    effects_admitted: tuple[str, ...] = ()
    """The effects the loop admitted, by the loop's names."""
    not_carried: tuple[str, ...] = ()
    """What the fit found that this config cannot hold, each with the reason."""
    notes: tuple[str, ...] = ()


EFFECT_FIELDS: dict[str, Any] = {
    "sm_quality_drift_per_sm": 0.0,
    "shock_rate_age_exponent": 1.0,
    "shock_rate_reference_h": 10_000.0,
    "covariate": None,
}
"""The fields of the effects the closed loop can admit, at their values that leave the
source's model (so a config without them dumps, and fingerprints, as before they existed)."""


class AgeingConfig(ConfigModel):
    """The whole stochastic ageing process of one strut (or of a truck's four struts together).

    Defaults are the calibration in ``configs/ageing.yaml`` (see the note there and
    ``docs/ageing.md``): the source's solution No. 36 with the 95 % spreads of its Table 5.6,
    plus a Kijima type I virtual age so that the mean PI under 40-hour SM follows Table 6.4.
    """

    model_config = ConfigDict(extra="forbid", frozen=True)

    a: ParamDist = ParamDist.from_ci95(SOLUTION_36["a"], *TABLE_5_6_CI95["a"], "lognormal")
    b: ParamDist = ParamDist.from_ci95(SOLUTION_36["b"], *TABLE_5_6_CI95["b"], "normal")
    c: ParamDist = ParamDist.from_ci95(SOLUTION_36["c"], *TABLE_5_6_CI95["c"], "lognormal")
    d: ParamDist = ParamDist.from_ci95(SOLUTION_36["d"], *TABLE_5_6_CI95["d"], "normal")
    sm: Restoration = Restoration(
        amount=ParamDist.from_ci95(CALIBRATED_CSM, *TABLE_5_6_CI95["csm"], "lognormal")
    )
    cm: Restoration = Restoration(
        amount=ParamDist.from_ci95(SOLUTION_36["ccm"], *TABLE_5_6_CI95["ccm"], "lognormal")
    )
    virtual_age_factor: float = Field(default=CALIBRATED_VIRTUAL_AGE_FACTOR, ge=0.0, le=1.0)
    """Kijima type I factor q: each SM or CM leaves q times the cycle's hours on the ageing clock.

    0 is the source's model (every ageing cycle starts from scratch); 1 never rejuvenates."""
    shock_rate_per_h: float = Field(default=2.0 / 581.0, ge=0.0, le=1.0)
    """Homogeneous Poisson rate of shocks per working hour (per strut when independent)."""
    pi_max: float = Field(default=1.0, ge=1.0, le=1.5)
    """Highest PI maintenance can reach (above 1 only for ``better_than_new``)."""
    independent_struts: bool = False
    """False: one PI for the truck, applied to all four struts (the source). True: four."""
    max_pending_shocks: int = Field(default=8, ge=1, le=64)
    """Concurrent unrepaired shock cycles tracked per strut; later ones count but add no damage
    (by then the strut is far below any failure floor)."""

    # -- effects beyond the source's model (what the closed loop on a strut log can admit) ---
    sm_quality_drift_per_sm: float = Field(default=0.0, ge=-0.05, le=0.05)
    """The k-th SM since the last rebuild (k from 0) gives back ``(1 + drift k)`` times its
    amount, never less than nothing (``hislo loop --kind log``'s
    ``drifting_maintenance_quality``)."""
    shock_rate_age_exponent: float = Field(default=1.0, ge=0.2, le=5.0)
    """beta of a power-law shock process in the hours ``s`` since the last rebuild: expected
    shocks ``shock_rate_per_h * T * (s / T)**beta`` by age ``s``, ``T`` the
    ``shock_rate_reference_h`` (1: the homogeneous Poisson process; above 1 shocks come
    faster as the strut ages; ``age_dependent_shock_rate``)."""
    shock_rate_reference_h: float = Field(default=10_000.0, gt=0.0)
    """``T`` above: the age up to which ``shock_rate_per_h`` is the mean rate (a fitted log's
    length)."""
    covariate: SeasonalCovariate | None = None
    """A seasonal covariate driving the ageing rate and the SM quality (None: none)."""
    fitted_from: FittedFrom | None = None
    """Provenance of a config fitted to a log (read by nothing in the process)."""

    @model_validator(mode="before")
    @classmethod
    def _expand_preset(cls, data: Any) -> Any:
        if isinstance(data, dict) and "preset" in data:
            data = dict(data)
            preset = data.pop("preset")
            ratio = data.pop("preset_ratio", 1.5)
            if not isinstance(preset, str):
                raise ValueError(f"`preset` must be a preset's name, got {preset!r}")
            if isinstance(ratio, bool) or not isinstance(ratio, int | float):
                raise ValueError(f"`preset_ratio` must be a number above 1, got {ratio!r}")
            try:
                expanded = quality_preset(preset, ratio)
            except ValueError as e:
                raise ValueError(f"`preset`: {e}") from e
            for key in ("sm", "cm"):
                if key in data:
                    raise ValueError(f"give either `preset` or `{key}`, not both")
            data.update(expanded)
        return data

    @model_validator(mode="after")
    def _check(self) -> AgeingConfig:
        # eq 4.2 and 4.4: rates must increase within a cycle, so the exponents exceed 1.
        for name in ("b", "d"):
            p: ParamDist = getattr(self, name)
            if p.value <= 1.0:
                raise ValueError(f"`{name}.value` must exceed 1 (eq 4.2/4.4), got {p.value}")
            # Draws at 1 or below break eq 4.2/4.4: a normal's six-sigma tail, a uniform's
            # lower end. (A lognormal's tail is left to the draws: fitted spreads reach it.)
            floor = p.value - 6 * p.spread if p.dist == "normal" else p.lowest()
            if p.dist in ("normal", "uniform") and floor <= 1.0:
                raise ValueError(
                    f"`{name}.spread` {p.spread} lets draws fall to 1 or below; "
                    "use a smaller spread"
                )
        for name in ("a", "c"):
            p = getattr(self, name)
            if p.lowest() < 0 or p.value <= 0:
                raise ValueError(f"`{name}` must be positive (use lognormal for spread), got {p}")
        quality_effect = self.sm_quality_drift_per_sm != 0.0 or (
            self.covariate is not None and self.covariate.sm_quality_per_sd != 0.0
        )
        if quality_effect and self.sm.mode == "renew":
            raise ValueError(
                "`sm.mode` renew gives back all loss whatever its quality: an SM-quality effect "
                "(`sm_quality_drift_per_sm`, `covariate.sm_quality_per_sd`) needs `absolute` or "
                "`relative`"
            )
        return self

    @property
    def effects(self) -> dict[str, Any]:
        """The effects beyond the source's model that this config sets (name: value)."""
        out = {k: getattr(self, k) for k, off in EFFECT_FIELDS.items() if getattr(self, k) != off}
        if self.shock_rate_age_exponent == 1.0:
            out.pop("shock_rate_reference_h", None)  # no power law: its reference reads nothing
        if self.covariate is not None and not self.covariate.active:
            out.pop("covariate")
        return out

    def source_dump(self) -> dict[str, Any]:
        """:meth:`model_dump` without the effect fields left at their off values: what a
        digest of the config reads, the same as before the effects existed."""
        dump = self.model_dump()
        dump.pop("fitted_from")  # provenance: no step reads it
        for key, off in EFFECT_FIELDS.items():
            if getattr(self, key) == off:
                dump.pop(key)
        return dump

    @property
    def n_struts(self) -> int:
        """Number of independent PI processes per truck (1 or 4)."""
        return 4 if self.independent_struts else 1

    def draws(self) -> tuple[ParamDist, ...]:
        """Every parameter drawn per cycle or per shock (``a, b, c, d`` and the SM and CM
        amounts): the ones :meth:`deterministic` fixes."""
        return (self.a, self.b, self.c, self.d, self.sm.amount, self.cm.amount)

    def deterministic(self) -> AgeingConfig:
        """The same process with every draw fixed at its centre value (the source's case i)."""

        def fix(p: ParamDist) -> ParamDist:
            return ParamDist(value=p.value)

        return self.model_copy(
            update={
                "a": fix(self.a),
                "b": fix(self.b),
                "c": fix(self.c),
                "d": fix(self.d),
                "sm": self.sm.model_copy(update={"amount": fix(self.sm.amount)}),
                "cm": self.cm.model_copy(update={"amount": fix(self.cm.amount)}),
            }
        )


def load_ageing_config(path: str | Path) -> AgeingConfig:
    """Read and validate an ageing YAML file (see ``configs/ageing.yaml``)."""
    return load_yaml_model(path, AgeingConfig)
