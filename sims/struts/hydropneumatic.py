"""The ``hydropneumatic`` strut model: nitrogen spring, oil damper, end stops.

A polytropic nitrogen spring ``F(s) = A p_ref (V_full / V(s))^n`` (eq 3.13), whose rate
``n F A / V`` (eq 3.18-3.19) grows with the load and falls with gas temperature; laminar (``c1``,
eq 3.22-3.23) and orifice (``c2 v|v|``, eq 3.24-3.25) damping; elastomer end stops (joint
limits). Its ageing states are physical: nitrogen lost (the strut sags and stiffens), oil lost
(the strut sags), damping orifice worn (less orifice damping). The state of a truck is the row
``(gas_mass_fraction, oil_loss_m3, orifice_wear)``, all four struts alike.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from pydantic import Field, PositiveFloat

from hislo.sims.struts.base import (
    NOMINAL_C_N_S_PER_M,
    STRUT_NAMES,
    FirstAxis,
    StrutJoint,
    StrutLoads,
    StrutParams,
)


class HydropneumaticStrut(StrutParams):
    """Gas-over-oil strut: polytropic nitrogen spring, laminar and orifice damping, bump stops.

    Geometry is sized so that a new strut at the empty truck's static load sits at
    ``design_stroke_m`` and matches the source's rate and damping (Table 6.1) there. The truck
    config holds it as its ``hydropneumatic:`` section (``configs/truck.yaml``).
    """

    polytropic_index: float = Field(default=1.3, ge=1.0, le=1.67)
    """Between isothermal (1) and adiabatic nitrogen (1.4); 1.3 for loading-rate motion."""
    piston_area_front_m2: PositiveFloat = 0.0314
    """200 mm bore (class value)."""
    piston_area_rear_m2: PositiveFloat = 0.0491
    """250 mm bore."""
    stroke_m: PositiveFloat = 0.32
    """Full extension to full compression."""
    design_stroke_m: PositiveFloat = 0.10
    """Stroke of a new strut under the empty truck: room for the load and the pass."""
    design_gas_column_m: PositiveFloat = 0.12
    """Gas volume / piston area of a new strut under the empty truck (assumption, class value).
    Table 6.1's rates would need a 3 cm column (n F / k), shorter than a HISLO stroke:
    docs/truck.md."""
    fit_half_window_m: PositiveFloat = 0.03
    """Half-width of the stroke window over which the cubic spring is fitted to the gas law."""
    gas_temperature_k: PositiveFloat = 313.15
    """Gas temperature of this run (40 C in service); warmer gas is softer (P0 V0 = m R T)."""
    design_temperature_k: PositiveFloat = 313.15
    """Temperature at which a new strut matches Table 6.1's rate."""
    oil_density_kg_m3: PositiveFloat = 870.0
    oil_viscosity_m2_s: PositiveFloat = 4.6e-5
    """ISO VG 46 at 40 C."""
    laminar_share: float = Field(default=0.3, ge=0, le=1)
    """Share of the Table 6.1 damping at the reference velocity given by the laminar throttle."""
    reference_velocity_m_s: PositiveFloat = 0.1
    """Strut velocity at which laminar + orifice damping equal Table 6.1's coefficient."""
    discharge_coefficient: float = Field(default=0.7, gt=0, le=1)
    bump_stop_n_per_m: PositiveFloat = 5.0e7
    """Elastomer end stop, acting beyond either end of the stroke (MuJoCo joint limit)."""
    bump_stop_n_s_per_m: float = Field(default=2.0e5, ge=0)


GAS_FRACTION_RANGE = (0.2, 1.2)
"""Nitrogen fractions :class:`StrutCondition` accepts."""


