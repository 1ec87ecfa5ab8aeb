"""Daily exposure of the operator from HISLO events, composed as ISO 2631-1 composes it.

The truck model scores one HISLO event per working hour over its metric window (10 s): the
event's frequency-weighted vertical acceleration ``aw`` and its vibration dose value ``VDV``.
An operator's day is ``shift_h`` working hours; its exposures are

- ``A(8) = sqrt(sum_i aw_i^2 T_i / 8 h)``: the energy-equivalent daily value, over the events'
  windows plus, optionally, a stated haul-road background ``aw_bg`` over the rest of the day;
- ``VDV_day = (sum_i VDV_i^4)^(1/4)``: the fourth-power dose, the metric ISO 2631-1 prefers for
  shocks, with the background's estimated VDV ``(1.4 aw_bg)^4 T`` (ISO 2631-1 eVDV)

and both are compared with the EU Directive 2002/44/EC daily action values (A(8) 0.5 m/s²,
VDV 9.1 m/s^1.75). A 10-s HISLO event compared with the 8-hour A(8) action value, as the env's
old ``hours_above_action`` did, compares a peak with a daily average.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from hislo.sims.wbv.iso2631 import A8_ACTION_M_S2, VDV_ACTION_M_S175

A8_REFERENCE_S = 8 * 3600.0
EVDV_FACTOR = 1.4
"""ISO 2631-1 estimated VDV of a steady signal: ``eVDV = 1.4 aw T^(1/4)``."""


@dataclass(frozen=True)
class DailyExposure:
    """How one truck's working hours make an operator's daily exposure.

    :param event_s: seconds of each HISLO event's metric window (the truck's ``window_s``).
    :param shift_h: working hours in one operator's day (an 8-hour shift; the truck works 15 h a
        day, so two operators share it).
    :param background_aw_m_s2: frequency-weighted vertical acceleration of haul-road driving over
        the rest of each working hour (an assumption; 0: HISLO alone).
    """

    event_s: float = 10.0
    shift_h: int = 8
    background_aw_m_s2: float = 0.0

    def __post_init__(self) -> None:
        if not 0 < self.event_s <= 3600:
            raise ValueError(f"`event_s` must lie in (0, 3600], got {self.event_s}")
        if int(self.shift_h) != self.shift_h or self.shift_h < 1:
            raise ValueError(f"`shift_h` must be a whole number of hours >= 1, got {self.shift_h}")
        if not (np.isfinite(self.background_aw_m_s2) and self.background_aw_m_s2 >= 0):
            raise ValueError(
                f"`background_aw_m_s2` must be a finite number >= 0, got {self.background_aw_m_s2}"
            )

    def hour_energy(self, aw_m_s2: np.ndarray) -> np.ndarray:
        """``sum aw^2 T`` of one working hour (m²/s³): the event and the background."""
        rest_s = 3600.0 - self.event_s
        return np.asarray(aw_m_s2) ** 2 * self.event_s + self.background_aw_m_s2**2 * rest_s

    def hour_vdv4(self, vdv_m_s175: np.ndarray) -> np.ndarray:
        """``sum VDV^4`` of one working hour (m⁴/s⁷): the event and the background's eVDV."""
        rest_s = 3600.0 - self.event_s
        return np.asarray(vdv_m_s175) ** 4 + (EVDV_FACTOR * self.background_aw_m_s2) ** 4 * rest_s

    @staticmethod
    def a8(energy: np.ndarray) -> np.ndarray:
        """A(8) (m/s²) of a day's ``sum aw^2 T``."""
        return np.sqrt(np.asarray(energy) / A8_REFERENCE_S)

    @staticmethod
    def vdv(vdv4: np.ndarray) -> np.ndarray:
        """Daily VDV (m/s^1.75) of a day's ``sum VDV^4``."""
        return np.asarray(vdv4) ** 0.25

    def excess_per_hour(self, aw_m_s2: np.ndarray, vdv_m_s175: np.ndarray) -> dict[str, np.ndarray]:
        """A(8) and VDV above the action values per working hour, for a day whose hours are
        all alike (what a per-hour model such as the DP can price): the day's excess / shift_h.
        """
        n = self.shift_h
        a8 = self.a8(n * self.hour_energy(aw_m_s2))
        vdv = self.vdv(n * self.hour_vdv4(vdv_m_s175))
        return {
            "a8_excess": np.maximum(a8 - A8_ACTION_M_S2, 0.0) / n,
            "vdv_excess": np.maximum(vdv - VDV_ACTION_M_S175, 0.0) / n,
        }
