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

from dataclasses import dataclass, field

import numpy as np

from hislo.sims.compiled import entry_point, jit
from hislo.sims.wbv.iso2631 import A8_ACTION_M_S2, VDV_ACTION_M_S175

A8_REFERENCE_S = 8 * 3600.0
EVDV_FACTOR = 1.4
"""ISO 2631-1 estimated VDV of a steady signal: ``eVDV = 1.4 aw T^(1/4)``."""


@dataclass
class OpenDays:
    """The operator day in progress of each truck: its hours so far, ``sum aw^2 T`` (m²/s³)
    and ``sum VDV^4`` (m⁴/s⁷).

    :param n: number of trucks.
    """

    n: int
    hours: np.ndarray = field(init=False)
    energy: np.ndarray = field(init=False)
    vdv4: np.ndarray = field(init=False)

    def __post_init__(self) -> None:
        self.hours = np.zeros(self.n, dtype=np.int64)
        self.energy = np.zeros(self.n)
        self.vdv4 = np.zeros(self.n)

    def restart(self, trucks: np.ndarray) -> None:
        """A new first day for ``trucks`` (an episode starts with one)."""
        self.hours[trucks] = 0
        self.energy[trucks] = 0.0
        self.vdv4[trucks] = 0.0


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

    @property
    def background_energy(self) -> float:
        """The background's ``aw^2 T`` over the rest of a working hour (m²/s³)."""
        return self.background_aw_m_s2**2 * (3600.0 - self.event_s)

    @property
    def background_vdv4(self) -> float:
        """The background's eVDV^4 over the rest of a working hour (m⁴/s⁷)."""
        return (EVDV_FACTOR * self.background_aw_m_s2) ** 4 * (3600.0 - self.event_s)

    def hour_energy(self, aw_m_s2: np.ndarray) -> np.ndarray:
        """``sum aw^2 T`` of one working hour (m²/s³): the event and the background."""
        return np.asarray(aw_m_s2) ** 2 * self.event_s + self.background_energy

    def hour_vdv4(self, vdv_m_s175: np.ndarray) -> np.ndarray:
        """``sum VDV^4`` of one working hour (m⁴/s⁷): the event and the background's eVDV."""
        return np.asarray(vdv_m_s175) ** 4 + self.background_vdv4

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

    def close_days(
        self,
        trucks: np.ndarray,
        n_hours: np.ndarray,
        aw_m_s2: np.ndarray,
        vdv_m_s175: np.ndarray,
        open_days: OpenDays,
    ) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """Add working hours to the trucks' open days; score each day they close.

        A truck's day closes at every ``shift_h``-th hour it has worked since its episode
        began; the hours after its last close stay open in ``open_days`` (updated in place).

        :param trucks: the trucks that worked, ``(n,)`` distinct indices into ``open_days``.
        :param n_hours: hours each worked, ``(n,)``: the first ``n_hours[i]`` of row ``i`` below.
        :param aw_m_s2: each hour's HISLO event aw (m/s²), ``(n, H)``.
        :param vdv_m_s175: each hour's HISLO event VDV (m/s^1.75), ``(n, H)``.
        :return: ``(truck, a8_m_s2, vdv_m_s175)`` of each day closed, the trucks in the order
            given and each truck's days in order.
        """
        aw = np.asarray(aw_m_s2, dtype=np.float64)
        hours = np.asarray(n_hours, dtype=np.int64)
        index = np.asarray(trucks, dtype=np.int64)
        # The loop trusts its indices: check them here, once per call.
        rows = (aw.shape[0],) if aw.ndim == 2 else None
        shapes = (hours.shape, index.shape, np.shape(vdv_m_s175))
        if rows is None or shapes != (rows, rows, aw.shape):
            raise ValueError(
                f"close_days: {len(index)} trucks, {len(hours)} hour counts, aw of shape "
                f"{aw.shape} and VDV of shape {np.shape(vdv_m_s175)}; give one truck and one "
                "count per row of aw and VDV of aw's shape"
            )
        if len(hours) and (hours.min() < 0 or hours.max() > aw.shape[1]):
            raise ValueError(f"close_days: hours worked must lie in 0..{aw.shape[1]}")
        if len(index) and (index.min() < 0 or index.max() >= open_days.n):
            raise ValueError(f"close_days: trucks must lie in 0..{open_days.n - 1}")
        truck, energy, vdv4 = _close_days(
            index,
            hours,
            self.hour_energy(aw),
            self.hour_vdv4(vdv_m_s175),
            open_days.hours,
            open_days.energy,
            open_days.vdv4,
            int(self.shift_h),
        )
        return truck, self.a8(energy), self.vdv(vdv4)

    def score_days(
        self,
        trucks: np.ndarray,
        n_hours: np.ndarray,
        hourly: np.ndarray,
        columns: tuple[int, int],
        open_days: OpenDays,
        *totals: np.ndarray,
    ) -> None:
        """:meth:`close_days` and :func:`tally_days` in one compiled call, the same numbers,
        for a caller whose arguments are right by construction (the maintenance simulation):
        nothing is checked, and the loop reads and writes where the indices say.

        :param hourly: each hour's HISLO event metrics, ``(n, H, M)``, C-ordered float64.
        :param columns: the columns of ``hourly`` that hold aw (m/s²) and VDV (m/s^1.75).
        :param totals: as :func:`tally_days`'s.
        """
        _score_days(
            trucks,
            n_hours,
            hourly,
            columns[0],
            columns[1],
            self.event_s,
            self.background_energy,
            self.background_vdv4,
            open_days.hours,
            open_days.energy,
            open_days.vdv4,
            int(self.shift_h),
            A8_REFERENCE_S,
            A8_ACTION_M_S2,
            VDV_ACTION_M_S175,
            *totals,
        )


