"""The gait atlas (slipfit.ocp.atlas): its gaits are periodic gaits, a cold solve starts from it
and reaches the same gait as from the apex-height scan, the scan is the fallback, and a user's
own gaits round-trip through their folder."""
from __future__ import annotations

import json
import math

import pytest

from slipfit.models.case import ApexState
from slipfit.models.params import ModelConfig
from slipfit.models.simulate import simulate
from slipfit.ocp import atlas, cases
from slipfit.ocp.solve import GaitProblem

#: Built-in cases whose structure the shipped atlas covers (fixed pivot, tan, omega2, VBLA,
#: asymmetric fixed pivot).
COVERED = ["geyer_2006", "tan_3", "omega2", "vbla", "asymmetric_fixed"]
#: Cases with more than one periodic gait at their values: builtin:vbla (k~ 20, rho 0.3, apex
#: speed 0.35) walks periodically from apex heights 0.9706 and 0.9841 (both verified).
SEVERAL_GAITS = {"vbla"}


def _shipped() -> list:
    return sorted(atlas.PACKAGE_DIR.glob("*.json"))


def test_every_shipped_structure_has_gaits_and_they_are_periodic():
    files = _shipped()
    assert len(files) >= 8, f"atlas files shipped: {[f.name for f in files]}"
    for f in files:
        doc = json.loads(f.read_text())
        s = doc["structure"]
        cfg = ModelConfig(s["cop"], s["touchdown"], ("R", "L"), s["symmetric"], s["vbla_normalised"])
        assert atlas.structure_name(cfg) == f.stem
        gaits = atlas.entries(cfg)
        assert len(gaits) >= (10 if cfg.symmetric else 1), f"{f.name}: only {len(gaits)} gaits"
        # an independent check of the data: re-simulate three of them from their stored apex
        for g in (gaits[0], gaits[len(gaits) // 2], gaits[-1]):
            from slipfit.models.params import Params

            raw = {n: {"R": v[0], "L": v[1]} for n, v in g.params.items()}
            params = Params.from_dict(raw, cfg.legs, symmetric=False)
            a = g.apex
            apex = ApexState("R", a["dx"], a["y"], g.apex_speed, a.get("cop_progress", 0.0),
                             a.get("cop_speed", 0.0), a.get("theta_td"))
            steps = 1 if cfg.symmetric else 2
            sim = simulate(cfg, params, apex, steps)
            assert sim.ok, f"{f.name}: stored gait fell: {sim.status}"
            b = sim.apexes[steps]
            assert max(abs(b.dx - apex.dx), abs(b.y - apex.y), abs(b.vx - apex.vx)) < 1e-6, f.name


@pytest.mark.parametrize("name", COVERED)
def test_cold_solve_starts_from_the_atlas_and_finds_the_scans_gait(name):
    prob = GaitProblem(cases.ALL_CASES[name]())
    from_atlas = prob.solve()
    assert from_atlas.solved, from_atlas.message
    assert from_atlas.guess == "atlas", from_atlas.notes
    assert any("atlas gait" in n for n in from_atlas.notes)
    from_scan = prob.solve_once(use_atlas=False)
    assert from_scan.solved and from_scan.guess == "scan"
    a, b = from_atlas.apex, from_scan.apex
    if name in SEVERAL_GAITS:  # two fixed points of the apex map: each start may find either
        for res in (from_atlas, from_scan):
            g = simulate(res.case.config, res.params, res.apex, 4)  # independent: 4 steps
            assert g.ok and abs(g.apexes[4].y - res.apex.y) < 1e-6
        return
    assert abs(a.y - b.y) < 1e-6 and abs(a.vx - b.vx) < 1e-6 and abs(a.dx - b.dx) < 1e-6
    # and the RESULT says where its start came from
    assert from_atlas.to_dict()["solver"]["initial_guess"] == "atlas"


def test_without_atlas_gaits_the_scan_is_the_fallback_and_says_so(monkeypatch, tmp_path):
    monkeypatch.setattr(atlas, "PACKAGE_DIR", tmp_path)
    atlas._entries.cache_clear()
    try:
        res = GaitProblem(cases.ALL_CASES["geyer_2006"]()).solve()
    finally:
        atlas._entries.cache_clear()
    assert res.solved and res.guess == "scan"
    assert any("atlas has no gait of fixed-angle-sym" in n for n in res.notes), res.notes


def test_user_gaits_round_trip_through_their_folder(monkeypatch, tmp_path):
    monkeypatch.setattr(atlas, "PACKAGE_DIR", tmp_path / "empty")
    monkeypatch.setenv("SLIPFIT_ATLAS_DIR", str(tmp_path / "mine"))
    atlas._entries.cache_clear()
    try:
        case = cases.tan_case(3.0, k=24.0, td_angle_deg=21.0, apex_speed=0.33)
        res = GaitProblem(case).solve()
        assert res.solved and res.guess == "scan"
        assert atlas.add_results([res]) == {"tan-angle-sym": 1}
        cfg = res.case.config
        (g, dist), = atlas.nearest(cfg, res.case.params, "R", "apex_speed", 0.33, n=1)
        assert dist < 1e-9 and abs(g.apex["y"] - res.apex.y) < 1e-12
        again = GaitProblem(case).solve()
        assert again.solved and again.guess == "atlas"
        assert abs(again.apex.y - res.apex.y) < 1e-7
        # an unsolved result is never stored
        assert atlas.add_results([GaitProblem(case).warm_point(res.gait)]) == {}
    finally:
        atlas._entries.cache_clear()


def test_an_unreadable_user_file_is_named_and_the_solve_goes_on(monkeypatch, tmp_path):
    monkeypatch.setenv("SLIPFIT_ATLAS_DIR", str(tmp_path))
    (tmp_path / "fixed-angle-sym.json").write_text("{not json")
    atlas._entries.cache_clear()
    try:
        with pytest.warns(UserWarning, match="fixed-angle-sym.json is not readable"):
            res = GaitProblem(cases.ALL_CASES["geyer_2006"]()).solve()
    finally:
        atlas._entries.cache_clear()
    assert res.solved


def test_an_energy_case_takes_the_atlas_apex_at_its_own_energy():
    case = cases.ALL_CASES["geyer_2006"]()
    prob = GaitProblem(case)
    cfg, params = prob.case.config, prob.case.params
    (g, _), = atlas.nearest(cfg, params, "R", "energy", prob.case.gait_value, n=1)
    a = atlas.start_apex(g, cfg, "R", "energy", prob.case.gait_value, params)
    from slipfit.models.dynamics import apex_energy

    lp = params.leg("R")
    assert math.isclose(apex_energy(a.dx, a.y, a.vx, lp["k"], lp["k_nl"]), prob.case.gait_value,
                        rel_tol=1e-12)
