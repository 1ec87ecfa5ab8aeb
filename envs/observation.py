"""The observation of the strut-maintenance environments: one table of what each entry is.

The environments build the vector from it, the baseline policies read it back through it, and
the env docstrings and docs describe it; nothing else knows an index or a scale. Each entry is
a physical value divided by its scale and clipped to ``[0, 1]``.
"""

from __future__ import annotations

from dataclasses import dataclass
from enum import IntEnum

import numpy as np

from hislo.sims.ageing.config import SeasonalCovariate
from hislo.sims.compiled import entry_point

SM_SCALE_H = 200.0
"""Hours since SM are seen up to 200 h (five 40-hour intervals)."""
CM_SCALE_H = 5_000.0
"""Hours since CM are seen up to about a year of working hours."""
RMS_SCALE_M_S2 = 10.0
"""Seat RMS is seen up to 10 m/s² (new trucks score about 3)."""
SHOCK_SCALE_H = 100.0
"""The oldest pending shock's age is seen up to 100 h (the DP policy repairs by about 40 h)."""


class Obs(IntEnum):
    """Index of each observation entry."""

    HOURS_SINCE_SM = 0
    HOURS_SINCE_CM = 1
    HOURS_SINCE_REBUILD = 2
    PENDING_SHOCKS = 3
    MEASURED_RMS = 4
    AGE = 5
    PI = 6
    """Only with ``observe_pi=True``."""


@dataclass(frozen=True)
class ObservationEntry:
    """One entry: what it is, its unit, and what it is divided by."""

    index: Obs
    meaning: str
    unit: str
    scale: str


OBSERVATION: tuple[ObservationEntry, ...] = (
    ObservationEntry(
        Obs.HOURS_SINCE_SM,
        # Every interval-env step ends with an SM: hours since it would always read 0, so the
        # entry holds the hours from the last SM or CM to that SM (a CM resets the count).
        "hours since the last SM or CM (interval env: up to the step's closing SM)",
        "h",
        "/ 200",
    ),
    ObservationEntry(Obs.HOURS_SINCE_CM, "hours since the last CM", "h", "/ 5,000"),
    ObservationEntry(Obs.HOURS_SINCE_REBUILD, "hours since the last rebuild", "h", "/ horizon"),
    ObservationEntry(
        Obs.PENDING_SHOCKS,
        "pending (unrepaired) shocks on the worst strut",
        "count",
        "/ max_pending_shocks",
    ),
    ObservationEntry(
        Obs.MEASURED_RMS,
        "last measured seat RMS (vertical, the source's metric) + N(0, rms_noise)",
        "m/s²",
        "/ 10",
    ),
    ObservationEntry(Obs.AGE, "truck age", "h", "/ horizon"),
    ObservationEntry(Obs.PI, "true PI of the worst strut (only with observe_pi=True)", "-", "1"),
)
TREND_OBSERVATION: tuple[tuple[str, str, str], ...] = (
    ("age of the oldest pending shock, from first seen (0: none; observe_trend)", "h", "/ 100"),
    ("mean measured seat RMS since the last maintenance (observe_trend)", "m/s²", "/ 10"),
)
"""(meaning, unit, scale) of the entries ``observe_trend=True`` appends after the others:
:class:`ObservedTrend` of the observations so far, memory rather than new information."""


SEASON_OBSERVATION: tuple[tuple[str, str, str], ...] = (
    (
        "season: (1 + sin of its phase) / 2 (an ageing covariate's season, `ageing.covariate`)",
        "-",
        "1",
    ),
    ("season: (1 + cos of its phase) / 2", "-", "1"),
)
"""(meaning, unit, scale) of the entries an env whose ageing has a seasonal covariate appends
last: where in its year the season is (the DP reads it from the truck's age; a policy on the
observation would have to learn the calendar from the age otherwise)."""


def observation_size(
    observe_pi: bool, observe_trend: bool = False, observe_season: bool = False
) -> int:
    """Length of the observation vector."""
    base = len(OBSERVATION) if observe_pi else len(OBSERVATION) - 1
    base += len(TREND_OBSERVATION) if observe_trend else 0
    return base + (len(SEASON_OBSERVATION) if observe_season else 0)


def trend_index(observe_pi: bool) -> tuple[int, int]:
    """Indices of the trend entries (oldest pending shock, mean RMS): after the PI if seen."""
    first = observation_size(observe_pi)
    return first, first + 1


