"""Law conformance suite: every registered COP law x touchdown law, symmetric and asymmetric.

In the spirit of scikit-learn's ``check_estimator``: the checks below are written once against the
law and output registries (:mod:`slipfit.models.laws`, :mod:`slipfit.models.outputs`), so a law
added with :func:`register_cop_law` is checked by the same tests without writing new ones.  Each
gait is built from the records alone (their ``example_values`` and data examples):

- the NLP solves and its solution is verified by an independent re-simulation (scipy's DOP853
  with Python event functions, not the chunked integrator the solver verifies with);
- every output the NLP expresses equals the re-simulated value (exact ones to the verification
  tolerance, sampled ones to their record's stated accuracy), on symmetric AND asymmetric gaits
  whose per-leg values differ, so that keying by leading leg and sign conventions are checked;
- the simulated outputs follow SPEC section 6 definitions computed here from the raw event list;
- GRF sign and power: the leading leg brakes after touchdown (Fx < 0) and pushes before lift-off,
  Fx = F (x - p)/l from the recorded geometry, and the energy changes by the work of the moving
  COP, integral of sum Fx dp/dt dt (SPEC section 2);
- the return map's eigenvalues are finite, and equal finite differences of the independent walker
  ``tests/_slip_synth.py`` where it supports the laws (fixed pivot, omega2; angle touchdown);
- a warm start from a solution converges in 0 iterations and moves nothing.

Asymmetric gaits use the structure of the issue's hemiparetic example (k~ 24 / 25.5, touchdown
angles 0.33 / 0.35 rad, the first leg's k~ free, apex speed 0.30).
"""
from __future__ import annotations

import math

import numpy as np
import pytest

import _slip_synth as synth
from slipfit.models.laws import COP_LAWS, TOUCHDOWN_LAWS
from slipfit.models.outputs import NLP_EXACT, nlp_outputs
from slipfit.models.simulate import event_mismatch, simulate
from slipfit.models.stability import return_map_eigenvalues
from slipfit.ocp.solve import GaitProblem

LEGS = ("R", "L")
SYMMETRIC_K, SYMMETRIC_TD, SYMMETRIC_VA = 20.0, 0.35, 0.35
ASYM_K = {"R": 24.0, "L": 25.5}
ASYM_TD = {"R": 0.33, "L": 0.35}
ASYM_VA = 0.30
#: Per-leg factor of the second leg's law parameters in asymmetric gaits.
ASYM_LAW_FACTOR = 1.15

#: Known limits (checked to still fail: strict xfail, solved without homotopy).  Asymmetric gaits
#: of an algebraic COP law under VBLA touchdown: the NLP finds no periodic gait of these values.
#: A measured profile is reversible about one touchdown angle only: under VBLA the symmetric
#: gait's COP does net work over a step, and its re-simulation is not periodic.
KNOWN_LIMITS = {
    **{(cop, "vbla", False): f"asymmetric {cop} gait under VBLA touchdown: the NLP finds no periodic "
       "gait of the example values" for cop, law in COP_LAWS.items() if law.is_algebraic},
    ("measured", "vbla", True): "the example profile is reversible about its touchdown angle "
                                "only; VBLA lands at another, so no symmetric periodic gait",
}
#: IPOPT caps of every solve of the suite (a solve that needs more is not an example gait).
SOLVE_OPTIONS = {"ipopt": {"max_cpu_time": 10.0}}

COMBOS = [(c, t, s) for c in COP_LAWS for t in TOUCHDOWN_LAWS for s in (True, False)]


def _id(combo) -> str:
    c, t, s = combo
    return f"{c}-{t}-{'sym' if s else 'asym'}"


def combo_param(combo):
    marks = []
    if combo in KNOWN_LIMITS:
        marks.append(pytest.mark.xfail(strict=True, reason=KNOWN_LIMITS[combo]))
    return pytest.param(combo, id=_id(combo), marks=marks)


