"""Tables of HISLO runs: strut settings and the seat RMS measured (or simulated) for each.

CSV columns (``data/source/hislo-runs.csv`` is the source's 61 runs): ``run_id, age_y, k_fl,
k_fr, k_rl, k_rr`` (N/m), ``c_fl, c_fr, c_rl, c_rr`` (N s/m), ``rms_vertical, rms_fore_aft``
(m/s^2), then any numeric covariate columns.
"""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path

import numpy as np
import pandas as pd

from hislo.sims.errors import HisloInputError
from hislo.sims.io import read_csv_strings
from hislo.sims.struts.linear import StrutParameters

STRUT_COLUMNS_K = ("k_fl", "k_fr", "k_rl", "k_rr")
STRUT_COLUMNS_C = ("c_fl", "c_fr", "c_rl", "c_rr")
REQUIRED = ("run_id", "age_y", *STRUT_COLUMNS_K, *STRUT_COLUMNS_C, "rms_vertical", "rms_fore_aft")


@dataclass(frozen=True)
class HisloRuns:
    """A validated table of runs."""

    table: pd.DataFrame
    source: str = "<memory>"

    def struts(self) -> list[StrutParameters]:
        """Strut parameters of each run, in table order: variants of the ``linear`` strut model
        (a truck simulates them with ``TruckConfig(strut_model="linear")``)."""
        k = self.table[list(STRUT_COLUMNS_K)].to_numpy(dtype=np.float64)
        c = self.table[list(STRUT_COLUMNS_C)].to_numpy(dtype=np.float64)
        return [StrutParameters(k[i], c[i]) for i in range(len(k))]

    @property
    def covariates(self) -> list[str]:
        """Numeric columns beyond the required ones."""
        return [c for c in self.table.columns if c not in REQUIRED]


def read_hislo_runs(path: str | Path) -> HisloRuns:
    """Read and validate a runs CSV; errors name the file, line and column."""
    p = Path(path)
    src = str(p)
    df = read_csv_strings(p)
    missing = [c for c in REQUIRED if c not in df.columns]
    if missing:
        raise HisloInputError(f"{src}: missing column(s) {', '.join(missing)}")
    if len(df) == 0:
        raise HisloInputError(f"{src}: no data rows")
    out = pd.DataFrame({"run_id": df["run_id"].str.strip()})
    for col in df.columns:
        if col == "run_id":
            continue
        values = pd.to_numeric(df[col].str.strip(), errors="coerce")
        bad = np.flatnonzero(~np.isfinite(values.to_numpy(dtype=np.float64)))
        if len(bad):
            raise HisloInputError(
                f"{src}: line {int(bad[0]) + 2}, column {col}: {df[col].iloc[bad[0]]!r} is not "
                "a finite number"
            )
        if col in STRUT_COLUMNS_K + STRUT_COLUMNS_C + ("rms_vertical", "rms_fore_aft"):
            nonpos = np.flatnonzero(values.to_numpy() <= 0)
            if len(nonpos):
                raise HisloInputError(
                    f"{src}: line {int(nonpos[0]) + 2}, column {col}: must be positive, got "
                    f"{df[col].iloc[nonpos[0]]}"
                )
        if col == "age_y":  # a truck's age: 0 when new
            negative = np.flatnonzero(values.to_numpy() < 0)
            if len(negative):
                raise HisloInputError(
                    f"{src}: line {int(negative[0]) + 2}, column age_y: an age must be >= 0 "
                    f"years, got {df[col].iloc[negative[0]]}"
                )
        out[col] = values.to_numpy(dtype=np.float64)
    if out["run_id"].duplicated().any():
        dup = out["run_id"][out["run_id"].duplicated()].iloc[0]
        raise HisloInputError(f"{src}: run_id {dup!r} appears twice")
    return HisloRuns(table=out, source=src)
