"""The strut log: maintenance events and PI measurements of one strut or truck.

CSV columns: ``t_h,event,pi`` then any numeric covariate columns.

- ``t_h``: working hours since the strut was new, >= 0, non-decreasing.
- ``event``: ``inspect``, ``sm``, ``cm`` or ``rebuild``.
- ``pi``: PI measured just before that event's action, in (0, 1.5]; blank when not measured.

Problems are reported as :class:`~hislo.sims.errors.HisloInputError` naming the file, the line
(1 is the header) and the column.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from pathlib import Path

import numpy as np
import pandas as pd

from hislo.sims.errors import HisloInputError
from hislo.sims.io import read_csv_strings

EVENTS: tuple[str, ...] = ("inspect", "sm", "cm", "rebuild")
REQUIRED_COLUMNS: tuple[str, ...] = ("t_h", "event", "pi")
PI_MAX = 1.5


@dataclass(frozen=True)
class StrutLog:
    """A validated strut log.

    :param t_h: event times, working hours (n,).
    :param event: event names (n,), each in :data:`EVENTS`.
    :param pi: measured PI before the action (n,), NaN where not measured.
    :param covariates: any further numeric columns, by name.
    :param source: where it was read from, for messages.
    """

    t_h: np.ndarray
    event: np.ndarray
    pi: np.ndarray
    covariates: dict[str, np.ndarray]
    source: str = "<memory>"

    @property
    def measured(self) -> np.ndarray:
        """Indices of the rows with a PI measurement."""
        return np.flatnonzero(~np.isnan(self.pi))


def _line(i: int) -> int:
    return i + 2  # data row i sits on file line i + 2 (the header is line 1)


def read_strut_log(path: str | Path) -> StrutLog:
    """Read and validate a strut-log CSV."""
    p = Path(path)
    src = str(p)
    df = read_csv_strings(p, "; expected a header `t_h,event,pi`")
    missing = [c for c in REQUIRED_COLUMNS if c not in df.columns]
    if missing:
        raise HisloInputError(
            f"{src}: missing column(s) {', '.join(missing)}; the header must contain "
            f"t_h,event,pi (got {', '.join(df.columns)})"
        )
    if len(df) == 0:
        raise HisloInputError(f"{src}: no data rows after the header")

    t_h = np.empty(len(df))
    pi = np.full(len(df), np.nan)
    events = np.empty(len(df), dtype=object)
    for i, row in enumerate(df.itertuples(index=False)):
        raw_t = str(row.t_h).strip()
        try:
            t = float(raw_t)
        except ValueError:
            raise HisloInputError(
                f"{src}: line {_line(i)}, column t_h: {raw_t!r} is not a number"
            ) from None
        if not math.isfinite(t) or t < 0:
            raise HisloInputError(
                f"{src}: line {_line(i)}, column t_h: {raw_t!r} must be a finite number of "
                "working hours >= 0"
            )
        if i > 0 and t < t_h[i - 1]:
            raise HisloInputError(
                f"{src}: line {_line(i)}, column t_h: {t:g} comes before {t_h[i - 1]:g} on the "
                "line above; sort the log by t_h"
            )
        t_h[i] = t
        ev = str(row.event).strip().lower()
        if ev not in EVENTS:
            raise HisloInputError(
                f"{src}: line {_line(i)}, column event: unknown event {row.event!r}; use one of "
                f"{', '.join(EVENTS)}"
            )
        events[i] = ev
        raw_pi = str(row.pi).strip()
        if raw_pi == "":
            continue
        try:
            value = float(raw_pi)
        except ValueError:
            raise HisloInputError(
                f"{src}: line {_line(i)}, column pi: {raw_pi!r} is not a number (leave it "
                "blank when not measured)"
            ) from None
        if not (math.isfinite(value) and 0.0 < value <= PI_MAX):
            raise HisloInputError(
                f"{src}: line {_line(i)}, column pi: {raw_pi} is outside (0, {PI_MAX}] (leave it "
                "blank when not measured)"
            )
        pi[i] = value

    covariates: dict[str, np.ndarray] = {}
    for col in df.columns:
        if col in REQUIRED_COLUMNS:
            continue
        values = pd.to_numeric(df[col].str.strip(), errors="coerce")
        bad = np.flatnonzero(values.isna().to_numpy())
        if len(bad):
            raise HisloInputError(
                f"{src}: line {_line(int(bad[0]))}, column {col}: {df[col].iloc[bad[0]]!r} is not "
                "a number (covariate columns must be numeric and complete)"
            )
        covariates[col] = values.to_numpy(dtype=np.float64)
    if not np.any(~np.isnan(pi)):
        raise HisloInputError(f"{src}: no row has a measured pi; nothing to fit")
    return StrutLog(t_h=t_h, event=events.astype(str), pi=pi, covariates=covariates, source=src)