@dataclass(frozen=True)
class StrutCondition:
    """Physical condition of the four struts (arrays in :data:`STRUT_NAMES` order).

    :param gas_mass_fraction: nitrogen left, 1 = full charge.
    :param oil_loss_m3: oil volume lost.
    :param orifice_wear: relative growth of the damping orifice diameter (0 = new).
    """

    gas_mass_fraction: np.ndarray
    oil_loss_m3: np.ndarray
    orifice_wear: np.ndarray

    def __post_init__(self) -> None:
        for name, low, high in (
            ("gas_mass_fraction", *GAS_FRACTION_RANGE),
            ("oil_loss_m3", 0.0, 0.05),
            ("orifice_wear", 0.0, 1.0),
        ):
            arr = np.broadcast_to(np.asarray(getattr(self, name), dtype=np.float64), (4,)).copy()
            if not np.all(np.isfinite(arr)) or np.any(arr < low) or np.any(arr > high):
                raise ValueError(
                    f"`{name}` must lie in [{low}, {high}] for every strut {STRUT_NAMES}, got {arr}"
                )
            object.__setattr__(self, name, arr)

    @classmethod
    def new(cls) -> StrutCondition:
        """Four new struts."""
        return cls(np.ones(4), np.zeros(4), np.zeros(4))

    def as_array(self) -> np.ndarray:
        """(3, 4): gas fraction, oil loss, orifice wear."""
        return np.stack([self.gas_mass_fraction, self.oil_loss_m3, self.orifice_wear])


def condition_state(pi: np.ndarray, loss_shock: np.ndarray | float = 0.0) -> np.ndarray:
    """The link from the PI process to physical condition, as rows ``(gas, oil, wear)``.

    The stated assumption (docs/truck.md): type I loss is nitrogen loss, one PI point per
    per cent of charge (PI 0.9 = 90 % of the nitrogen left); shock damage wears the orifice,
    one PI point per 2 % of diameter. Oil loss is left at 0. Values are kept inside what
    :class:`StrutCondition` accepts.

    :param pi: PI values, any shape (flattened to rows).
    :param loss_shock: shock loss, broadcast against ``pi``.
    """
    p = np.asarray(pi, dtype=np.float64).reshape(-1)
    shock = np.broadcast_to(np.asarray(loss_shock, dtype=np.float64).reshape(-1), p.shape)
    return np.column_stack(
        [np.clip(p + shock, *GAS_FRACTION_RANGE), np.zeros_like(p), np.clip(2.0 * shock, 0.0, 1.0)]
    )


def condition_from_pi(
    pi: np.ndarray | float, loss_shock: np.ndarray | float = 0.0
) -> StrutCondition:
    """A physical condition of four struts for a PI (one value, or one per strut); see
    :func:`condition_state`."""
    p = np.broadcast_to(np.asarray(pi, dtype=np.float64).reshape(-1), (4,))
    shock = np.broadcast_to(np.asarray(loss_shock, dtype=np.float64).reshape(-1), (4,))
    gas, oil, wear = condition_state(p, shock).T
    return StrutCondition(gas_mass_fraction=gas, oil_loss_m3=oil, orifice_wear=wear)


def _gas_force(
    cfg: HydropneumaticStrut,
    area: float,
    p_ref: float,
    v_full: float,
    oil_loss: float,
    s: np.ndarray | float,
) -> np.ndarray:
    volume = v_full + oil_loss - area * np.asarray(s)
    return area * p_ref * (v_full / volume) ** cfg.polytropic_index


@dataclass(frozen=True)
class GasSpring:
    """The sized nitrogen spring of one strut (new, at service temperature)."""

    area_m2: float
    v_full_m3: float
    p_ref_pa: float


def size_gas_springs(cfg: HydropneumaticStrut, static_load_n: np.ndarray) -> list[GasSpring]:
    """Size each strut so a new one carries its static load at the design stroke.

    The gas column there is ``design_gas_column_m``; full extension adds ``A s_d``; the charge
    follows from ``p V^n`` being constant along the curve.
    """
    springs = []
    for i in range(4):
        area = cfg.piston_area_front_m2 if i < 2 else cfg.piston_area_rear_m2
        f = float(static_load_n[i])
        v_d = cfg.design_gas_column_m * area
        v_full = v_d + area * cfg.design_stroke_m
        p_ref = f / area * (v_d / v_full) ** cfg.polytropic_index
        springs.append(GasSpring(area, v_full, p_ref))
    return springs


