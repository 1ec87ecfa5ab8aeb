"""Shared fixtures and paths for the test suite."""

from __future__ import annotations

from pathlib import Path
from typing import Any

import pytest

REPO = Path(__file__).resolve().parents[1]
SHARED = REPO.parent / "shared"
TABLE_5_1 = REPO / "data" / "source" / "table-5-1.csv"


def numpy_is_the_c_librarys() -> bool:
    """Whether numpy's float64 ``**`` and ``exp`` give the C library's ``pow`` and ``exp`` here
    (no SIMD versions on this machine, as on AVX2; on AVX-512 numpy has its own): then a
    compiled loop, which calls the C library's, must give numpy's numbers bit for bit."""
    import math

    import numpy as np

    rng = np.random.default_rng(0)
    t, b = rng.uniform(0.0, 40_000.0, 20_000), rng.uniform(1.0, 3.0, 20_000)
    z = rng.normal(0.0, 0.5, 20_000)
    return bool(
        np.array_equal(t**b, [math.pow(x, y) for x, y in zip(t, b, strict=True)])
        and np.array_equal(np.exp(z), [math.exp(x) for x in z])
    )


@pytest.fixture
def train_script(monkeypatch: pytest.MonkeyPatch) -> Any:
    """``train.py`` imported as a module (``train_script``), for its ``main`` and helpers in
    this process."""
    import importlib.util
    import sys

    spec = importlib.util.spec_from_file_location("train_script", REPO / "train.py")
    assert spec is not None and spec.loader is not None
    train = importlib.util.module_from_spec(spec)
    monkeypatch.setitem(sys.modules, spec.name, train)  # its dataclasses look themselves up
    spec.loader.exec_module(train)
    return train


@pytest.fixture
def table_5_1() -> Path:
    """The source's Table 5.1 as a strut log."""
    return TABLE_5_1


@pytest.fixture(scope="session", autouse=True)
def _surrogate_cache(tmp_path_factory: pytest.TempPathFactory) -> None:
    """One surrogate cache for the session, shared with subprocesses (vector envs)."""
    import os

    os.environ.setdefault("HISLO_CACHE_DIR", str(tmp_path_factory.mktemp("hislo-cache")))