def example_case(cop: str, td: str, symmetric: bool) -> dict:
    """A CASE of the laws' example gait, built from the records only."""
    claw, tlaw = COP_LAWS[cop], TOUCHDOWN_LAWS[td]
    values = {**dict(tlaw.example_values), **dict(claw.example_values)}
    if symmetric:
        params = {"k": SYMMETRIC_K, "td_angle": SYMMETRIC_TD, **values}
        legs_params = {leg: params for leg in LEGS}
    else:
        params = {"k": dict(ASYM_K), "td_angle": dict(ASYM_TD)}
        for n, v in values.items():
            if n != "td_angle":
                params[n] = {"R": v, "L": v * ASYM_LAW_FACTOR if n != "rho" else v}
        legs_params = {leg: {n: (v[leg] if isinstance(v, dict) else v) for n, v in params.items()}
                       for leg in LEGS}
    if claw.data is not None:
        data = {leg: claw.data.example(legs_params[leg]) for leg in LEGS}
        params[claw.data.name] = data[LEGS[0]] if symmetric else data
    case = {"model": {"cop": cop, "touchdown": td, "legs": list(LEGS), "symmetric": symmetric},
            "params": params}
    if symmetric:
        case["apex_speed"] = SYMMETRIC_VA
    else:
        case["apex_speed"] = ASYM_VA
        case["free"] = ["k.R"]
    return case


_SOLVED: dict = {}


def solved(combo):
    """The solved example gait of a combination (solved once per test session)."""
    if combo not in _SOLVED:
        cop, td, sym = combo
        prob = GaitProblem(example_case(cop, td, sym), options=SOLVE_OPTIONS)
        _SOLVED[combo] = (prob, prob.solve(homotopy=combo not in KNOWN_LIMITS))
    prob, res = _SOLVED[combo]
    if not res.solved:
        pytest.fail(f"{_id(combo)}: {res.status}: {res.message}")
    return prob, res


def resimulate(res, steps: int = 2, method: str = "dop853"):
    g = simulate(res.case.config, res.params, res.apex, steps, method=method)
    assert g.ok, g.status
    return g


# ---------------------------------------------------------------------------------------------
@pytest.mark.parametrize("combo", [combo_param(c) for c in COMBOS])
def test_solves_and_verifies(combo):
    prob, res = solved(combo)
    g = resimulate(res)  # independent integrator
    assert g.periodicity_residual() < 1e-6
    nlp_events = res.nlp_values["events"]
    assert event_mismatch(nlp_events, [e for e in g.events if e["t"] > 1e-12]) < 1e-5
    # the gait walks: both legs touch down and lift off once per stride, in SPEC order
    kinds = [(e["leg"], e["kind"]) for e in g.events if e["kind"] != "APEX"]
    i = res.apex.leg
    j = res.case.config.other(i)
    assert kinds == [(j, "TD"), (i, "LO"), (i, "TD"), (j, "LO")]


@pytest.mark.parametrize("combo", [combo_param(c) for c in COMBOS])
def test_nlp_outputs_equal_resimulated(combo):
    prob, res = solved(combo)
    sim = resimulate(res).outputs()
    nlp = res.nlp_values["outputs"]
    tol_exact = 2 * prob.options.event_tol  # times and positions of the verified events
    checked = 0
    for spec in nlp_outputs():
        tol = tol_exact if spec.nlp == NLP_EXACT else spec.nlp_tolerance
        if spec.unit_kind == "percent":
            tol *= 100 / sim["stride_time"]
        elif spec.unit_kind == "frequency":
            tol *= max(sim["step_frequency"].values()) ** 2
        for leg in (LEGS if spec.per_leg else (None,)):
            a = nlp[spec.name][leg] if leg else nlp[spec.name]
            b = sim[spec.name][leg] if leg else sim[spec.name]
            assert abs(a - b) <= tol, (spec.name, leg, a, b)
            checked += 1
    assert checked >= 25
    if not combo[2]:
        # an asymmetric gait: the per-leg values differ, so a keying mistake cannot hide (the
        # double supports of a reversible law's asymmetric gait are equal: time reversal maps
        # one onto the other)
        for name in ("stance_time", "single_support", "step_time", "step_length", "theta_td"):
            assert abs(sim[name]["R"] - sim[name]["L"]) > 20 * tol_exact, name


def _first(events, leg, kind, after=-math.inf):
    return next(e for e in events if e["leg"] == leg and e["kind"] == kind and e["t"] > after)


