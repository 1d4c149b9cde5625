"""The disk cache of the simulator's phase Functions (slipfit.models.integrate.rk_functions over
slipfit.models.diskcache): Functions read back from disk simulate the same gait as derived ones
(and as the independent scipy path), in this process and in a new one; a corrupt entry, a law
that is not slipfit's own, a disabled cache and an unwritable folder derive them instead."""
from __future__ import annotations

import dataclasses
import os
import subprocess
import sys
import textwrap

import numpy as np
import pytest

from slipfit.models import integrate
from slipfit.models.simulate import simulate
from slipfit.ocp.cases import ALL_CASES
from slipfit.ocp.solve import GaitProblem


@pytest.fixture
def sim_cache(tmp_path, monkeypatch):
    """An empty cache folder and an empty in-process store of phase Functions."""
    monkeypatch.setenv("SLIPFIT_CACHE_DIR", str(tmp_path / "cache"))
    integrate.rk_functions.cache_clear()
    yield tmp_path / "cache" / "sim"
    integrate.rk_functions.cache_clear()


@pytest.fixture(scope="module")
def tan_gait():
    """A solved and verified periodic gait of an algebraic COP law (tan, n_gamma 3)."""
    res = GaitProblem(ALL_CASES["tan_3"]()).solve()
    assert res.solved, res.message
    return res


def _entries(folder):
    return sorted(p.name for p in folder.glob("sim-*")) if folder.is_dir() else []


def _count_derivations(monkeypatch) -> list:
    calls: list = []
    derive = integrate._build_rk_functions

    def counted(*args):
        calls.append(args)
        return derive(*args)

    monkeypatch.setattr(integrate, "_build_rk_functions", counted)
    return calls


def _event_times(gait) -> np.ndarray:
    return np.array([e["t"] for e in gait.events])


def test_stored_phase_functions_simulate_the_same_gait(sim_cache, tan_gait, monkeypatch):
    res = tan_gait
    calls = _count_derivations(monkeypatch)
    derived = simulate(res.case.config, res.params, res.apex, 2)
    assert derived.ok, derived.status
    assert len(calls) == 2  # single support (with touchdown) and double support, derived once
    assert len(_entries(sim_cache)) == 4  # each: its .casadi Functions and .json record

    integrate.rk_functions.cache_clear()  # as in a new process
    calls.clear()
    loaded = simulate(res.case.config, res.params, res.apex, 2)
    assert calls == []  # read back, not derived
    assert loaded.ok, loaded.status
    np.testing.assert_array_equal(_event_times(loaded), _event_times(derived))
    assert loaded.apexes == derived.apexes
    # and both agree with the independent path (scipy's DOP853 with Python events)
    ref = simulate(res.case.config, res.params, res.apex, 2, method="dop853")
    assert ref.ok, ref.status
    np.testing.assert_allclose(_event_times(loaded), _event_times(ref), rtol=0, atol=1e-8)
    assert loaded.periodicity_residual() < 1e-7


def test_a_new_process_reads_the_stored_functions(sim_cache, tan_gait):
    res = tan_gait
    simulate(res.case.config, res.params, res.apex, 1)  # stores the single-support Functions
    assert _entries(sim_cache)
    code = textwrap.dedent(f"""
        from slipfit.models import integrate
        def never(*a):
            raise SystemExit("derived although stored")
        integrate._build_rk_functions = never
        f = integrate.rk_functions("tan", 1, "angle", True)
        print(f.nd, f.na, f.chunk.name(), f.dense.name())
    """)
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, timeout=120,
                         env={**os.environ, "SLIPFIT_CACHE_DIR": str(sim_cache.parent)})
    assert out.returncode == 0, out.stderr + out.stdout
    f = integrate.rk_functions("tan", 1, "angle", True)
    assert out.stdout.split() == [str(f.nd), str(f.na), f.chunk.name(), f.dense.name()]


def test_a_corrupt_entry_is_derived_again_and_replaced(sim_cache, monkeypatch):
    integrate.rk_functions("fixed", 1, "angle", True)
    (stored,) = sim_cache.glob("sim-*.casadi")
    good = stored.read_bytes()
    stored.write_bytes(good[: len(good) // 2])  # a truncated file
    integrate.rk_functions.cache_clear()
    calls = _count_derivations(monkeypatch)
    f = integrate.rk_functions("fixed", 1, "angle", True)
    assert len(calls) == 1 and f.nd == 4
    assert stored.read_bytes() == good  # written again, whole


def test_a_law_that_is_not_slipfits_own_is_never_stored(sim_cache):
    from slipfit.models.laws import COP_LAWS, register_cop_law

    original = COP_LAWS["fixed"]
    register_cop_law(dataclasses.replace(original), replace=True)  # same name, another record
    try:
        f = integrate.rk_functions("fixed", 2, None, True)
    finally:
        register_cop_law(original, replace=True)
        integrate.rk_functions.cache_clear()
    assert f.n_stance == 2 and _entries(sim_cache) == []
    integrate.rk_functions("fixed", 2, None, True)
    assert len(_entries(sim_cache)) == 2


def test_a_disabled_or_unwritable_cache_derives_the_functions(tmp_path, monkeypatch):
    integrate.rk_functions.cache_clear()
    calls = _count_derivations(monkeypatch)
    try:
        monkeypatch.setenv("SLIPFIT_CACHE_DIR", "off")
        assert integrate.rk_functions("fixed", 1, "angle", True).nd == 4
        blocker = tmp_path / "file"
        blocker.write_text("not a folder")
        monkeypatch.setenv("SLIPFIT_CACHE_DIR", str(blocker / "cache"))
        integrate.rk_functions.cache_clear()
        assert integrate.rk_functions("fixed", 1, "angle", True).nd == 4
    finally:
        integrate.rk_functions.cache_clear()
    assert len(calls) == 2
    assert not any(tmp_path.rglob("sim-*"))