def hydropneumatic_joints(
    cfg: HydropneumaticStrut,
    springs: list[GasSpring],
    condition: StrutCondition,
    c_nominal: np.ndarray,
    expansion_load_n: np.ndarray,
) -> list[StrutJoint]:
    """Joint properties of four hydro-pneumatic struts in a given condition.

    The gas curve is fitted by a least-squares cubic over a stroke window centred where it
    carries ``expansion_load_n`` (the middle of the event's load range), then shifted so
    MuJoCo's polynomial (no constant term) reproduces it; end stops bound the stroke.
    """
    n = cfg.polytropic_index
    joints = []
    for i, spring in enumerate(springs):
        # p_ref scales with m T (ideal gas at the reference volume).
        scale = condition.gas_mass_fraction[i] * cfg.gas_temperature_k / cfg.design_temperature_k
        p_ref = spring.p_ref_pa * scale
        oil = float(condition.oil_loss_m3[i])
        area = spring.area_m2
        f_r = float(expansion_load_n[i])
        # Stroke where the gas carries f_r: V = V_full (A p_ref / f_r)^(1/n).
        v_r = spring.v_full_m3 * (area * p_ref / f_r) ** (1.0 / n)
        s_r = (spring.v_full_m3 + oil - v_r) / area
        # Least-squares cubic through the gas law over the stroke window (kept inside the gas
        # column, where the law is finite), in u = s - s_r.
        half = min(cfg.fit_half_window_m, 0.8 * v_r / area)
        u = np.linspace(-half, half, 61)
        force = _gas_force(cfg, area, p_ref, spring.v_full_m3, oil, s_r + u)
        k3, k2, k1, f0 = np.polyfit(u, force, 3)
        # MuJoCo's polynomial has no constant term: shift its origin to the fit's zero crossing.
        roots = np.roots([k3, k2, k1, f0])
        real = roots[np.abs(roots.imag) < 1e-9].real
        u_star = float(real[np.argmin(np.abs(real + f0 / k1))])
        k1p = k1 + 2 * k2 * u_star + 3 * k3 * u_star**2
        k2p = k2 + 3 * k3 * u_star
        q_r = s_r - cfg.design_stroke_m
        c_nom = float(c_nominal[i])
        c1 = cfg.laminar_share * c_nom
        c2 = (1 - cfg.laminar_share) * c_nom / cfg.reference_velocity_m_s
        c2 /= (1.0 + condition.orifice_wear[i]) ** 4  # orifice resistance goes as d^-4
        joints.append(
            StrutJoint(
                stiffness=(k1p, k2p, k3),
                damping=(c1, c2),
                springref=q_r + u_star,
                range_m=(-cfg.design_stroke_m, cfg.stroke_m - cfg.design_stroke_m),
                limit_stiffness_n_per_m=cfg.bump_stop_n_per_m,
                limit_damping_n_s_per_m=cfg.bump_stop_n_s_per_m,
                static_q_m=q_r,
            )
        )
    return joints


def gas_force_n(
    cfg: HydropneumaticStrut,
    spring: GasSpring,
    gas_mass_fraction: float,
    oil_loss_m3: float,
    stroke_m: np.ndarray | float,
) -> np.ndarray:
    """The exact polytropic gas force at a stroke (for checks of the polynomial)."""
    return _gas_force(
        cfg,
        spring.area_m2,
        spring.p_ref_pa * gas_mass_fraction,
        spring.v_full_m3,
        oil_loss_m3,
        stroke_m,
    )


def implied_damper_geometry(
    cfg: HydropneumaticStrut, area_m2: float, c1: float, c2: float
) -> dict[str, float]:
    """What laminar and orifice coefficients mean physically (eq 3.22-3.25).

    ``c1 = A^2 rho nu K_D`` with ``K_D = 128 l / (pi d^4)``; ``c2 = A^3 K_B`` with
    ``K_B = 8 rho / (alpha^2 pi^2 d^4)``, so the orifice diameter is
    ``(8 rho A^3 / (alpha^2 pi^2 c2))^(1/4)``.
    """
    rho, nu, alpha = cfg.oil_density_kg_m3, cfg.oil_viscosity_m2_s, cfg.discharge_coefficient
    k_d = c1 / (area_m2**2 * rho * nu)
    d_orifice = (8 * rho * area_m2**3 / (alpha**2 * np.pi**2 * c2)) ** 0.25
    return {"laminar_K_D_per_m3": float(k_d), "orifice_diameter_m": float(d_orifice)}


