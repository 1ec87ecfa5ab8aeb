"""The observation of the strut-maintenance environments: one table of what each entry is.

The environments build the vector from it, the baseline policies read it back through it, and
the env docstrings and docs describe it; nothing else knows an index or a scale. Each entry is
a physical value divided by its scale and clipped to ``[0, 1]``.
"""

from __future__ import annotations

from dataclasses import dataclass
from enum import IntEnum

import numpy as np

SM_SCALE_H = 200.0
"""Hours since SM are seen up to 200 h (five 40-hour intervals)."""
CM_SCALE_H = 5_000.0
"""Hours since CM are seen up to about a year of working hours."""
RMS_SCALE_M_S2 = 10.0
"""Seat RMS is seen up to 10 m/s² (new trucks score about 3)."""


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


def observation_size(observe_pi: bool) -> int:
    """Length of the observation vector."""
    return len(OBSERVATION) if observe_pi else len(OBSERVATION) - 1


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
) -> np.ndarray:
    """Observations ``(n, size)`` (float32, clipped to ``[0, 1]``) of physical values, one
    array of ``n`` trucks per entry.

    :param pi: the true PI; given only when the observation includes it.
    """
    columns = [
        np.asarray(hours_since_sm) / SM_SCALE_H,
        np.asarray(hours_since_cm) / CM_SCALE_H,
        np.asarray(hours_since_rebuild) / horizon_h,
        np.asarray(pending_shocks) / max_pending_shocks,
        np.asarray(measured_rms_m_s2) / RMS_SCALE_M_S2,
        np.asarray(age_h) / horizon_h,
    ]
    if pi is not None:
        columns.append(np.asarray(pi))
    return np.clip(np.column_stack(columns).astype(np.float32), 0.0, 1.0)


def markdown_table() -> str:
    """The observation as the markdown table of the env docstrings and docs."""
    rows = ["| index | observation | unit | scale |", "|---|---|---|---|"]
    rows += [f"| {e.index.value} | {e.meaning} | {e.unit} | {e.scale} |" for e in OBSERVATION]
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