@pytest.mark.parametrize("combo", [combo_param(c) for c in COMBOS])
def test_outputs_follow_spec_definitions(combo):
    """SPEC section 6 computed here from the raw events of a two-stride simulation (no stride
    wrapping: the second stride's events are explicit)."""
    _, res = solved(combo)
    g = resimulate(res, steps=4)
    out = resimulate(res).outputs()
    ev = g.events
    apex = [e for e in ev if e["kind"] == "APEX"]
    T = apex[2]["t"]
    i = res.apex.leg
    j = res.case.config.other(i)
    td_j = _first(ev, j, "TD")
    lo_i = _first(ev, i, "LO", td_j["t"])
    td_i = _first(ev, i, "TD", lo_i["t"])
    lo_j = _first(ev, j, "LO", td_i["t"])
    td_j2 = _first(ev, j, "TD", lo_j["t"])
    lo_i2 = _first(ev, i, "LO", td_j2["t"])
    tol = 1e-5  # the stride's wrapped values assume periodicity (events verified to 1e-5)
    # stance of each leg: its own TD to its own LO
    assert out["stance_time"][j] == pytest.approx(lo_j["t"] - td_j["t"], abs=tol)
    assert out["stance_time"][i] == pytest.approx(lo_i2["t"] - td_i["t"], abs=tol)
    # steps keyed by the LEADING leg: the step i -> j ends with j's touchdown
    assert out["step_length"][j] == pytest.approx(td_j2["p"] - td_i["p"], abs=tol)
    assert out["step_length"][i] == pytest.approx(td_i["p"] - td_j["p"], abs=tol)
    assert out["step_time"][j] == pytest.approx(td_j2["t"] - td_i["t"], abs=tol)
    assert out["step_time"][i] == pytest.approx(td_i["t"] - td_j["t"], abs=tol)
    assert out["double_support"][j] == pytest.approx(lo_i["t"] - td_j["t"], abs=tol)
    assert out["double_support"][i] == pytest.approx(lo_j["t"] - td_i["t"], abs=tol)
    assert out["single_support"][j] == pytest.approx(td_i["t"] - lo_i["t"], abs=tol)
    assert out["single_support"][i] == pytest.approx(td_j2["t"] - lo_j["t"], abs=tol)
    assert out["cop_displacement"][j] == pytest.approx(lo_j["p"] - td_j["p"], abs=tol)
    assert out["cop_displacement"][i] == pytest.approx(lo_i2["p"] - td_i["p"], abs=tol)
    # touchdown angle: the heel lands ahead of the COM, theta = atan2(x - p, y) = -theta_td
    assert out["theta_td"][j] == pytest.approx(-math.atan2(td_j["x"] - td_j["p"], td_j["y"]), abs=tol)
    assert out["theta_td"][j] > 0
    stride_len = td_j2["p"] - td_j["p"]
    assert out["stride_length"] == pytest.approx(stride_len, abs=tol)
    assert out["speed"] == pytest.approx(stride_len / (td_j2["t"] - td_j["t"]), abs=tol)
    assert out["stride_time"] == pytest.approx(T, abs=tol)
    # 2 x %single + 2 x %double = 100 for every gait (sum over the two legs)
    assert sum(out["single_support_pct"].values()) + sum(out["double_support_pct"].values()) \
        == pytest.approx(100.0, abs=1e-6)


@pytest.mark.parametrize("combo", [combo_param(c) for c in COMBOS])
def test_grf_sign_and_power(combo):
    _, res = solved(combo)
    g = resimulate(res)
    params = res.params
    for ph in g.phases:
        for leg in ph.legs:
            k, knl = params.get("k", leg), params.get("k_nl", leg)
            x, y = ph.com[0], ph.com[1]
            dx = x - ph.cop[leg]
            l = np.hypot(dx, y)
            F = k * (1 - l) + knl * (1 - l) ** 3
            assert np.allclose(ph.fx[leg], F * dx / l, atol=1e-9)
            assert np.allclose(ph.fy[leg], F * y / l, atol=1e-9)
            assert np.allclose(ph.length[leg], l, atol=1e-12)
        if ph.kind == "DS":  # trailing leg pushes (COM ahead of its COP), leading leg brakes
            trail, lead = ph.legs
            assert ph.fx[lead][1] < 0 and ph.fx[trail][1] > 0
    # the energy changes by the work of the moving COPs: E(t) - E(0) = int sum Fx dp/dt dt
    t_all, e_all, p_all = [], [], []
    for ph in g.phases:
        t_all.append(ph.t)
        e_all.append(ph.energy)
        p_all.append(sum(ph.fx[leg] * ph.cop_speed[leg] for leg in ph.legs))
    t, e, pw = (np.concatenate(v) for v in (t_all, e_all, p_all))
    keep = np.concatenate([[True], np.diff(t) > 0])
    t, e, pw = t[keep], e[keep], pw[keep]
    work = np.concatenate([[0.0], np.cumsum(0.5 * (pw[1:] + pw[:-1]) * np.diff(t))])
    scale = max(np.max(np.abs(work)), 1e-3)
    assert np.max(np.abs((e - e[0]) - work)) < 1e-3 * scale + 1e-7
    # a moving COP does work and the stride returns to its energy (periodic gait)
    assert abs(e[-1] - e[0]) < 1e-7


