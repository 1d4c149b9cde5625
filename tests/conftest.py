"""Generic test helpers."""
from __future__ import annotations

import atexit
import importlib.util
import os
import shutil
import sys
import tempfile
from pathlib import Path
from typing import Callable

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


# The tests see the package's own gait atlas only, never a user's atlas folder (ocp/atlas.py).
os.environ["SLIPFIT_ATLAS_DIR"] = "off"
_NLP_CACHE_DIR = tempfile.mkdtemp(prefix="slipfit-test-nlp-cache-")
os.environ["SLIPFIT_CACHE_DIR"] = _NLP_CACHE_DIR  # never the user's ~/.cache (subprocesses too)
atexit.register(shutil.rmtree, _NLP_CACHE_DIR, True)
os.environ["SLIPFIT_CACHE_COMPILE"] = "0"  # compiled NLPs only in the tests that ask for them (subprocesses too)

for _helper in ("_slip_synth", "_fit_synth", "_lab_facts", "_indep_walker", "_cohort_subjects", "_coverage"):
    _register_helper(_helper)

SHARED = Path(os.environ.get("SLIPFIT_SHARED") or Path(__file__).resolve().parents[2] / "shared")
"""The shared folder (SPEC, reference data): ``$SLIPFIT_SHARED``, else ``../shared`` beside the
clone.  Tests reach it only through the fixtures below."""

REQUIRE_SHARED = os.environ.get("SLIPFIT_REQUIRE_SHARED", "").strip() == "1"
"""``SLIPFIT_REQUIRE_SHARED=1`` (set by .ci/run when ../shared exists): a missing shared folder or
file FAILS the tests that need it instead of skipping them."""


def _missing(what: str) -> None:
    if REQUIRE_SHARED:
        pytest.fail(f"{what} (SLIPFIT_REQUIRE_SHARED=1)", pytrace=False)
    pytest.skip(what)


@pytest.fixture(scope="session")
def shared_dir() -> Path:
    """The shared folder; skips (fails with SLIPFIT_REQUIRE_SHARED=1) when it is missing."""
    if not SHARED.is_dir():
        _missing(f"shared folder {SHARED} not available")
    return SHARED


@pytest.fixture(scope="session")
def optional_shared_dir() -> Path | None:
    """The shared folder, or None (for tests that run either way, e.g. the notebooks)."""
    return SHARED if SHARED.is_dir() else None


@pytest.fixture(scope="session")
def real_data_dir(shared_dir: Path) -> Path:
    """``shared/data/real``: the real recordings."""
    return shared_dir / "data" / "real"


@pytest.fixture(scope="session")
def thesis_data_dir(shared_dir: Path) -> Path:
    """``shared/data/thesis``: the thesis' tables."""
    return shared_dir / "data" / "thesis"


@pytest.fixture(scope="session")
def need_file() -> Callable[[Path], Path]:
    """``need_file(path)``: ``path`` if it exists, else skip (fail with SLIPFIT_REQUIRE_SHARED=1)."""
    def need(path: Path) -> Path:
        if not Path(path).exists():
            _missing(f"shared data file not found: {path}")
        return Path(path)
    return need
