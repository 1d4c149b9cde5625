"""Fitting: objective, multistart, recovery from simulator-generated subjects, bad input."""
from __future__ import annotations

import argparse
import copy
import math

import numpy as np
import pytest

from slipfit.commands.fit import add_parser as add_fit_parser
from slipfit.fits.fitting.fit import fit
from slipfit.fits.fitting.multistart import FreeVar, sample_starts
from slipfit.models.status import closest_to_solved
from slipfit.ocp.cases import asymmetric_omega2_case

from _fit_synth import synthetic_subject  # registered by conftest.py

TAN = {"model": {"cop": "tan", "symmetric": True, "legs": ["R", "L"]},
       "params": {"k": 20.0, "td_angle": 0.35, "d": 0.15, "n_gamma": 3.0}, "apex_speed": 0.35}
VBLA = {"model": {"cop": "fixed", "touchdown": "vbla", "symmetric": True, "legs": ["R", "L"]},
        "params": {"k": 20.0, "rho": 0.3}, "apex_speed": 0.35}
OMEGA2 = asymmetric_omega2_case()  # hemiparetic-style gait, k.MP solved for periodicity


def _rel(a, b):
    return abs(a - b) / abs(b)


@pytest.fixture(scope="module")
def tan_subject():
    return synthetic_subject(TAN)


@pytest.fixture(scope="module")
def vbla_subject():
    return synthetic_subject(VBLA)


# ---------------------------------------------------------------------- bad input
BASE = {"id": "s", "mass_kg": 70.0, "leg_length_m": 1.0, "legs": ["R", "L"],
        "targets": {"step_length": {"R": 0.6, "L": 0.6}, "single_support": {"R": 0.4, "L": 0.4}},
        "grf": {"R": {"t": [0.0, 0.2, 0.4, 0.6], "fy": [0, 1.0, 1.0, 0], "unit": "BW"}}}


@pytest.mark.parametrize("change, field", [
    (lambda d: d.pop("mass_kg"), "mass_kg"),
    (lambda d: d["targets"]["single_support"].update(R=-0.4), "targets.single_support.R"),
    (lambda d: d["grf"]["R"].update(t=[-0.1, 0.2, 0.4, 0.6]), "grf.R.t"),
    (lambda d: d["targets"]["step_length"].update(X=0.6), "targets.step_length.X"),
    (lambda d: d["grf"]["R"].update(t=[0.0, float("nan"), 0.4, 0.6]), "grf.R.t"),
    (lambda d: d["grf"]["R"].update(t=[0.0, 0.4, 0.2, 0.6]), "grf.R.t"),
    (lambda d: d.update(grf={"Q": d["grf"]["R"]}), "grf.Q"),
])
def test_bad_subject_raises_naming_the_field(change, field):
    d = copy.deepcopy(BASE)
    change(d)
    with pytest.raises(ValueError, match=field.replace(".", r"\.")):
        fit(d, starts=1)


def test_all_zero_weights_raise():
    with pytest.raises(ValueError, match="weights"):
        fit(copy.deepcopy(BASE), weights={"spatiotemporal": 0, "grf": 0, "stance_time": 0, "power": 0})


def test_bad_options_raise():
    with pytest.raises(ValueError, match="free entry"):
        fit(copy.deepcopy(BASE), free=["q.R"])
    with pytest.raises(ValueError, match="unknown fit option"):
        fit(copy.deepcopy(BASE), bogus=1)


def test_all_starts_fail_reports_reasons():
    d = copy.deepcopy(BASE)
    d["model"] = {"cop": "fixed", "symmetric": True}
    d["params"] = {"k": 1.0, "td_angle": 0.6}
    res = fit(d, free=["k"], starts=2, apex_speed=0.05, identifiability=False,
              start_box=1.0, fallback=False)
    out = res.to_dict()
    # a SPEC status (section 9), the closest any start came to a solution
    assert out["status"] in {"infeasible", "not_converged", "failed_verification"}
    assert not res.solved
    assert len(out["starts"]) == 2
    assert all(s["status"] == "failed" and s["reason"] for s in out["starts"])
    assert out["status"] == closest_to_solved(s["solver_status"] for s in out["starts"])
    assert "start 0" in out["message"]


# ---------------------------------------------------------------------- multistart
def test_starts_are_seeded_and_within_bounds():
    free = [FreeVar("k.MP", "k", "MP", 1.0, 1000.0, True, 20.0),
            FreeVar("td_angle.MP", "td_angle", "MP", 0.02, 0.6, False, 0.3)]
    a, b, c = sample_starts(free, 8, 0), sample_starts(free, 8, 0), sample_starts(free, 8, 1)
    assert np.array_equal(a, b) and not np.array_equal(a, c)
    assert a[0].tolist() == [20.0, 0.3]
    assert np.all((a[:, 0] >= 1) & (a[:, 0] <= 1000) & (a[:, 1] >= 0.02) & (a[:, 1] <= 0.6))
    # k log-uniform: about half the starts below the geometric mean sqrt(1000)
    assert 2 <= np.sum(a[1:, 0] < math.sqrt(1000)) <= 5


