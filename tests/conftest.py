"""Generic test helpers."""
from __future__ import annotations

from pathlib import Path

import pytest

SHARED = Path(__file__).parents[2] / "shared"
"""The shared folder (SPEC, reference data); tests that need it skip when it is missing."""


@pytest.fixture
def shared_dir() -> Path:
    if not SHARED.is_dir():
        pytest.skip(f"shared folder {SHARED} not available")
    return SHARED
