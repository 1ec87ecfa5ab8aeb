"""The ``linear`` strut model: a spring rate ``k`` and a damping coefficient ``c`` per strut.

The source's link from ageing to struts (sections 4.1.1 and 6.4.1) is one-to-one: a PI drop of
x % lowers each strut's spring rate by x % and raises its damping coefficient by x %
(:func:`one_to_one`). The model's state is the truck's PI.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass

import numpy as np

from hislo.sims.struts.base import (
    NOMINAL_C_N_S_PER_M,
    NOMINAL_K_N_PER_M,
    STRUT_NAMES,
    FirstAxis,
    StrutJoint,
    StrutLoads,
)

__all__ = [
    "NOMINAL_C_N_S_PER_M",
    "NOMINAL_K_N_PER_M",
    "NOMINAL_STRUTS",
    "STRUT_NAMES",
    "LinearStrutModel",
    "StrutParameters",
    "linear_joints",
    "one_to_one",
]


@dataclass(frozen=True)
class StrutParameters:
    """Linear strut parameters, arrays whose last axis is :data:`STRUT_NAMES` (4).

    :param k_n_per_m: spring rate of each strut, N/m.
    :param c_n_s_per_m: damping coefficient of each strut, N s/m.
    """

    k_n_per_m: np.ndarray
    c_n_s_per_m: np.ndarray

    def __post_init__(self) -> None:
        for name in ("k_n_per_m", "c_n_s_per_m"):
            arr = np.asarray(getattr(self, name), dtype=np.float64)
            if arr.shape[-1:] != (4,):
                raise ValueError(
                    f"`{name}` needs a last axis of 4 struts {STRUT_NAMES}, got shape {arr.shape}"
                )
            if not np.all(np.isfinite(arr)) or np.any(arr <= 0):
                raise ValueError(f"`{name}` must be finite and positive, got {arr}")
            object.__setattr__(self, name, arr)

    def by_name(self) -> dict[str, tuple[float, float]]:
        """``{strut: (k, c)}`` for a single truck."""
        if self.k_n_per_m.ndim != 1:
            raise ValueError("by_name() is for one truck; index the arrays first")
        return {
            n: (float(k), float(c))
            for n, k, c in zip(STRUT_NAMES, self.k_n_per_m, self.c_n_s_per_m, strict=True)
        }


NOMINAL_STRUTS = StrutParameters(NOMINAL_K_N_PER_M, NOMINAL_C_N_S_PER_M)

PiToStruts = Callable[[np.ndarray], StrutParameters]
"""Maps PI with a last axis of 1 (one PI per truck) or 4 (per strut) to strut parameters."""


def one_to_one(pi: np.ndarray | float) -> StrutParameters:
    """The source's mapping: ``k = k_nominal * PI``, ``c = c_nominal * (2 - PI)``.

    :param pi: PI, any shape whose last axis is 1 or 4 (a scalar means one truck).
    """
    p = np.asarray(pi, dtype=np.float64)
    if p.ndim == 0:
        p = p[None]
    if p.shape[-1] not in (1, 4):
        raise ValueError(f"PI needs a last axis of 1 (truck) or 4 (struts), got shape {p.shape}")
    if np.any(~np.isfinite(p)) or np.any(p <= 0) or np.any(p > 1.5):
        raise ValueError(f"PI must lie in (0, 1.5], got {p}")
    return StrutParameters(NOMINAL_K_N_PER_M * p, NOMINAL_C_N_S_PER_M * (2.0 - p))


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


PI_TABLE_MIN = 0.3
"""Lowest PI of the default seat-metric table (a strut there is far past any failure floor)."""
PI_TABLE_NODES = 25
"""PI nodes of the default table, at Chebyshev points of ``[PI_TABLE_MIN, 1]``."""


class LinearStrutModel:
    """Linear struts driven by the source's one-to-one PI mapping (state: the truck's PI)."""

    name = "linear"
    params_section: str | None = None
    """No parameters beyond the variant's k and c (and the nominal values of Table 6.1)."""
    state_axes: tuple[str, ...] = ("pi",)
    variant_fields: tuple[str, ...] = ("k_n_per_m", "c_n_s_per_m")
    first_axis = FirstAxis(shock_gain=0.0)
    seat_trend = (
        "with the source's one-to-one mapping ageing softens the springs and stiffens the "
        "dampers; softer struts in series with the stiff tyres stroke more and their dampers "
        "dissipate more, so the seat RMS falls with age (docs/truck.md)"
    )

    def state(self, pi: np.ndarray, loss_shock: np.ndarray | float = 0.0) -> np.ndarray:
        """``(n, 1)``: the PI itself (the one-to-one mapping does not see shock damage apart)."""
        return np.asarray(pi, dtype=np.float64).reshape(-1, 1)

    def variant(self, state_row: np.ndarray) -> StrutParameters:
        """Four struts at one truck-level PI."""
        return one_to_one(np.asarray(state_row, dtype=np.float64).reshape(1))

    def variant_from_fields(self, values: dict[str, np.ndarray]) -> StrutParameters:
        """Struts from per-strut ``k_n_per_m`` and ``c_n_s_per_m``."""
        return StrutParameters(np.asarray(values["k_n_per_m"]), np.asarray(values["c_n_s_per_m"]))

    def new_variant(self) -> StrutParameters:
        """Four new struts (Table 6.1)."""
        return NOMINAL_STRUTS

    def context(self, params: None, loads: StrutLoads) -> np.ndarray:
        """The design loads: they fix each strut's free length (``params``: none)."""
        return loads.design_load_n

    def joints(self, variant: object, context: np.ndarray) -> list[StrutJoint]:
        """Linear joints (see :func:`linear_joints`)."""
        if not isinstance(variant, StrutParameters):
            raise ValueError("the linear strut model takes StrutParameters (k, c per strut)")
        return linear_joints(variant, context)

    def table_nodes(self) -> tuple[np.ndarray, ...]:
        """Chebyshev points of ``[PI_TABLE_MIN, 1]`` (dense near both ends, where splines ring)."""
        k = np.arange(PI_TABLE_NODES)
        half_cos = (1 - np.cos(np.pi * k / (PI_TABLE_NODES - 1))) / 2
        nodes = PI_TABLE_MIN + (1 - PI_TABLE_MIN) * half_cos
        return (np.sort(nodes),)

    def columns(self, states: np.ndarray) -> dict[str, np.ndarray]:
        """``k_<strut>`` (N/m) and ``c_<strut>`` (N s/m) of every row."""
        struts = one_to_one(np.asarray(states, dtype=np.float64).reshape(-1, 1))
        out: dict[str, np.ndarray] = {}
        for i, name in enumerate(STRUT_NAMES):
            out[f"k_{name}"] = struts.k_n_per_m[:, i]
            out[f"c_{name}"] = struts.c_n_s_per_m[:, i]
        return out
