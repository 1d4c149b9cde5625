"""Generic test helpers."""
from __future__ import annotations

import importlib.util
import sys
from pathlib import Path

import pytest


def _register_helper(name: str) -> None:
    """Make the test-helper module ``tests/<name>.py`` importable as ``name`` (pytest runs with
    ``--import-mode=importlib``, which does not put ``tests/`` on the path)."""
    if name in sys.modules:
        return
    spec = importlib.util.spec_from_file_location(name, Path(__file__).with_name(f"{name}.py"))
    mod = importlib.util.module_from_spec(spec)
    sys.modules[name] = mod
    spec.loader.exec_module(mod)


for _helper in ("_slip_synth", "_fit_synth"):
    _register_helper(_helper)

SHARED = Path(__file__).parents[2] / "shared"
"""The shared folder (SPEC, reference data); tests that need it skip when it is missing."""


@pytest.fixture
def shared_dir() -> Path:
    if not SHARED.is_dir():
        pytest.skip(f"shared folder {SHARED} not available")
    return SHARED