CONDITION_RANGES: dict[str, tuple[float, float]] = {
    "gas_mass_fraction": (0.5, 1.0),
    "oil_loss_m3": (0.0, 0.002),
    "orifice_wear": (0.0, 0.5),
}
"""The default table's ranges: inside them no strut reaches its end stop during the event;
beyond them the response has kinks (stop contact) that a cubic table cannot follow."""
TABLE_GRID: tuple[int, int, int] = (11, 5, 7)
"""Nodes per condition axis of the default table (evenly spaced)."""


@dataclass(frozen=True)
class HydropneumaticContext:
    """What the joints of one truck's hydro-pneumatic struts need: the sized gas springs."""

    config: HydropneumaticStrut
    springs: list[GasSpring]
    expansion_load_n: np.ndarray


class HydropneumaticStrutModel:
    """Physical hydro-pneumatic struts (state: nitrogen fraction, oil lost, orifice wear)."""

    name = "hydropneumatic"
    params_section: str | None = "hydropneumatic"
    """:class:`HydropneumaticStrut`, the truck config's ``hydropneumatic:`` section."""
    state_axes: tuple[str, ...] = ("gas_mass_fraction", "oil_loss_m3", "orifice_wear")
    variant_fields: tuple[str, ...] = ("gas_mass_fraction", "oil_loss_m3", "orifice_wear")
    first_axis = FirstAxis(shock_gain=1.0, low=GAS_FRACTION_RANGE[0], high=GAS_FRACTION_RANGE[1])
    """:func:`condition_state`'s nitrogen fraction."""
    seat_trend = (
        "nitrogen lost with age stiffens the gas spring (the strut sags into a shorter gas "
        "column) and shock damage wears the orifice, so the seat RMS rises with age "
        "(docs/truck.md)"
    )

    def state(self, pi: np.ndarray, loss_shock: np.ndarray | float = 0.0) -> np.ndarray:
        """``(n, 3)`` rows from PI and shock loss (see :func:`condition_state`)."""
        return condition_state(pi, loss_shock)

    def variant(self, state_row: np.ndarray) -> StrutCondition:
        """Four struts alike in the condition ``(gas, oil, wear)``."""
        g, o, w = np.asarray(state_row, dtype=np.float64).reshape(3)
        return StrutCondition(np.full(4, g), np.full(4, o), np.full(4, w))

    def variant_from_fields(self, values: dict[str, np.ndarray]) -> StrutCondition:
        """A condition from per-strut arrays of the three fields."""
        return StrutCondition(*(np.asarray(values[f]) for f in self.variant_fields))

    def new_variant(self) -> StrutCondition:
        """Four new struts."""
        return StrutCondition.new()

    def context(self, params: HydropneumaticStrut, loads: StrutLoads) -> HydropneumaticContext:
        """Gas springs sized so new struts carry the design load at the design stroke."""
        return HydropneumaticContext(
            params, size_gas_springs(params, loads.design_load_n), loads.expansion_load_n
        )

    def joints(self, variant: object, context: HydropneumaticContext) -> list[StrutJoint]:
        """Hydro-pneumatic joints (see :func:`hydropneumatic_joints`)."""
        if not isinstance(variant, StrutCondition):
            raise ValueError(
                "the hydropneumatic strut model takes a StrutCondition "
                "(gas, oil, orifice per strut)"
            )
        return hydropneumatic_joints(
            context.config, context.springs, variant, NOMINAL_C_N_S_PER_M, context.expansion_load_n
        )

    def table_nodes(self) -> tuple[np.ndarray, ...]:
        """Evenly spaced nodes over :data:`CONDITION_RANGES` (:data:`TABLE_GRID` per axis)."""
        return tuple(
            np.linspace(*CONDITION_RANGES[a], n)
            for a, n in zip(self.state_axes, TABLE_GRID, strict=True)
        )

    def columns(self, states: np.ndarray) -> dict[str, np.ndarray]:
        """The condition of every row, one column per axis."""
        s = np.atleast_2d(np.asarray(states, dtype=np.float64))
        return {a: s[:, i] for i, a in enumerate(self.state_axes)}