class ObservedTrend:
    """What the observations so far say beyond the latest one, per truck.

    An MLP policy sees one observation; the DP policy's actions depend on how long a shock has
    been pending and on PI, which one noisy RMS reading places only to about ±0.03. Both are
    recoverable from the observation history, and this keeps them: the ages in decisions of
    the two oldest pending shocks, counted from the decision at which the pending count rose
    (a shock seen at a decision arrived in the epoch just worked: age 0) and forgotten when
    the count falls to zero (a CM or rebuild), and the sum and number of RMS readings since the
    last maintenance action (which restored PI). The env appends it to its observation with
    ``observe_trend=True``; the certainty-equivalent policy keeps its own.
    """

    def __init__(self, n: int) -> None:
        self.oldest = np.full(n, -1, dtype=np.int64)
        """Age in decisions of the oldest pending shock (-1: none)."""
        self.second = np.full(n, -1, dtype=np.int64)
        """Age in decisions of the second-oldest pending shock (-1: none)."""
        self.pending = np.zeros(n, dtype=np.int64)
        """The pending-shock count last seen."""
        self.rms_sum = np.zeros(n)
        self.readings = np.zeros(n, dtype=np.int64)

    def restart(self, rows: np.ndarray) -> None:
        """Forget trucks ``rows`` (indices or a bool mask): a new episode."""
        self.oldest[rows] = -1
        self.second[rows] = -1
        self.pending[rows] = 0
        self.rms_sum[rows] = 0.0
        self.readings[rows] = 0

    def update(
        self,
        rows: np.ndarray,
        hours_since_sm_h: np.ndarray,
        pending: np.ndarray,
        measured_rms_m_s2: np.ndarray,
        decision_hours: float,
    ) -> np.ndarray:
        """Add one decision's observation of trucks ``rows`` (indices).

        A maintenance action (SM, CM and rebuild all restart the SM clock) opened the epoch just
        observed when the hours since SM are at most one epoch: read from the observation, so
        the trend follows whatever policy acted.

        :param hours_since_sm_h: the hours since SM observed.
        :param pending: the pending-shock count observed.
        :param measured_rms_m_s2: the RMS reading observed.
        :return: which trucks were serviced (bool, per row).
        """
        pending = np.asarray(pending, dtype=np.int64)
        oldest, second = self.oldest[rows], self.second[rows]
        oldest[oldest >= 0] += 1
        second[second >= 0] += 1
        new = np.maximum(pending - self.pending[rows], 0)
        first = (new > 0) & (oldest < 0)
        oldest[first] = 0
        second[(first & (new > 1)) | ((new > 0) & ~first & (second < 0))] = 0
        oldest[pending == 0] = -1
        second[pending == 0] = -1
        self.oldest[rows], self.second[rows], self.pending[rows] = oldest, second, pending
        serviced = np.asarray(hours_since_sm_h) <= float(decision_hours) + 1e-3
        self.rms_sum[rows] = np.where(serviced, 0.0, self.rms_sum[rows]) + measured_rms_m_s2
        self.readings[rows] = np.where(serviced, 0, self.readings[rows]) + 1
        return serviced

    def columns(self, rows: np.ndarray, decision_hours: float) -> list[np.ndarray]:
        """The trend entries of trucks ``rows``, in physical units (h, m/s²)."""
        oldest_h = np.maximum(self.oldest[rows], 0) * float(decision_hours)
        return [oldest_h, self.rms_sum[rows] / np.maximum(self.readings[rows], 1)]


def encode(
    hours_since_sm: np.ndarray,
    hours_since_cm: np.ndarray,
    hours_since_rebuild: np.ndarray,
    pending_shocks: np.ndarray,
    measured_rms_m_s2: np.ndarray,
    age_h: np.ndarray,
    *,
    horizon_h: float,
    max_pending_shocks: float,
    pi: np.ndarray | None = None,
    trend: list[np.ndarray] | None = None,
    season: list[np.ndarray] | None = None,
) -> np.ndarray:
    """Observations ``(n, size)`` (float32, clipped to ``[0, 1]``) of physical values, one
    array of ``n`` trucks per entry.

    :param pi: the true PI; given only when the observation includes it.
    :param trend: :meth:`ObservedTrend.columns`; given only when the observation includes it.
    :param season: the season entries (:func:`season_columns`), when the ageing has a season.
    """
    columns = [
        hours_since_sm,
        hours_since_cm,
        hours_since_rebuild,
        pending_shocks,
        measured_rms_m_s2,
        age_h,
    ]
    scales = [SM_SCALE_H, CM_SCALE_H, horizon_h, max_pending_shocks, RMS_SCALE_M_S2, horizon_h]
    if pi is not None:
        columns.append(pi)
        scales.append(1.0)
    if trend is not None:
        columns += trend
        scales += [SHOCK_SCALE_H, RMS_SCALE_M_S2]
    if season is not None:
        columns += season
        scales += [1.0, 1.0]
    # float64 holds every whole number of hours exactly: x / scale as numpy divides an int.
    values = np.stack(columns, dtype=np.float64)
    return encode_columns(values, np.array(scales, dtype=np.float64))