def test_multistart_records_are_consistent_and_repeatable():
    """8 starts of a stroke subject: every start is solved, failed (with its reason) or
    unverified (a local optimum on the fit mesh whose objective is not below the best, so not
    refined); the best is the least objective of the solved starts and its gait is periodic under
    an independent DOP853 re-simulation; the same seed gives the same answer."""
    from slipfit.fits.cohort.variants import subject_options
    from slipfit.fits.subjects.datasets import stroke_cohort
    from slipfit.models.simulate import simulate

    s = stroke_cohort()[0]
    runs = [fit(s, **subject_options(s, "omega2", starts=8)) for _ in range(2)]
    res = runs[0]
    assert res.solved, res.message
    assert len(res.starts) == 8
    solved = [r for r in res.starts if r.status == "solved"]
    best = min(r.objective for r in solved)
    for r in res.starts:
        assert r.status in ("solved", "failed", "unverified"), r.status
        if r.status != "solved":
            assert r.reason
        if r.status == "unverified":
            assert r.objective >= best
    assert res.best is min(solved, key=lambda r: r.objective).result  # fit() kept the best start
    g = simulate(res.best.case.config, res.params, res.best.apex, 2, method="dop853")
    assert g.ok and g.periodicity_residual() < 1e-6
    again = runs[1]
    assert [r.status for r in again.starts] == [r.status for r in res.starts]
    assert [r.objective for r in again.starts] == [r.objective for r in res.starts]


def test_cli_parser_registers_fit():
    parser = argparse.ArgumentParser()
    add_fit_parser(parser.add_subparsers(dest="command"))
    args = parser.parse_args(["fit", "S.json", "--out", "F.json", "--model", "omega2", "--free",
                              "k.MP,k.LP", "--starts", "8", "--seed", "0"])
    assert args.free == "k.MP,k.LP" and args.starts == 8 and callable(args.func)


# ---------------------------------------------------------------------- recovery
@pytest.mark.parametrize("noise, tol", [(0.0, 0.01), (0.02, 0.05)])
def test_recovery_tan_symmetric(tan_subject, noise, tol):
    subj, truth = synthetic_subject(TAN, noise=noise, seed=1) if noise else tan_subject
    subj = dict(subj, model={"cop": "tan", "symmetric": True},
                params={"k": 15.0, "td_angle": 0.3, "d": 0.1, "n_gamma": 3.0})
    res = fit(subj, free=["k", "td_angle", "d", "apex_speed"], starts=1)
    assert res.solved, res.message
    for name in ("k", "td_angle", "d"):
        assert _rel(res.params.get(name, "R"), truth["params"].get(name, "R")) < tol, name
    out = res.to_dict()
    assert set(out["r2"]["R"]) == {"fy", "fx"} and out["r2"]["R"]["fy"] > 0.95
    assert "k" in out["params_si"] and out["params_si"]["k"]["unit"] == "N/m"
    assert out["identifiability"]["singular_values"]


def test_n_gamma_free_is_flagged(tan_subject):
    subj, truth = tan_subject
    subj = dict(subj, model={"cop": "tan", "symmetric": True},
                params={"k": 15.0, "td_angle": 0.3, "d": 0.1, "n_gamma": 3.5})
    res = fit(subj, free=["k", "td_angle", "d", "n_gamma", "apex_speed"], starts=1)
    assert res.solved, res.message
    ident = res.identifiability
    assert len(ident["singular_values"]) == 5
    assert "n_gamma" in ident["spatiotemporal_only"]["weak"]
    assert "n_gamma" in ident["warning"]


@pytest.mark.parametrize("noise, tol", [(0.0, 0.01), (0.02, 0.05)])
def test_recovery_vbla(vbla_subject, noise, tol):
    subj, truth = synthetic_subject(VBLA, noise=noise, seed=1) if noise else vbla_subject
    subj = dict(subj, model={"cop": "fixed", "touchdown": "vbla", "symmetric": True},
                params={"k": 16.0, "rho": 0.2})
    res = fit(subj, free=["k", "rho", "apex_speed"], starts=1)
    assert res.solved, res.message
    for name in ("k", "rho"):
        assert _rel(res.params.get(name, "R"), truth["params"].get(name, "R")) < tol, name


@pytest.mark.parametrize("noise, tol", [(0.0, 0.01), (0.02, 0.05)])
def test_recovery_omega2_asymmetric(noise, tol):
    subj, truth = synthetic_subject(OMEGA2, noise=noise, seed=2)
    mu = {leg: truth["params"].get("mu", leg) for leg in ("MP", "LP")}
    subj = dict(subj, model={"cop": "omega2", "symmetric": False},
                params={"k": {"MP": 22.0, "LP": 29.0}, "td_angle": {"MP": 0.31, "LP": 0.37}, "mu": mu})
    res = fit(subj, free=["k.MP", "k.LP", "td_angle.MP", "td_angle.LP", "apex_speed"], starts=1)
    assert res.solved, res.message
    errs = {f"{n}.{l}": _rel(res.params.get(n, l), truth["params"].get(n, l))
            for n in ("k", "td_angle") for l in ("MP", "LP")}
    assert max(errs.values()) < tol, errs
    # the two legs really differ in the truth, and the fit tells them apart
    assert abs(truth["params"].get("k", "MP") - truth["params"].get("k", "LP")) > 0.5
    assert abs(res.params.get("k", "MP") - res.params.get("k", "LP")) > 0.5