@jit
def _closed_day_sums(
    trucks: np.ndarray,
    n_hours: np.ndarray,
    energy: np.ndarray,
    vdv4: np.ndarray,
    open_hours: np.ndarray,
    open_energy: np.ndarray,
    open_vdv4: np.ndarray,
    shift_h: int,
) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """The day sums of :meth:`DailyExposure.close_days` (before the roots), updating the open
    days (indexed by truck) in place.

    Each running sum starts at the row's first hour and adds the open day's sum at each close,
    and a closed day is the difference of two such totals: the order of operations of the
    numpy version this replaced (a cumulative sum, then the open day added), so the same bits.
    """
    n, width = energy.shape
    most = n * (width // shift_h + 1)
    day_truck = np.empty(most, dtype=np.int64)
    day_energy = np.empty(most)
    day_vdv4 = np.empty(most)
    days = 0
    for row in range(n):
        truck = trucks[row]
        if n_hours[row] == 0:
            continue
        run_e, run_v = energy[row, 0], vdv4[row, 0]
        closed_e, closed_v = 0.0, 0.0  # the totals at the row's last close (0.0: none yet)
        for k in range(n_hours[row]):
            if k > 0:
                run_e += energy[row, k]
                run_v += vdv4[row, k]
            if (open_hours[truck] + k + 1) % shift_h == 0:
                total_e, total_v = run_e + open_energy[truck], run_v + open_vdv4[truck]
                day_truck[days] = truck
                day_energy[days] = total_e - closed_e
                day_vdv4[days] = total_v - closed_v
                closed_e, closed_v = total_e, total_v
                days += 1
        open_energy[truck] = (run_e + open_energy[truck]) - closed_e
        open_vdv4[truck] = (run_v + open_vdv4[truck]) - closed_v
        open_hours[truck] = (open_hours[truck] + n_hours[row]) % shift_h
    return day_truck[:days], day_energy[:days], day_vdv4[:days]


_close_days = entry_point(_closed_day_sums)
"""Python's way into :func:`_closed_day_sums` (:meth:`DailyExposure.close_days`)."""


TALLIES: tuple[str, ...] = (
    "days",
    "days_a8_above_action",
    "days_vdv_above_action",
    "a8_sum",
    "vdv_sum",
    "a8_excess",
    "vdv_excess",
)
"""The per-truck totals :func:`tally_days` adds to, in its argument order."""


def tally_days(
    truck: np.ndarray, a8_m_s2: np.ndarray, vdv_m_s175: np.ndarray, *totals: np.ndarray
) -> None:
    """Add closed days (from :meth:`DailyExposure.close_days`) to per-truck totals, in place:
    the days, those above each EU action value, the sums of A(8) (m/s²) and VDV (m/s^1.75),
    and the sums of each above its action value (each truck's days added in order).

    :param truck: the truck of each day, indices into the totals.
    :param totals: one array per truck for each of :data:`TALLIES`, in that order (the
        counts int64).
    """
    if len(totals) != len(TALLIES):
        raise ValueError(f"tally_days: give the {len(TALLIES)} totals {', '.join(TALLIES)}")
    if len(truck) and (truck.min() < 0 or truck.max() >= len(totals[0])):
        raise ValueError(f"tally_days: trucks must lie in 0..{len(totals[0]) - 1}")
    _tally_days(truck, a8_m_s2, vdv_m_s175, A8_ACTION_M_S2, VDV_ACTION_M_S175, *totals)


@jit
def _add_days(
    truck: np.ndarray,
    a8_m_s2: np.ndarray,
    vdv_m_s175: np.ndarray,
    a8_action_m_s2: float,
    vdv_action_m_s175: float,
    days: np.ndarray,
    days_a8_above_action: np.ndarray,
    days_vdv_above_action: np.ndarray,
    a8_sum: np.ndarray,
    vdv_sum: np.ndarray,
    a8_excess: np.ndarray,
    vdv_excess: np.ndarray,
) -> None:
    """The loop of :func:`tally_days` (the action values passed in: a cached loop would keep
    constants read as globals even after they changed)."""
    for i in range(truck.shape[0]):
        t = truck[i]
        days[t] += 1
        days_a8_above_action[t] += a8_m_s2[i] > a8_action_m_s2
        days_vdv_above_action[t] += vdv_m_s175[i] > vdv_action_m_s175
        a8_sum[t] += a8_m_s2[i]
        vdv_sum[t] += vdv_m_s175[i]
        a8_excess[t] += np.maximum(a8_m_s2[i] - a8_action_m_s2, 0.0)
        vdv_excess[t] += np.maximum(vdv_m_s175[i] - vdv_action_m_s175, 0.0)


_tally_days = entry_point(_add_days)
"""Python's way into :func:`_add_days` (:func:`tally_days`)."""


@entry_point
def _score_days(
    trucks: np.ndarray,
    n_hours: np.ndarray,
    hourly: np.ndarray,
    aw_column: int,
    vdv_column: int,
    event_s: float,
    background_energy: float,
    background_vdv4: float,
    open_hours: np.ndarray,
    open_energy: np.ndarray,
    open_vdv4: np.ndarray,
    shift_h: int,
    a8_reference_s: float,
    a8_action_m_s2: float,
    vdv_action_m_s175: float,
    *totals: np.ndarray,
) -> None:
    """:meth:`DailyExposure.score_days`: each hour's sums as :meth:`~DailyExposure.hour_energy`
    and :meth:`~DailyExposure.hour_vdv4` make them, the days closed, their roots as
    :meth:`~DailyExposure.a8` and :meth:`~DailyExposure.vdv` take them, and the tallies: the
    operations of the three calls it stands for, in their order. Its ``**`` is the C library's
    ``pow``, as numpy's is where numpy has no SIMD version (an AVX2 machine); on AVX-512 numpy
    has its own, and the VDV sums may differ from those calls' in the last bits there."""
    n, width = hourly.shape[0], hourly.shape[1]
    energy = np.empty((n, width))
    vdv4 = np.empty((n, width))
    for row in range(n):
        for k in range(n_hours[row]):
            aw = hourly[row, k, aw_column]
            energy[row, k] = aw * aw * event_s + background_energy  # numpy's x**2 is x * x
            vdv4[row, k] = hourly[row, k, vdv_column] ** 4.0 + background_vdv4
    truck, day_energy, day_vdv4 = _closed_day_sums(
        trucks, n_hours, energy, vdv4, open_hours, open_energy, open_vdv4, shift_h
    )
    a8 = np.sqrt(day_energy / a8_reference_s)
    vdv = day_vdv4**0.25
    _add_days(truck, a8, vdv, a8_action_m_s2, vdv_action_m_s175, *totals)
