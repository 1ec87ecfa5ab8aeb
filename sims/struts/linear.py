"""From strut condition to strut parameters: the link between ageing and the truck.

The source's link (sections 4.1.1 and 6.4.1) is one-to-one: a PI drop of x % lowers each strut's
spring rate by x % and raises its damping coefficient by x %. That link is kept a replaceable
function (:data:`PiToStruts`): a physical strut model can map gas and oil loss to k and c instead.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass

import numpy as np

STRUT_NAMES: tuple[str, ...] = ("front_left", "front_right", "rear_left", "rear_right")
"""Strut order used by every array with a strut axis."""

# CAT 793D nominal strut parameters (source Table 6.1).
K_FRONT_N_PER_M = 1.327e7
K_REAR_N_PER_M = 1.927e7
C_FRONT_N_S_PER_M = 1.224e6
C_REAR_N_S_PER_M = 1.596e6

NOMINAL_K_N_PER_M = np.array([K_FRONT_N_PER_M, K_FRONT_N_PER_M, K_REAR_N_PER_M, K_REAR_N_PER_M])
NOMINAL_C_N_S_PER_M = np.array(
    [C_FRONT_N_S_PER_M, C_FRONT_N_S_PER_M, C_REAR_N_S_PER_M, C_REAR_N_S_PER_M]
)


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
