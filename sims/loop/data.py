"""Reading the data of ``hislo loop`` and choosing its fit and test parts."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pandas as pd

from hislo.sims.errors import HisloInputError
from hislo.sims.loop.series import Series


def parse_slice(text: str | None, n: int, what: str) -> slice | None:
    """``A:B`` sample indices within ``[0, n]``, or None."""
    if text is None:
        return None
    try:
        a, b = (int(v) for v in text.split(":"))
    except ValueError:
        raise HisloInputError(
            f"--{what} {text!r}: expected START:END sample indices, e.g. 100:32100"
        ) from None
    if not 0 <= a < b <= n:
        raise HisloInputError(
            f"--{what} {text}: must satisfy 0 <= START < END <= {n} (the number of samples)"
        )
    return slice(a, b)


def read_series(
    path: str | Path, input_col: str, output_col: str, fs_hz: float | None, remove_mean: bool
) -> Series:
    """A measured input/output series; other numeric columns are covariates."""
    p = Path(path)
    try:
        df = pd.read_csv(p)
    except FileNotFoundError as e:
        raise HisloInputError(f"{p}: file not found") from e
    except (pd.errors.EmptyDataError, pd.errors.ParserError) as e:
        raise HisloInputError(f"{p}: not a readable CSV file: {e}") from e
    df = df.loc[:, ~df.columns.astype(str).str.startswith("Unnamed")]  # trailing commas
    df.columns = [str(c).strip() for c in df.columns]
    for col in (input_col, output_col):
        if col not in df.columns:
            raise HisloInputError(f"{p}: no column {col!r} (columns: {', '.join(df.columns)})")
    numeric = df.apply(pd.to_numeric, errors="coerce")
    for col in numeric.columns:
        bad = np.flatnonzero(~np.isfinite(numeric[col].to_numpy(dtype=np.float64)))
        if len(bad):
            raise HisloInputError(
                f"{p}: line {int(bad[0]) + 2}, column {col}: "
                f"{df[col].iloc[bad[0]]!r} is not a finite number"
            )
    if len(numeric) < 50:
        raise HisloInputError(f"{p}: {len(numeric)} rows; too few to fit and hold out")
    if "t_s" in numeric.columns:
        dt = np.diff(numeric["t_s"].to_numpy())
        if np.any(dt <= 0):
            raise HisloInputError(f"{p}: column t_s does not increase")
        fs = 1.0 / float(np.median(dt))
    elif fs_hz is None:
        raise HisloInputError(f"{p}: no t_s column; give the sampling rate with --fs HZ")
    else:
        fs = fs_hz
    u = numeric[input_col].to_numpy(dtype=np.float64)
    y = numeric[output_col].to_numpy(dtype=np.float64)
    if np.std(u) == 0:
        raise HisloInputError(
            f"{p}: input column {input_col!r} is constant; nothing drives the system"
        )
    if remove_mean:
        u, y = u - u.mean(), y - y.mean()
    cov = {
        c: numeric[c].to_numpy(dtype=np.float64)
        for c in numeric.columns
        if c not in (input_col, output_col, "t_s")
    }
    return Series(u, y, cov, fs, input_col, output_col)


def series_parts(n: int, fit: slice | None, test: slice | None) -> tuple[slice, slice]:
    """The fit and test parts: as given, or the last 25 % in time held out."""
    if fit is None and test is None:
        cut = int(n * 0.75)
        return slice(0, cut), slice(cut, n)
    if fit is None or test is None:
        raise HisloInputError(
            "give both --fit-slice and --test-slice, or neither (then the "
            "last 25 % of the samples is the test part)"
        )
    if fit.start < test.stop and test.start < fit.stop:
        raise HisloInputError(
            f"--fit-slice {fit.start}:{fit.stop} and --test-slice {test.start}:{test.stop} overlap"
        )
    for name, part in (("fit", fit), ("test", test)):
        if part.stop - part.start < 20:
            raise HisloInputError(
                f"--{name}-slice has {part.stop - part.start} samples; at least 20 are needed"
            )
    return fit, test
