"""Seat accelerometer records: reading and validating the CSV that ``hislo wbv`` scores.

Format (what ``hislo simulate`` writes too):

- With a header: a ``t_s`` column (seconds, strictly increasing, evenly spaced) and one or more of
  ``ax, ay, az`` (m/s^2; x fore-aft, y lateral, z vertical). Other columns are ignored. Without
  ``t_s`` the sampling rate must be given (``fs_hz``).
- Without a header (every field numeric): 1 column ``az``; 2 columns ``t_s, az``; 3 columns
  ``ax, ay, az``; 4 columns ``t_s, ax, ay, az``.

When both ``t_s`` and ``fs_hz`` are present they must agree within 1 %.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from pathlib import Path

import numpy as np
import pandas as pd

from hislo.sims.errors import HisloInputError
from hislo.sims.wbv.iso2631 import MIN_FS_HZ

AXIS_COLUMNS: dict[str, str] = {"x": "ax", "y": "ay", "z": "az"}
HEADERLESS_COLUMNS: dict[int, tuple[str, ...]] = {
    1: ("az",),
    2: ("t_s", "az"),
    3: ("ax", "ay", "az"),
    4: ("t_s", "ax", "ay", "az"),
}
_TIME_TOLERANCE = 0.01
MAX_ACCEL_M_S2 = 1.0e4
"""Largest acceleration a record may hold (about 1,000 g): beyond it a file is not a seat
record in m/s^2 (mm/s^2, say), and its fourth powers (VDV) would leave float range."""


@dataclass(frozen=True)
class AccelRecord:
    """A validated record: sampling rate and one array per axis present (m/s^2)."""

    fs_hz: float
    axes: dict[str, np.ndarray]
    source: str = "<memory>"

    @property
    def duration_s(self) -> float:
        """Length of the record, s."""
        return len(next(iter(self.axes.values()))) / self.fs_hz


def _is_number(text: str) -> bool:
    try:
        float(text)
    except ValueError:
        return False
    return True


def read_accel_record(path: str | Path, fs_hz: float | None = None) -> AccelRecord:
    """Read a seat accelerometer CSV (see the module docstring), raising on any problem."""
    p = Path(path)
    src = str(p)
    try:
        text = p.read_text(encoding="utf-8")
    except FileNotFoundError as e:
        raise HisloInputError(f"{src}: file not found") from e
    except UnicodeDecodeError as e:
        raise HisloInputError(f"{src}: not a text CSV file") from e
    lines = [ln for ln in text.splitlines() if ln.strip()]
    if not lines:
        raise HisloInputError(f"{src}: the file is empty; expected columns t_s and az (m/s^2)")
    first = [f.strip() for f in lines[0].split(",")]
    has_header = not all(_is_number(f) for f in first if f != "")
    try:
        if has_header:
            df = pd.read_csv(p, skipinitialspace=True, dtype=str, keep_default_na=False)
            df.columns = [str(c).strip() for c in df.columns]
        else:
            df = pd.read_csv(p, header=None, dtype=str, keep_default_na=False)
            df = df.loc[:, [c for c in df.columns if (df[c].str.strip() != "").any()]]
            names = HEADERLESS_COLUMNS.get(df.shape[1])
            if names is None:
                raise HisloInputError(
                    f"{src}: a file without a header needs 1 to 4 columns (az | t_s,az | "
                    f"ax,ay,az | t_s,ax,ay,az), got {df.shape[1]}"
                )
            df.columns = list(names)
    except pd.errors.ParserError as e:
        raise HisloInputError(f"{src}: not a readable CSV file: {e}") from e
    line0 = 2 if has_header else 1  # file line of the first data row

    axis_cols = [c for c in ("ax", "ay", "az") if c in df.columns]
    if not axis_cols:
        raise HisloInputError(
            f"{src}: no acceleration column; expected one or more of ax, ay, az (m/s^2), "
            f"got {', '.join(df.columns)}"
        )
    if len(df) == 0:
        raise HisloInputError(f"{src}: no numeric data rows")

    def numeric(col: str, limit: float = np.inf) -> np.ndarray:
        values = pd.to_numeric(df[col].str.strip(), errors="coerce").to_numpy(dtype=np.float64)
        bad = np.flatnonzero(~np.isfinite(values))
        if len(bad):
            i = int(bad[0])
            raise HisloInputError(
                f"{src}: line {i + line0}, column {col}: {df[col].iloc[i]!r} is not a finite "
                "number (NaN, blank or text)"
            )
        big = np.flatnonzero(np.abs(values) > limit)
        if len(big):
            i = int(big[0])
            raise HisloInputError(
                f"{src}: line {i + line0}, column {col}: {df[col].iloc[i]!r} m/s^2 is beyond "
                f"{limit:g} m/s^2 (about 1,000 g): not a seat acceleration (units?)"
            )
        return values

    axes = {
        axis: numeric(col, MAX_ACCEL_M_S2) for axis, col in AXIS_COLUMNS.items() if col in axis_cols
    }
    if "t_s" in df.columns:
        t = numeric("t_s")
        fs_from_t = _check_time(t, src, line0)
        if fs_hz is not None and abs(fs_hz - fs_from_t) > _TIME_TOLERANCE * fs_from_t:
            raise HisloInputError(
                f"{src}: --fs {fs_hz:g} Hz disagrees with the t_s column ({fs_from_t:g} Hz)"
            )
        fs = fs_from_t
    elif fs_hz is None:
        raise HisloInputError(f"{src}: no t_s column; give the sampling rate with --fs HZ")
    else:
        fs = fs_hz
    if not math.isfinite(fs) or fs < MIN_FS_HZ:
        raise HisloInputError(
            f"{src}: sampling rate {fs:g} Hz is below {MIN_FS_HZ:g} Hz, 4x the 100 Hz band limit "
            "of the ISO 2631-1 weightings; record at a higher rate"
        )
    n = len(next(iter(axes.values())))
    if n < fs:
        raise HisloInputError(
            f"{src}: {n} samples at {fs:g} Hz is {n / fs:.3f} s; at least 1 s is needed "
            "(the running RMS integrates over 1 s)"
        )
    return AccelRecord(fs_hz=float(fs), axes=axes, source=src)


def _check_time(t: np.ndarray, src: str, line0: int) -> float:
    if len(t) < 2:
        raise HisloInputError(f"{src}: one time stamp gives no sampling rate")
    dt = np.diff(t)
    bad = np.flatnonzero(dt <= 0)
    if len(bad):
        i = int(bad[0]) + 1
        raise HisloInputError(
            f"{src}: line {i + line0}, column t_s: {t[i]:g} does not increase on {t[i - 1]:g}"
        )
    step = float(np.median(dt))
    irregular = np.flatnonzero(np.abs(dt - step) > _TIME_TOLERANCE * step)
    if len(irregular):
        i = int(irregular[0]) + 1
        raise HisloInputError(
            f"{src}: line {i + line0}, column t_s: step {dt[i - 1]:g} s differs from the "
            f"record's {step:g} s by more than 1 %; the metrics need evenly spaced samples "
            "(resample the record first)"
        )
    # Round away the float noise of printed time stamps (1/0.001 -> 1000, not 1000.0000000001).
    return float(f"{1.0 / step:.10g}")


def write_accel_record(path: str | Path, t_s: np.ndarray, axes: dict[str, np.ndarray]) -> Path:
    """Write a record in the format :func:`read_accel_record` reads, atomically."""
    from hislo.sims.io import atomic_write

    cols = {"t_s": np.asarray(t_s)}
    for axis in ("x", "y", "z"):
        if axis in axes:
            cols[AXIS_COLUMNS[axis]] = np.asarray(axes[axis])
    frame = pd.DataFrame(cols)
    return atomic_write(path, lambda tmp: frame.to_csv(tmp, index=False, float_format="%.9g"))
