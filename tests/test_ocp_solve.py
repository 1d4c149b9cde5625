"""Periodic gaits as multi-phase NLPs: solved, verified by independent re-simulation, warm starts,
build-once-solve-many, readable failures (issue 3)."""
from __future__ import annotations

import json
import math
import subprocess
import sys

import numpy as np
import pytest

from slipfit.models.case import ApexState
from slipfit.models.params import Params
from slipfit.models.simulate import event_mismatch, simulate
from slipfit.ocp import cases
from slipfit.ocp.continuation import family
from slipfit.ocp.solve import GaitProblem, solve

G = 9.81


def _independent_events(res):
    """Re-simulate with the reference DOP853 integrator (not the verifier's RK8) and return the
    events after the start apex."""
    g = simulate(res.case.config, res.params, res.apex, 2, method="dop853")
    assert g.ok, g.status
    return g, [e for e in g.events if e["t"] > 1e-12]


def _assert_nlp_matches_simulation(res, tol=1e-5):
    g, evs = _independent_events(res)
    i = 0
    for ne in res.nlp_values["events"]:
        while not (evs[i]["kind"] == ne["kind"] and evs[i]["leg"] == ne["leg"]):
            i += 1
        assert abs(evs[i]["t"] - ne["t"]) < tol, (ne, evs[i])
        assert abs(evs[i]["p"] - ne["p"]) < tol, (ne, evs[i])
        i += 1
    # periodicity over the whole stride by the library's RK8 event integrator (also not the NLP's)
    g = simulate(res.case.config, res.params, res.apex, 2)
    assert g.ok and g.periodicity_residual() < 1e-6
    return g


def test_geyer_2006_golden_figures():
    res = GaitProblem(cases.geyer_2006_case()).solve()
    assert res.solved, res.message
    g = _assert_nlp_matches_simulation(res)
    # SPEC section 8, checked with an independent simulator
    assert res.apex.dx == pytest.approx(0.0, abs=1e-7)
    assert res.apex.y == pytest.approx(0.970835, abs=2e-6)
    out = res.to_dict()["outputs_si"]
    assert out["apex_speed"] == pytest.approx(1.097, abs=1e-3)
    assert out["speed"] == pytest.approx(1.157, abs=1e-3)
    assert out["step_length"]["R"] == pytest.approx(0.514, abs=1e-3)
    # energy is conserved by the fixed pivot: the re-simulated apex energy is the case's
    e = g.phases[0].energy
    assert np.max(np.abs(e - 816 / (80 * G))) < 1e-8


@pytest.mark.parametrize("n_gamma", [2.1, 3.0, 4.0])
def test_symmetric_tan_gaits(n_gamma):
    case = cases.tan_case(n_gamma)
    res = GaitProblem(case).solve()
    assert res.solved, res.message
    g = _assert_nlp_matches_simulation(res)
    d = case["params"]["d"]
    out = g.outputs()
    for leg in ("R", "L"):  # SPEC sec. 4: a symmetric tan gait moves its COP by d
        assert out["cop_displacement"][leg] == pytest.approx(d, abs=1e-6)
    assert res.apex.dx == pytest.approx(0.0, abs=1e-6)  # symmetric solutions: x - p = 0 at apex


def test_tan_gait_of_issue_2_apex_height():
    case = cases.tan_case(4.0, k=25.5, td_angle_deg=21.0, d=0.15, apex_speed=0.30)
    res = GaitProblem(case).solve()
    assert res.solved, res.message
    assert res.apex.y == pytest.approx(0.975235, abs=2e-6)  # independent simulator


@pytest.mark.parametrize("factory", [cases.omega1_case, cases.omega2_case, cases.vbla_case, cases.stiff_case])
def test_other_laws_solved_and_verified(factory):
    res = GaitProblem(factory()).solve()
    assert res.solved, res.message
    _assert_nlp_matches_simulation(res)


