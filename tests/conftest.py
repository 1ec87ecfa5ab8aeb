"""Shared fixtures and paths for the test suite."""

from __future__ import annotations

from pathlib import Path

import pytest

REPO = Path(__file__).resolve().parents[1]
SHARED = REPO.parent / "shared"
TABLE_5_1 = REPO / "data" / "source" / "table-5-1.csv"


@pytest.fixture
def table_5_1() -> Path:
    """The source's Table 5.1 as a strut log."""
    return TABLE_5_1


@pytest.fixture(scope="session", autouse=True)
def _surrogate_cache(tmp_path_factory: pytest.TempPathFactory) -> None:
    """One surrogate cache for the session, shared with subprocesses (vector envs)."""
    import os

    os.environ.setdefault("HISLO_CACHE_DIR", str(tmp_path_factory.mktemp("hislo-cache")))