@pytest.mark.parametrize("combo", [combo_param(c) for c in COMBOS])
def test_stance_grf_table_obeys_newton(combo):
    """The per-leg stance GRF table (what fits, results and reports read, ``gait.grf(leg)``)
    against Newton's law on the re-simulated COM: in single support of leg i, Fx_i = dvx/dt and
    Fy_i - 1 = dvy/dt (body weights, g = 1).  A reversed Fx or a curve keyed by the other leg
    fails here; the leading leg brakes after touchdown and pushes before lift-off."""
    _, res = solved(combo)
    g = resimulate(res)
    for leg in res.case.config.legs:
        df = g.grf(leg)
        checked = 0
        for t0, t1, shift in g.stance_window(leg):
            for ph in g.phases:
                if ph.kind != "SS" or ph.legs != (leg,):
                    continue
                m = (ph.t >= max(t0, ph.t[0])) & (ph.t <= min(t1, ph.t[-1]))
                if m.sum() < 8:
                    continue
                t = ph.t[m]
                ax = np.gradient(ph.com[2, m], t)[2:-2]
                ay = np.gradient(ph.com[3, m], t)[2:-2]
                fx = np.interp(t + shift, df["t"], df["fx"])[2:-2]
                fy = np.interp(t + shift, df["t"], df["fy"])[2:-2]
                scale = max(np.max(np.abs(ay)), np.max(np.abs(ax)), 1e-2)
                assert np.max(np.abs(fx - ax)) < 2e-2 * scale, f"Fx of leg {leg} is not m ax"
                assert np.max(np.abs(fy - 1.0 - ay)) < 2e-2 * scale, f"Fy of leg {leg} is not m(ay+g)"
                checked += 1
        assert checked, f"no single support of leg {leg} in the stride"
        n = len(df)
        assert df["fx"].iloc[1:max(2, n // 10)].mean() < 0 < df["fx"].iloc[-max(2, n // 10):-1].mean()


def _walker_map(walker, z):
    """Apex -> next apex of the independent walker, relative to the stance COP."""
    dx, y, vx = z
    p = -dx
    p_td = p + walker.apex_p_td(dx, y, "R")
    s = walker.step(0.0, [0.0, y, vx, 0.0], p_td, "R", "L")
    z3 = s["z_apex"]
    pb = synth.cop_of(z3[0], z3[1], s["p_b"], walker.th["L"], walker.mu["L"])
    return np.array([z3[0] - pb, z3[1], z3[2]])


@pytest.mark.parametrize("combo", [combo_param(c) for c in COMBOS])
def test_return_map_eigenvalues(combo):
    cop, td, sym = combo
    _, res = solved(combo)
    lam = return_map_eigenvalues(res.case.config, res.params, res.apex)
    law = COP_LAWS[cop]
    assert lam.shape == (len(law.return_map_coordinates()),)
    assert np.all(np.isfinite(lam))
    if not (sym and td == "angle" and cop in ("fixed", "omega2")):
        return
    # the independent walker (scipy only, no slipfit code): finite differences of its apex map
    k, th = res.params.get("k", "R"), res.params.get("td_angle", "R")
    mu = res.params.get("mu", "R") if cop == "omega2" else 0.0
    w = synth.Walker(k=k, th_td=th, mu=mu)
    a = res.apex
    z0 = np.array([a.dx, a.y, a.vx])
    assert np.allclose(_walker_map(w, z0), z0, atol=1e-7)  # the same fixed point
    E = a.vx ** 2 / 2 + a.y + k * (1 - math.hypot(a.dx, a.y)) ** 2 / 2
    h = 1e-5
    if cop == "fixed":  # (dx, y) at the gait's energy
        def f(u):
            l = math.hypot(u[0], u[1])
            vx = math.sqrt(2 * (E - u[1] - k * (1 - l) ** 2 / 2))
            return _walker_map(w, np.array([u[0], u[1], vx]))[:2]
        u0 = z0[:2]
    else:
        f, u0 = (lambda u: _walker_map(w, u)), z0
    J = np.column_stack([(f(u0 + h * e) - f(u0 - h * e)) / (2 * h) for e in np.eye(u0.size)])
    ref = np.sort_complex(np.linalg.eigvals(J))
    assert np.allclose(np.sort_complex(lam), ref, atol=1e-4), (lam, ref)


@pytest.mark.parametrize("combo", [combo_param(c) for c in COMBOS])
def test_warm_start_round_trip(combo):
    prob, res = solved(combo)
    again = prob.solve(warm=res)  # the case's own values, the solution as the start
    assert again.solved, again.message
    # 0 iterations; with free quantities (an objective to minimise) IPOPT re-checks the optimum
    # with one or two steps that move nothing (relative to the entry's size: IPOPT's tol 1e-10
    # is on the scaled optimality error; a stiffness of 26 moved by 1.2e-9 is 5e-11 of it)
    assert again.iterations <= (2 if prob.free or prob.gait_free else 0)
    assert np.max(np.abs(again.x - res.x) / np.maximum(1.0, np.abs(res.x))) < 1e-9
    assert again.apex.y == pytest.approx(res.apex.y, abs=1e-10)


# ---------------------------------------------------------------------------------------------
# Noise-free fits through slipfit.fits recover the laws' parameters
# ---------------------------------------------------------------------------------------------
from slipfit.fits.cohort.variants import law_variants  # noqa: E402
from slipfit.fits.fitting.fit import fit  # noqa: E402

from _fit_synth import synthetic_subject  # noqa: E402  (registered by conftest.py)

VARIANT_COMBOS = [(v["model"]["cop"], v["model"]["touchdown"], name) for name, v in law_variants().items()]


@pytest.mark.parametrize("cop, td, variant", VARIANT_COMBOS, ids=[v for _, _, v in VARIANT_COMBOS])
def test_noise_free_fit_recovers_the_law_parameters(cop, td, variant):
    """A subject made by the simulator from the example gait (targets and GRF curves in SI) is
    fitted with the cohort variant's free quantities and start values: the fit recovers the true
    parameters (the starts differ from them) within 1 %."""
    case = example_case(cop, td, True)
    subj, truth = synthetic_subject(case, targets=("step_length", "single_support", "double_support",
                                                   "cadence"))
    v = law_variants()[variant]
    params = dict(case["params"])                 # fixed quantities at their true values
    params["k"] = 0.8 * case["params"]["k"]       # free ones start off: k~, theta_td, and the law's
    free = list(v["free"])                        # at the variant's start values (or 15 % off)
    if COP_LAWS[cop].data is not None:
        # a measured profile is reversible about one touchdown angle only (see KNOWN_LIMITS):
        # the fit keeps the true angle and recovers k~
        free.remove("td_angle")
    else:
        params["td_angle"] = 0.9 * case["params"]["td_angle"]
    for name in free:
        if name in ("k", "td_angle", "apex_speed"):
            continue
        start = v["params"].get(name, 0.85 * params[name])
        params[name] = start if start != params[name] else 0.85 * start
    subj = dict(subj, model={**v["model"], "symmetric": True}, params=params)
    res = fit(subj, free=free, starts=1)
    assert res.solved, res.message
    free_params = [f for f in free if f != "apex_speed"]
    for name in free_params:
        true = truth["params"].get(name, "R")
        start = params[name]
        assert abs(start - true) > 0.02 * abs(true) or abs(true) < 1e-9, (name, start, true)
        got = res.params.get(name, "R")
        assert got == pytest.approx(true, rel=0.01, abs=1e-3), (name, got, true)
