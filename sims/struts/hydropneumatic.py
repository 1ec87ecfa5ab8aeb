"""Strut models: from strut parameters or physical condition to MuJoCo joint properties.

Each strut is a slide joint between the frame and its wheel; ``q`` is compression (m) from the
design position of a new strut under the empty truck. MuJoCo 4 takes polynomial stiffness and
damping on a joint, ``-(k1 w + k2 w^2 + k3 w^3)`` with ``w = q - springref`` and
``-(c1 v + c2 v |v|)``, so both models stay callback-free (and usable with ``mujoco.rollout``).

- ``linear``: the source's parameterisation, a spring rate ``k`` and damping coefficient ``c``.
- ``hydropneumatic``: a polytropic nitrogen spring ``F(s) = A p_ref (V_full / V(s))^n`` (eq 3.13),
  whose rate ``n F A / V`` (eq 3.18-3.19) grows with the load and falls with gas temperature;
  laminar (``c1``, eq 3.22-3.23) and orifice (``c2 v|v|``, eq 3.24-3.25) damping; elastomer end
  stops (joint limits). Its ageing states are physical: nitrogen lost (the strut sags and
  stiffens), oil lost (the strut sags), damping orifice worn (less orifice damping).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from hislo.sims.struts.linear import NOMINAL_K_N_PER_M, STRUT_NAMES, StrutParameters
from hislo.sims.truck.config import HydropneumaticStrut


@dataclass(frozen=True)
class StrutJoint:
    """MuJoCo properties of one strut joint."""

    stiffness: tuple[float, float, float]
    damping: tuple[float, float]
    springref: float
    range_m: tuple[float, float] | None = None
    limit_stiffness_n_per_m: float = 0.0
    limit_damping_n_s_per_m: float = 0.0
    static_q_m: float = 0.0
    """Where the strut carries its expected static load: the equilibrium solver starts here."""

    def force_n(self, q: np.ndarray | float) -> np.ndarray:
        """Spring force (compression positive) at joint position ``q``."""
        w = np.asarray(q) - self.springref
        k1, k2, k3 = self.stiffness
        return k1 * w + k2 * w**2 + k3 * w**3

    def rate_n_per_m(self, q: np.ndarray | float) -> np.ndarray:
        """Spring rate dF/dq at joint position ``q``."""
        w = np.asarray(q) - self.springref
        k1, k2, k3 = self.stiffness
        return k1 + 2 * k2 * w + 3 * k3 * w**2


def linear_joints(struts: StrutParameters, static_load_n: np.ndarray) -> list[StrutJoint]:
    """Linear struts whose free length puts a new strut at ``q = 0`` under ``static_load_n``.

    The free length is a property of the strut, not of its age: a softer strut sags further.
    """
    k = np.asarray(struts.k_n_per_m, dtype=np.float64).reshape(4)
    c = np.asarray(struts.c_n_s_per_m, dtype=np.float64).reshape(4)
    load = np.asarray(static_load_n, dtype=np.float64)
    free = -load / NOMINAL_K_N_PER_M
    return [
        StrutJoint(
            stiffness=(float(k[i]), 0.0, 0.0),
            damping=(float(c[i]), 0.0),
            springref=float(free[i]),
            static_q_m=float(free[i] + load[i] / k[i]),
        )
        for i in range(4)
    ]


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
            ("gas_mass_fraction", 0.2, 1.2),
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


def condition_from_pi(
    pi: np.ndarray | float, loss_shock: np.ndarray | float = 0.0
) -> StrutCondition:
    """A physical condition for a PI, for runs driven by the PI ageing process.

    The stated assumption (docs/truck.md): type I loss is nitrogen loss, one PI point per
    per cent of charge (PI 0.9 = 90 % of the nitrogen left); shock damage wears the orifice,
    one PI point per 2 % of diameter. Oil loss is left at 0.
    """
    p = np.broadcast_to(np.asarray(pi, dtype=np.float64).reshape(-1), (4,))
    shock = np.broadcast_to(np.asarray(loss_shock, dtype=np.float64).reshape(-1), (4,))
    return StrutCondition(
        gas_mass_fraction=np.clip(p + shock, 0.2, 1.2),
        oil_loss_m3=np.zeros(4),
        orifice_wear=np.clip(2.0 * shock, 0.0, 1.0),
    )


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