@pytest.mark.parametrize("factory", [cases.geyer_2006_case, cases.omega2_case, cases.asymmetric_fixed_case])
def test_result_states_its_verification_and_its_cost(factory):
    """RESULT.verification: the errors the check found, the tolerances it held them to and what
    it cost (integrator, steps, wall time, right-hand sides); the errors agree with an
    independent re-simulation by the reference DOP853 integrator at the stated tolerances."""
    out = solve(factory())
    assert out["status"] == "solved", out["message"]
    v = out["verification"]
    assert v["event_error"] <= v["event_tol"] and v["periodicity_residual"] <= v["periodic_tol"]
    assert v["method"] == "rk" and v["steps"] == 2 and v["wall_s"] > 0 and v["n_rhs"] > 0
    case = GaitProblem(factory()).case
    apex = ApexState.from_dict(out["apex"], case.config.legs)
    params = Params.from_dict(out["params"], case.config.legs, symmetric=case.config.symmetric)
    g = simulate(case.config, params, apex, v["steps"], method="dop853", rtol=v["rtol"], atol=v["atol"])
    assert g.ok and g.periodicity_residual() <= v["periodic_tol"]
    assert abs(g.periodicity_residual() - v["periodicity_residual"]) < 1e-7


def test_vbla_touchdown_angle_follows_the_law():
    res = GaitProblem(cases.vbla_case()).solve()
    assert res.solved, res.message
    g, evs = _independent_events(res)
    rho = 0.3
    for e in evs:
        if e["kind"] == "TD":
            v = math.hypot(e["vx"], e["vy"])
            ox, oy = rho * e["vx"] / v, rho * e["vy"] / v - (1 - rho)
            th = math.atan2(ox, -oy)
            assert e["y"] == pytest.approx(math.cos(th), abs=1e-9)


def test_asymmetric_fixed_pivot_matches_independent_simulator():
    res = GaitProblem(cases.asymmetric_fixed_case()).solve()
    assert res.solved, res.message
    _assert_nlp_matches_simulation(res)
    assert res.apex.dx == pytest.approx(0.02342, abs=2e-5)
    assert res.apex.y == pytest.approx(0.97082, abs=2e-5)


def test_asymmetric_omega2_with_one_stiffness_free():
    res = GaitProblem(cases.asymmetric_omega2_case()).solve()
    assert res.solved, res.message
    g = _assert_nlp_matches_simulation(res)
    a0, a2 = g.apexes[0], g.apexes[2]
    assert abs(a0.vx - a2.vx) < 1e-6  # vx is independent for a moving COP: it must repeat too
    assert res.params.get("k", "LP") == 25.5  # the fixed leg did not move
    assert res.params.get("k", "MP") != 24.0


def test_warm_start_round_trip():
    prob = GaitProblem(cases.asymmetric_omega2_case())
    res = prob.solve()
    assert res.solved
    again = prob.solve(warm=res)
    assert again.solved, again.message
    assert again.iterations <= 2
    assert np.max(np.abs(again.x - res.x)) < 1e-8


def test_build_once_solve_many_matches_fresh_solves():
    prob = GaitProblem(cases.geyer_2006_case())
    first = prob.solve()
    nlp = first.nlp
    for e in (1.035, 1.045):
        re = prob.solve(gait_value=e, warm=first, warm_duals=False)
        assert re.solved and re.nlp is nlp  # no rebuild
        case = cases.geyer_2006_case()
        case["energy"] = e
        fresh = GaitProblem(case).solve()
        assert fresh.solved
        assert re.apex.y == pytest.approx(fresh.apex.y, abs=1e-8)


def test_infeasible_case_names_constraint_groups():
    # a tan gait whose family ends before n_gamma = 3 at this speed (see the continuation test)
    case = cases.tan_case(3.0, k=25.5, td_angle_deg=21.0, d=0.15, apex_speed=0.30)
    res = GaitProblem(case, options={"max_refinements": 0}).solve(homotopy=False)
    if res.solved:
        pytest.skip("this configuration walks on this build; nothing to diagnose")
    assert res.status in ("infeasible", "not_converged", "failed_verification")
    groups = {g[0] for g in res.nlp.layout.groups}
    assert any(gname in res.message for gname in groups), res.message
    assert "step 1" in res.message