def test_stroke_cohort_one_solution_per_subject():
    """Issues #4 and #12: the 15 stroke subjects, omega2 defaults (k, mu and theta_td per leg +
    the apex speed free; data: the six spatio-temporal values of Table 4.2, the measured
    touchdown angles and the walking speed v_avg).  The apex speed is fixed by the periodicity,
    so 6 effective unknowns meet 8 independent data: an estimate, not the square system of the
    six alone (which interpolated them to a median 1.3 % and 27/30 implausible touchdown angles).
    Errors are the RE-SIMULATED gait's outputs against the table.

    Bounds (thesis comparisons, Table 4.6 / sec. 4.3): at least 14 of 15 solved; the fitted
    median error of the six below the thesis' 32.2 %; the touchdown-angle error median below
    the thesis' 49.7 %; every fit over-determined and its plausibility margins reported; a
    stated reason for every subject above 20 %.  (Formerly: median below 5 % with the touchdown
    angles and the walking speed unused: the interpolation issue #12 describes.)"""
    from slipfit.fits.cohort.variants import subject_options
    from slipfit.fits.subjects.datasets import stroke_cohort
    from slipfit.fits.fitting.metrics import err_sim_summary

    tables, failed, reasons, td_err = {}, {}, {}, []
    for s in stroke_cohort():
        res = fit(s, **dict(subject_options(s, "omega2", starts=1), identifiability=False))
        if not res.solved:
            failed[s.id] = res.message
            assert all(st.reason for st in res.starts)
            continue
        assert res.gait.periodicity_residual() < 1e-6
        assert res.dof["overdetermined"] and res.dof["fixed_by_periodicity"] == ["apex_speed"]
        assert res.plausibility["checks"]
        tables[s.id] = res.errors()
        le = res.law_errors()
        td_err += [abs(v["error_pct"]) for v in le["theta_td"].values()]
        # the angle law's td_angle is the touchdown angle: reported once, against the target
        assert "td_angle" not in le and set(le["theta_td"]) == {"MP", "LP"}
        for leg, v in le["theta_td"].items():
            assert v["model"] == pytest.approx(res.params.get("td_angle", leg), rel=1e-6)
        six = res.err_sim()["errors"]
        assert len(six) == 6
        if max(six) > 20:
            reasons[s.id] = res.explain_errors()
            assert reasons[s.id], s.id
            # a speed its own stride contradicts is named as a reason (the data cannot all be met)
            if any(w["code"] == "stride_speed_unusual" for w in s.warnings):
                assert "the data say why: stride_speed_unusual" in reasons[s.id], reasons[s.id]
    summary = err_sim_summary(tables, ["MP", "LP"])
    print("cohort:", summary["median_pct"], summary["share_below"], len(tables), "solved; td",
          float(np.median(td_err)), failed, reasons)
    assert len(tables) >= 14, failed
    assert summary["median_pct"] < 32.2
    assert float(np.median(td_err)) < 49.7


@pytest.mark.parametrize("leg", ["MP", "LP"])
def test_curve_term_vanishes_at_the_truth_for_each_leg_of_an_asymmetric_gait(leg):
    """The NLP's GRF-curve mismatch of each leg, at the true parameters, against curves sampled
    from the SIMULATOR: ~0 (the second leg's stance lies wholly inside the stride; a stance
    assembled with the first leg's wrap-around gave 16 here)."""
    subj, truth = synthetic_subject(OMEGA2, seed=2)
    other = "LP" if leg == "MP" else "MP"
    w = {"spatiotemporal": 0.0, "stance_time": 0.0, f"grf.{other}.fy": 0.0, f"grf.{other}.fx": 0.0}
    subj = dict(subj, model={"cop": "omega2", "symmetric": False}, params=truth["params"].to_dict())
    # two starts: the template (apex speed 0.35) continued to the data, then the given apex
    # speed from its own guess; the parameters have two periodic gaits (apex speed 0.21 and the
    # truth's 0.30) and the template path may end on either (it ends on 0.21 for LP here)
    res = fit(subj, free=["apex_speed"], starts=2, weights=w, identifiability=False,
              apex_speed=truth["apex_speed"])
    assert res.solved, res.message
    assert min(s.objective for s in res.starts if s.objective is not None) < 1e-3
    assert res.best.apex.vx == pytest.approx(truth["apex_speed"], rel=1e-4)
    assert res.r2()[leg]["fy"] > 0.999
