"""Reading the data of ``hislo loop`` and choosing its fit and test parts."""

from __future__ import annotations

from dataclasses import replace
from pathlib import Path

import numpy as np
import pandas as pd

from hislo.sims.errors import HisloInputError
from hislo.sims.loop.series_model import Series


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


FS_TOLERANCE = 0.01
"""How far ``--fs`` may lie from the rate of a ``t_s`` column (relative), as ``hislo wbv``."""


def read_series(
    path: str | Path, input_col: str, output_col: str, fs_hz: float | None
) -> tuple[Series, list[str]]:
    """A measured input/output series; other numeric columns are covariates.

    Only the columns the loop uses must be numbers on every row: the input, the output and
    ``t_s`` (a bad value there is an error naming the line, column and value). Another column
    with a blank or a non-number (e.g. sparse metadata) is left out of the covariates, and a note
    says so; it does not stop the command.

    :param path: the CSV file.
    :param input_col: the input column (the force, or the position for the inverse model).
    :param output_col: the output column.
    :param fs_hz: sampling rate, when there is no ``t_s`` column (s).
    :return: the series and the notes on the columns left out.
    """
    p = Path(path)
    try:
        df = pd.read_csv(p, dtype=str, keep_default_na=False)
    except FileNotFoundError as e:
        raise HisloInputError(f"{p}: file not found") from e
    except (pd.errors.EmptyDataError, pd.errors.ParserError) as e:
        raise HisloInputError(f"{p}: not a readable CSV file: {e}") from e
    df = df.loc[:, ~df.columns.astype(str).str.startswith("Unnamed")]  # trailing commas
    df.columns = [str(c).strip() for c in df.columns]
    if input_col == output_col:
        raise HisloInputError(
            f"--input and --output both name {input_col!r}: give the input and the output columns"
        )
    for col in (input_col, output_col):
        if col not in df.columns:
            raise HisloInputError(f"{p}: no column {col!r} (columns: {', '.join(df.columns)})")
    used = [c for c in (input_col, output_col, "t_s") if c in df.columns]
    values: dict[str, np.ndarray] = {}
    notes: list[str] = []
    for col in df.columns:
        x = pd.to_numeric(df[col].str.strip(), errors="coerce").to_numpy(dtype=np.float64)
        bad = np.flatnonzero(~np.isfinite(x))
        if len(bad) and col in used:
            raise HisloInputError(
                f"{p}: line {int(bad[0]) + 2}, column {col}: {df[col].iloc[bad[0]]!r} is not a "
                "finite number (the loop uses this column on every row)"
            )
        if len(bad):
            notes.append(
                f"column {col} left out of the covariates: line {int(bad[0]) + 2} has "
                f"{df[col].iloc[bad[0]]!r} ({len(bad)} row(s) without a finite number)"
            )
            continue
        values[col] = x
    if len(df) < 50:
        raise HisloInputError(f"{p}: {len(df)} rows; too few to fit and hold out")
    if "t_s" in values:
        dt = np.diff(values["t_s"])
        if np.any(dt <= 0):
            raise HisloInputError(f"{p}: column t_s does not increase")
        fs = 1.0 / float(np.median(dt))
        if fs_hz is not None and abs(fs_hz - fs) > FS_TOLERANCE * fs:
            raise HisloInputError(
                f"{p}: --fs {fs_hz:g} Hz disagrees with the t_s column ({fs:.6g} Hz); leave "
                "--fs out (t_s gives the rate) or correct it"
            )
    elif fs_hz is None:
        raise HisloInputError(f"{p}: no t_s column; give the sampling rate with --fs HZ")
    else:
        fs = fs_hz
    u, y = values[input_col], values[output_col]
    if np.std(u) == 0:
        raise HisloInputError(
            f"{p}: input column {input_col!r} is constant; nothing drives the system"
        )
    cov = {c: v for c, v in values.items() if c not in (input_col, output_col, "t_s")}
    return Series(u, y, cov, fs, input_col, output_col), notes


def centred(series: Series, fit: slice) -> Series:
    """The series with the fit part's input and output means removed (from every sample: the
    means are statistics of the fit part alone, so nothing of the test part shapes the model)."""
    return replace(series, u=series.u - series.u[fit].mean(), y=series.y - series.y[fit].mean())


def joined(fit_series: Series, test_series: Series) -> tuple[Series, list[str]]:
    """One series of a fit record followed by a separately recorded test record (its segments
    keep simulations and filters from crossing between them); covariates both have.

    :return: the joined series and notes on covariates only one record has.
    """
    if abs(fit_series.fs_hz - test_series.fs_hz) > 1e-6 * fit_series.fs_hz:
        raise HisloInputError(
            f"--test-data is sampled at {test_series.fs_hz:g} Hz, the data at "
            f"{fit_series.fs_hz:g} Hz; they must match"
        )
    common = [c for c in fit_series.covariates if c in test_series.covariates]
    notes = [
        f"column {c} left out of the covariates: only one of the two records has it"
        for c in sorted(set(fit_series.covariates) ^ set(test_series.covariates))
    ]
    n1 = len(fit_series.y)
    series = Series(
        np.concatenate([fit_series.u, test_series.u]),
        np.concatenate([fit_series.y, test_series.y]),
        {c: np.concatenate([fit_series.covariates[c], test_series.covariates[c]]) for c in common},
        fit_series.fs_hz,
        fit_series.input_name,
        fit_series.output_name,
        segments=(0, n1),
    )
    return series, notes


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