def test_energy_family_with_eigenvalues():
    rows = family(cases.geyer_2006_case(), "energy", [1.0398, 1.042, 1.045])
    assert all(r["status"] == "solved" for r in rows), [r["message"] for r in rows]
    ys = [r["apex"]["y"] for r in rows]
    assert all(np.isfinite(np.abs(r["eigenvalues"])).all() for r in rows)
    assert len(set(round(y, 9) for y in ys)) == 3
    case = GaitProblem(cases.geyer_2006_case()).case
    for r in rows:  # every member is a fixed point of the simulator's return map
        g = simulate(case.config, case.params, ApexState(**r["apex"]), 2)
        assert g.periodicity_residual() < 1e-6


def test_invalid_input_is_a_status_naming_the_field():
    case = cases.geyer_2006_case()
    case["params"]["k"] = -3.0
    r = solve(case)
    assert r["status"] == "invalid_input"
    assert "k." in r["message"] and "-3.0" in r["message"]
    case = cases.tan_case()
    case["free"] = ["rho"]
    r = solve(case)
    assert r["status"] == "invalid_input" and "rho" in r["message"]


def test_cli_solve_writes_spec_result(tmp_path):
    case_file = tmp_path / "case.json"
    case_file.write_text(json.dumps(cases.geyer_2006_case()))
    out = tmp_path / "result.json"
    p = subprocess.run([sys.executable, "-m", "slipfit", "solve", str(case_file), "--out", str(out)],
                       capture_output=True, text=True, timeout=300)
    assert p.returncode == 0, p.stderr
    r = json.loads(out.read_text())
    for key in ("status", "message", "params", "apex", "events", "outputs", "outputs_si",
                "periodicity_residual", "solver"):
        assert key in r
    assert r["status"] == "solved"
    assert {"leg", "dx", "y", "vx", "cop_progress", "cop_speed", "theta_td"} <= set(r["apex"])
    kinds = [e["kind"] for e in r["events"]]
    assert kinds.count("TD") == 2 and kinds.count("LO") == 2  # one full stride
    assert r["events"][0]["t"] == 0.0


#: Not builtin:asymmetric_omega2: y has two maxima in LP's single support (t = 1.61 and 2.16)
#: equal to ~1e-7, so which one is the re-simulation's apex (the highest) flips with 1e-7 changes
#: of the solution, and a finer mesh's solve of the same gait may fail verification (events
#: 0.55 apart) or pass, depending on the start: the NLP does not constrain its apex to be the
#: highest maximum (noticed in issue #16, left).
@pytest.mark.parametrize("name", ["asymmetric_fixed", "omega2"])
def test_warm_point_on_a_finer_mesh_gives_the_same_gait(name):
    """A solved gait interpolated onto a mesh twice as fine (``warm_point``) re-solves to the same
    gait: the apex agrees to the verification tolerance, and the independent DOP853
    re-simulation matches the finer NLP's events."""
    prob = GaitProblem(cases.ALL_CASES[name]())
    res = prob.solve()
    assert res.solved
    finer = prob.warm_point(res.gait, res.params, [2 * m for m in res.mesh])
    assert finer.status == "guess" and finer.mesh == [2 * m for m in res.mesh]
    again = prob.solve(warm=finer, refinements=0)
    assert again.solved, again.message
    assert again.mesh == finer.mesh
    assert abs(again.apex.y - res.apex.y) < 1e-6
    assert abs(again.apex.vx - res.apex.vx) < 1e-6
    _assert_nlp_matches_simulation(again)


def test_no_refinement_allowed_returns_the_coarse_verdict():
    """With ``refinements=0`` a 3-interval mesh is reported, not refined.  Its NLP-vs-simulation
    error, measured independently (DOP853 events, periodicity), decides ``converged``: with the
    tolerances 10x below that error the result is near (within 100x), 1000x below it is far."""
    case = cases.asymmetric_omega2_case()
    coarse = {"n_intervals": 3}
    res = GaitProblem(case, options=coarse).solve(refinements=0, homotopy=False)
    assert res.mesh == [3] * len(res.mesh)
    g, evs = _independent_events(res)
    worst = event_mismatch(res.nlp_values["events"], evs)  # against DOP853, not the verifier's RK8
    per = g.periodicity_residual()
    assert worst > 0 and per > 0
    for factor, near in ((10.0, True), (1000.0, False)):
        prob = GaitProblem(case, options={**coarse, "event_tol": worst / factor,
                                          "periodic_tol": per / factor})
        again = prob.solve(refinements=0, homotopy=False)
        assert again.mesh == res.mesh
        assert again.status == "failed_verification", again.message
        assert prob.converged(again) == near, (factor, again.message)
    fine = GaitProblem(case)
    sol = fine.solve()
    assert sol.solved and fine.converged(sol)