def season_columns(covariate: SeasonalCovariate, age_h: np.ndarray) -> list[np.ndarray]:
    """The season entries at the trucks' ages (the process's calendar: ``age_h``)."""
    phase = 2 * np.pi * (np.asarray(age_h, dtype=np.float64) + covariate.phase_h)
    phase /= covariate.period_h
    return [(1.0 + np.sin(phase)) / 2, (1.0 + np.cos(phase)) / 2]


def markdown_table() -> str:
    """The observation as the markdown table of the env docstrings and docs."""
    rows = ["| index | observation | unit | scale |", "|---|---|---|---|"]
    rows += [f"| {e.index.value} | {e.meaning} | {e.unit} | {e.scale} |" for e in OBSERVATION]
    rows += [f"| +{k + 1} | {m} | {u} | {sc} |" for k, (m, u, sc) in enumerate(TREND_OBSERVATION)]
    rows += [
        f"| last {2 - k} | {m} | {u} | {sc} |" for k, (m, u, sc) in enumerate(SEASON_OBSERVATION)
    ]
    return "\n".join(rows)


def maintenance_action_masks(obs: np.ndarray) -> np.ndarray:
    """Which per-shift actions do something, from observations ``(n, size)`` or ``(size,)``:
    operate, SM and rebuild always; CM only with a pending shock (it repairs shock damage and
    would otherwise be an SM at ten times the price). For sb3-contrib's MaskablePPO.

    :return: bool ``(n, 4)`` (or ``(4,)``), in :class:`~hislo.sims.ageing.process.Maintenance`
        order.
    """
    o = np.atleast_2d(np.asarray(obs))
    masks = np.ones((o.shape[0], 4), dtype=bool)
    masks[:, 2] = o[:, Obs.PENDING_SHOCKS] > 0
    return masks if np.ndim(obs) == 2 else masks[0]


# -- compiled: what the operator reads, and its scaling (the numpy they replaced, in its order) --
@entry_point
def measure(
    trucks: np.ndarray,
    shock_age_h: np.ndarray,
    last_rms_m_s2: np.ndarray,
    noise: np.ndarray,
    noise_at: np.ndarray,
    rms_noise_m_s2: float,
) -> tuple[np.ndarray, np.ndarray]:
    """What the operator reads of trucks ``trucks``: the seat RMS with its sensor noise (the
    next draw of each truck's noise block, which must hold one) and the pending shocks.

    :param shock_age_h: shock slots per truck, strut and slot, ``(n, S, K)`` (-1: empty).
    :return: ``(measured_rms_m_s2, pending)``: ``max(0, rms + sd * z)``, and the most
        unrepaired shocks on any strut.
    """
    m = trucks.shape[0]
    measured = np.empty(m)
    pending = np.empty(m, dtype=np.int64)
    for r in range(m):
        t = trucks[r]
        z = noise[t, noise_at[t]]
        noise_at[t] += 1
        measured[r] = np.maximum(0.0, last_rms_m_s2[t] + rms_noise_m_s2 * z)
        most = 0
        for s in range(shock_age_h.shape[1]):
            count = 0
            for k in range(shock_age_h.shape[2]):
                count += shock_age_h[t, s, k] != -1
            most = max(most, count)
        pending[r] = most
    return measured, pending


@entry_point
def encode_columns(columns: np.ndarray, scales: np.ndarray) -> np.ndarray:
    """Observations ``(n, C)``: each column divided by its scale (1: none), as float32,
    clipped to ``[0, 1]``.

    :param columns: the physical values, ``(C, n)`` float64.
    """
    n_columns, n = columns.shape
    out = np.empty((n, n_columns), dtype=np.float32)
    for c in range(n_columns):
        for t in range(n):
            v = np.float32(columns[c, t] / scales[c])
            out[t, c] = np.minimum(np.maximum(v, np.float32(0.0)), np.float32(1.0))
    return out
