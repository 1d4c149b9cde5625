"""The disk cache of built NLPs (slipfit.ocp.nlpcache): a stored NLP solves to the same verified
gait as a freshly built one, in this process and in a new one; corrupt entries, an unwritable
folder, another CasADi version and a disabled cache all fall back to building."""
from __future__ import annotations

import json
import os
import shutil
import subprocess
import sys
import textwrap

import casadi as ca
import numpy as np
import pytest

from slipfit.models import diskcache
from slipfit.ocp import nlpcache
from slipfit.ocp import solve as solve_mod
from slipfit.ocp.cases import ALL_CASES
from slipfit.ocp.solve import GaitProblem, SolveOptions, build_nlp


@pytest.fixture
def cache(tmp_path, monkeypatch):
    """An empty cache folder, and an empty in-process NLP cache (so every NLP is loaded or built)."""
    monkeypatch.setenv("SLIPFIT_CACHE_DIR", str(tmp_path / "cache"))
    monkeypatch.setattr(solve_mod, "_NLP_CACHE", {})
    return tmp_path / "cache" / "nlp"


def _solve(name: str):
    solve_mod._NLP_CACHE.clear()
    return GaitProblem(ALL_CASES[name]()).solve()


def _entries(folder):
    return sorted(p.name for p in folder.glob("nlp-*")) if folder.is_dir() else []


@pytest.mark.parametrize("name", ["geyer_2006", "tan_3"])  # a fixed COP, an algebraic (DAE) COP
def test_a_stored_nlp_solves_to_the_same_verified_gait(cache, name):
    built = _solve(name)
    assert built.nlp.build_info["source"] == "built" and built.solved
    assert len(_entries(cache)) == 2  # the .casadi functions and their .json record
    loaded = _solve(name)
    assert loaded.nlp.build_info["source"] == "cache"
    assert loaded.nlp is not built.nlp
    # every solve is verified by re-simulating the NLP's apex (status solved only then)
    assert loaded.solved, loaded.message
    assert not [n for n in loaded.notes if "cache" in n]
    np.testing.assert_allclose(loaded.x, built.x, rtol=0, atol=1e-9)
    assert loaded.mesh == built.mesh and loaded.iterations == built.iterations
    # the restored NLP evaluates, bounds and reports like the built one at the same point
    p = built.nlp.parameter_vector(built.params, built.case.gait_value)
    assert loaded.nlp.evaluate(built.x, p) == built.nlp.evaluate(built.x, p)
    for attr in ("lbx", "ubx", "lbg", "ubg"):
        np.testing.assert_array_equal(getattr(loaded.nlp, attr), getattr(built.nlp, attr))
    assert loaded.nlp.layout.groups == built.nlp.layout.groups
    assert loaded.nlp.layout.p_names == built.nlp.layout.p_names
    g = np.array(ca.Function("g", [loaded.nlp.x, loaded.nlp.p], [loaded.nlp.g])(built.x, p)).ravel()
    assert loaded.nlp.violations(g) == built.nlp.violations(g)
    with pytest.raises(AttributeError, match="restored from the NLP cache"):
        loaded.nlp.symbols


def test_a_new_process_loads_the_nlp_instead_of_building_it(cache):
    code = textwrap.dedent("""
        from slipfit.ocp.cases import ALL_CASES
        from slipfit.ocp.solve import GaitProblem
        r = GaitProblem(ALL_CASES["geyer_2006"]()).solve()
        print(r.nlp.build_info["source"], r.status)
    """)
    runs = [subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True)
            for _ in range(2)]
    assert [r.stdout.split() for r in runs] == [["built", "solved"], ["cache", "solved"]]