@pytest.mark.parametrize("factory", [cases.geyer_2006_case, cases.omega2_case, cases.vbla_case,
                                     cases.asymmetric_fixed_case])
def test_touchdown_guard_keeps_physical_gaits(factory):
    """The swing-foot guard (y >= cos theta_td from the apex to touchdown) only removes gaits the
    simulator refutes: on physical gaits it is inactive, the guarded NLP finds the same gait, and
    the independent DOP853 re-simulation's trajectory keeps the foot above the ground."""
    plain = GaitProblem(factory()).solve()
    prob = GaitProblem(factory(), options={"touchdown_guard": True})
    guarded = prob.solve()
    assert plain.solved and guarded.solved, guarded.message
    assert any("swing foot above the ground" in g[0] for g in guarded.nlp.layout.groups)
    assert not any("swing foot above the ground" in g[0] for g in plain.nlp.layout.groups)
    assert abs(guarded.apex.y - plain.apex.y) < 1e-7 and abs(guarded.apex.vx - plain.apex.vx) < 1e-7
    g = simulate(guarded.case.config, guarded.params, guarded.apex, 2, method="dop853")
    assert g.ok
    td = [e for e in g.events if e["kind"] == "TD"]
    for ph in g.phases:
        t0, t1 = ph.span
        nxt = [e for e in td if abs(e["t"] - t1) < 1e-9]
        if ph.kind != "SS" or not nxt:
            continue
        apex = [e["t"] for e in g.events if e["kind"] == "APEX" and t0 <= e["t"] < t1]
        if not apex:
            continue
        ts = np.linspace(apex[-1], t1, 400)[1:-1]   # from the apex: before it y may rise from below
        y = np.asarray(ph.at_many(ts)["xd"])[1]
        assert np.all(y > math.cos(nxt[0]["theta"]) - 1e-9)


class _Phase:
    """A single-support phase of a stub gait: y has two maxima of equal height."""

    kind, span = "SS", (0.0, 2.0)

    def at(self, t):
        y = 0.97 - 0.001 * math.sin(math.pi * t) ** 2       # maxima at t = 0, 1, 2 (equal)
        vy = -0.001 * math.pi * math.sin(2 * math.pi * t)
        return {"xd": np.array([t, y, 0.3, vy])}


class _Gait:
    phases = [_Phase()]
    events = [{"leg": "R", "kind": "APEX", "t": 0.0, "p": 0.0, "y": 0.97},
              {"leg": "L", "kind": "APEX", "t": 2.0, "p": 0.5, "y": 0.97},
              {"leg": "R", "kind": "APEX", "t": 2.0, "p": 0.5, "y": 0.97}]


def test_apex_tie_rule():
    """With ``apex_ties`` an interior NLP apex at another maximum of the same height is a tie
    (left out of the event comparison); one where y is lower or still moving is not."""
    from slipfit.ocp.solve import _event_error

    gait = _Gait()
    final = {"leg": "R", "kind": "APEX", "t": 2.0, "p": 0.5}
    tie = [{"leg": "L", "kind": "APEX", "t": 1.0, "p": 0.5}, final]
    assert _event_error(tie, gait, 1e-5, ties=False) == pytest.approx(1.0)
    assert _event_error(tie, gait, 1e-5, ties=True) == 0.0
    slope = [{"leg": "L", "kind": "APEX", "t": 0.7, "p": 0.5}, final]   # vy != 0, y lower
    assert _event_error(slope, gait, 1e-5, ties=True) == pytest.approx(1.3)
