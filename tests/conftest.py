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