@pytest.mark.parametrize("which", ["casadi", "json"])
def test_a_corrupt_entry_is_rebuilt_with_a_note(cache, which):
    first = _solve("geyer_2006")
    target = next(cache.glob(f"nlp-*.{which}"))
    raw = target.read_bytes()
    target.write_bytes(raw[: len(raw) // 2] + b"\x00garbage")
    again = _solve("geyer_2006")
    assert again.nlp.build_info["source"] == "built" and again.solved
    note = [n for n in again.notes if n.startswith("NLP cache not used")]
    assert len(note) == 1 and "corrupt" in note[0] and target.name in note[0]
    np.testing.assert_allclose(again.x, first.x, rtol=0, atol=1e-9)
    # the rebuilt NLP was stored again: the next process (here: solve) loads it
    assert _solve("geyer_2006").nlp.build_info["source"] == "cache"


def test_an_unwritable_folder_builds_with_a_note(tmp_path, monkeypatch):
    blocker = tmp_path / "a-file"
    blocker.write_text("not a folder")
    monkeypatch.setenv("SLIPFIT_CACHE_DIR", str(blocker / "cache"))  # root cannot write there either
    monkeypatch.setattr(solve_mod, "_NLP_CACHE", {})
    res = _solve("geyer_2006")
    assert res.solved and res.nlp.build_info["source"] == "built"
    note = [n for n in res.notes if n.startswith("NLP cache not used")]
    assert len(note) == 1 and "cannot write" in note[0]
    d = solve_mod.solve(ALL_CASES["geyer_2006"]())  # the RESULT dict carries it as well
    assert d["status"] == "solved" and any("cannot write" in n for n in d["notes"])


def test_another_casadi_version_misses(cache, monkeypatch):
    _solve("geyer_2006")
    assert len(_entries(cache)) == 2
    monkeypatch.setattr(ca, "__version__", ca.__version__ + ".other")
    res = _solve("geyer_2006")
    assert res.nlp.build_info["source"] == "built" and res.solved
    assert not [n for n in res.notes if "cache" in n]  # a miss is not a failure
    assert len(_entries(cache)) == 4  # its own entry beside the other version's


def test_the_cache_can_be_disabled(tmp_path, monkeypatch):
    monkeypatch.setenv("SLIPFIT_CACHE_DIR", "off")
    monkeypatch.setattr(solve_mod, "_NLP_CACHE", {})
    assert nlpcache.cache_dir() is None
    res = _solve("geyer_2006")
    assert res.solved and res.nlp.build_info["source"] == "built"
    assert not [n for n in res.notes if "cache" in n]


def test_cache_folder_from_the_environment(tmp_path, monkeypatch):
    monkeypatch.setenv("SLIPFIT_CACHE_DIR", str(tmp_path / "c"))
    assert nlpcache.cache_dir() == tmp_path / "c" / "nlp"
    monkeypatch.delenv("SLIPFIT_CACHE_DIR")
    monkeypatch.setenv("XDG_CACHE_HOME", str(tmp_path / "xdg"))
    assert nlpcache.cache_dir() == tmp_path / "xdg" / "slipfit" / "nlp"
    monkeypatch.delenv("XDG_CACHE_HOME")
    monkeypatch.setenv("HOME", str(tmp_path / "home"))
    assert nlpcache.cache_dir() == tmp_path / "home" / ".cache" / "slipfit" / "nlp"


def test_a_law_replacing_a_built_in_under_its_name_is_not_stored():
    import dataclasses

    from slipfit.models.laws import COP_LAWS, register_cop_law
    from slipfit.models.params import ModelConfig

    assert nlpcache.storable(ModelConfig("tan", "vbla"))
    original = COP_LAWS["fixed"]
    register_cop_law(dataclasses.replace(original), replace=True)  # same name, another record
    try:
        assert not nlpcache.storable(ModelConfig("fixed"))
    finally:
        register_cop_law(original, replace=True)
    assert nlpcache.storable(ModelConfig("fixed"))


def test_nlps_with_an_objective_hook_are_not_stored(cache):
    case = GaitProblem(ALL_CASES["geyer_2006"]()).case
    free = case.free_params()
    nlp = build_nlp(case, free, False, [4, 4, 4], SolveOptions(), hook=lambda sym: 0 * sym.durations[0],
                    hook_key="zero")
    assert nlp.build_info["source"] == "built" and nlp.cache_note is None
    assert _entries(cache) == []
    plain = build_nlp(case, free, False, [4, 4, 4], SolveOptions())
    assert plain is not nlp and len(_entries(cache)) == 2


def _plain_nlp(mesh):
    case = GaitProblem(ALL_CASES["geyer_2006"]()).case
    solve_mod._NLP_CACHE.clear()
    return case, build_nlp(case, case.free_params(), False, mesh, SolveOptions())


@pytest.mark.skipif(not any(shutil.which(c) for c in ("cc", "gcc")), reason="no C compiler")
def test_a_compiled_entry_solves_as_the_expression_graph(cache, monkeypatch):
    monkeypatch.setenv("SLIPFIT_CACHE_DIR", "off")
    case, plain = _plain_nlp([2, 2, 2])
    assert plain.compiled is None
    monkeypatch.setenv("SLIPFIT_CACHE_DIR", str(cache.parent))
    monkeypatch.setenv("SLIPFIT_CACHE_COMPILE", "1")
    _, stored = _plain_nlp([2, 2, 2])  # built, stored, compiled
    _, loaded = _plain_nlp([2, 2, 2])  # loaded with its library
    assert stored.build_info["compiled"] and stored.build_info["source"] == "built"
    assert loaded.build_info["compiled"] and loaded.build_info["source"] == "cache"
    assert loaded.compiled and loaded.compiled.endswith(".so") and loaded.cache_note is None
    _assert_same_solve(case, plain, loaded)


def _assert_same_solve(case, plain, other):
    """IPOPT from one start on both NLPs: the same status and the same solution."""
    p = plain.parameter_vector(case.params, case.gait_value)
    x0 = np.clip(np.full(plain.lbx.size, 0.5), plain.lbx, plain.ubx)
    sols = []
    for nlp in (plain, other):
        s = nlp.solver()
        sol = s(x0=x0, p=p, lbx=nlp.lbx, ubx=nlp.ubx, lbg=nlp.lbg, ubg=nlp.ubg)
        sols.append((s.stats()["return_status"], np.array(sol["x"]).ravel()))
    assert sols[0][0] == sols[1][0]
    np.testing.assert_allclose(sols[1][1], sols[0][1], rtol=0, atol=1e-7)


@pytest.mark.skipif(not any(shutil.which(c) for c in ("cc", "gcc")), reason="no C compiler")
def test_a_background_compile_serves_the_next_process(cache, monkeypatch):
    """SLIPFIT_CACHE_COMPILE=background: storing an entry does not compile it in this process
    but leaves a marker and a detached compile; a second store of the same key while it runs
    starts none; once the library is there, a load uses it and solves as the expression graph."""
    import time

    monkeypatch.setenv("SLIPFIT_CACHE_DIR", "off")
    case, plain = _plain_nlp([2, 2, 2])
    monkeypatch.setenv("SLIPFIT_CACHE_DIR", str(cache.parent))
    monkeypatch.setenv("SLIPFIT_CACHE_COMPILE", "background")
    _, stored = _plain_nlp([2, 2, 2])
    assert stored.compiled is None and stored.cache_note is None
    pending = list(cache.glob("nlp-*.so.pending"))
    assert len(pending) == 1
    key = json.loads(pending[0].read_text())
    assert nlpcache.entry_paths(cache, key)[0].exists()  # the marker holds the entry's key
    started = pending[0].stat().st_mtime_ns
    assert nlpcache.start_background_compile(cache, key, "cc") is None
    assert pending[0].stat().st_mtime_ns == started  # one is running: none started again
    deadline = time.monotonic() + 300
    while pending[0].exists() and time.monotonic() < deadline:
        time.sleep(0.2)
    assert not pending[0].exists(), "the background compile did not finish in 300 s"
    assert len(list(cache.glob("nlp-*.so"))) == 1
    _, loaded = _plain_nlp([2, 2, 2])
    assert loaded.build_info["source"] == "cache" and loaded.compiled
    _assert_same_solve(case, plain, loaded)


def test_an_unknown_compile_value_is_a_note(cache, monkeypatch):
    monkeypatch.setenv("SLIPFIT_CACHE_COMPILE", "sometimes")
    _, nlp = _plain_nlp([2, 2, 2])
    assert nlp.compiled is None and "SLIPFIT_CACHE_COMPILE='sometimes'" in nlp.cache_note
    assert not list(cache.glob("nlp-*.so*"))


def test_a_failing_compiler_is_a_note(cache, monkeypatch):
    monkeypatch.setenv("SLIPFIT_CACHE_COMPILE", "1")
    monkeypatch.setenv("CC", shutil.which("false") or "/bin/false")
    _, nlp = _plain_nlp([2, 2, 2])
    assert nlp.compiled is None and nlp.build_info["source"] == "built"
    assert nlp.cache_note.startswith("NLP cache: not compiled")
    assert len(_entries(cache)) == 2  # stored all the same
    _, again = _plain_nlp([2, 2, 2])
    assert again.build_info["source"] == "cache" and "not compiled" in again.cache_note


def test_pruning_removes_the_least_recently_used_entries(cache):
    for mesh in ([2, 2, 2], [3, 3, 3], [4, 4, 4]):
        _plain_nlp(mesh)
    assert len(_entries(cache)) == 6
    for k, record in enumerate(sorted(cache.glob("nlp-*.json"))):
        os.utime(record, (1e9 + k, 1e9 + k))  # long unused, in a known order
    _plain_nlp([2, 2, 2])  # loaded: now the most recently used
    used = {p.stem: p.stat().st_mtime for p in cache.glob("nlp-*.json")}
    recent = max(used, key=used.get)
    assert used[recent] > 1e9 + 10
    sizes = sum(p.stat().st_size for p in cache.glob("nlp-*"))
    removed = diskcache.prune(cache, max_bytes=sizes // 2)
    assert removed  # half the size cannot hold every entry
    oldest_first = sorted((t, n) for n, t in used.items())
    assert removed == [n for _, n in oldest_first[:len(removed)]] and recent not in removed
    assert sum(p.stat().st_size for p in cache.glob("nlp-*")) <= sizes // 2
    assert _plain_nlp([2, 2, 2])[1].build_info["source"] == "cache"


@pytest.mark.skipif(not any(shutil.which(c) for c in ("cc", "gcc")), reason="no C compiler")
def test_the_solve_command_compiles_in_the_background_by_default(tmp_path):
    """``slipfit solve`` with SLIPFIT_CACHE_COMPILE unset stores the NLP and leaves it to a
    background compile; the next run loads the library and returns the same RESULT."""
    import time

    env = {**os.environ, "SLIPFIT_CACHE_DIR": str(tmp_path / "cache")}
    env.pop("SLIPFIT_CACHE_COMPILE")
    results = []
    for k in range(2):
        out = tmp_path / f"r{k}.json"
        r = subprocess.run([sys.executable, "-m", "slipfit", "solve", "builtin:geyer_2006",
                            "--out", str(out)], env=env, capture_output=True, text=True)
        assert r.returncode == 0, r.stderr
        results.append(json.loads(out.read_text()))
        deadline = time.monotonic() + 300
        while list((tmp_path / "cache" / "nlp").glob("*.pending")) and time.monotonic() < deadline:
            time.sleep(0.2)
        assert len(list((tmp_path / "cache" / "nlp").glob("nlp-*.so"))) == 1
    first, second = results
    assert first["status"] == second["status"] == "solved"
    for name, values in first["outputs"].items():
        for leg, value in (values.items() if isinstance(values, dict) else [(None, values)]):
            other = second["outputs"][name] if leg is None else second["outputs"][name][leg]
            assert other == pytest.approx(value, rel=1e-7, abs=1e-9), (name, leg)


def test_solvers_of_other_options_reuse_the_first_ones_derivatives(monkeypatch):
    """A second IPOPT option set of one NLP takes the first solver's gradient, Jacobian and
    Hessian (the very Functions, not derived again); a solver that derives them afresh has the
    same graphs and, from the same start with the same options, the same solution."""
    monkeypatch.setenv("SLIPFIT_CACHE_DIR", "off")
    case, nlp = _plain_nlp([3, 3, 3])
    first = nlp.solver()
    other = nlp.solver(ipopt={"max_iter": 250})
    fresh = ca.nlpsol("fresh", "ipopt", {"x": nlp.x, "p": nlp.p, "f": nlp.f, "g": nlp.g},
                      {"print_time": False, "ipopt.print_level": 0, "ipopt.sb": "yes"})
    for fn in nlp.DERIVATIVES.values():
        assert hash(other.get_function(fn)) == hash(first.get_function(fn))
        assert hash(fresh.get_function(fn)) != hash(first.get_function(fn))
        assert fresh.get_function(fn).serialize() == first.get_function(fn).serialize()
    p = nlp.parameter_vector(case.params, case.gait_value)
    x0 = np.clip(np.full(nlp.lbx.size, 0.5), nlp.lbx, nlp.ubx)
    nlp._solvers = {}  # the same option set as the only solver: it derives its own
    derived = nlp.solver(ipopt={"max_iter": 250})
    assert hash(derived.get_function("nlp_hess_l")) != hash(first.get_function("nlp_hess_l"))
    bounds = dict(lbx=nlp.lbx, ubx=nlp.ubx, lbg=nlp.lbg, ubg=nlp.ubg)
    a = other(x0=x0, p=p, **bounds)
    b = derived(x0=x0, p=p, **bounds)
    assert other.stats()["return_status"] == derived.stats()["return_status"]
    assert other.stats()["iter_count"] == derived.stats()["iter_count"]
    np.testing.assert_allclose(np.array(a["x"]).ravel(), np.array(b["x"]).ravel(), rtol=0, atol=1e-9)
