"""Forward simulator: physics checks against independent computations (SPEC sections 2-6, 8)."""
from __future__ import annotations

import math

import numpy as np
import pytest
from scipy.optimize import brentq

from slipfit.models import ApexState, ModelConfig, Params, Scale
from slipfit.models.outputs import OUTPUT_KINDS
from slipfit.models.examples import simulation_starts
from slipfit.models.simulate import simulate, vbla_td_angle

G = 9.81
# Geyer, Seyfarth, Blickhan 2006 (SPEC section 8): m = 80 kg, l0 = 1 m, k = 14 kN/m, 69 deg, 816 J
GEYER_K = 14000.0 * 1.0 / (80.0 * G)
GEYER_TH = math.radians(21.0)
GEYER_E = 816.0 / (80.0 * G)


def numpy_energy(ph, params: Params) -> np.ndarray:
    """E of eq. 3.1 recomputed in numpy from the sampled COM and COPs of one phase."""
    x, y, vx, vy = ph.com
    e = (vx**2 + vy**2) / 2 + y
    for leg in ph.legs:
        l = np.hypot(x - ph.cop[leg], y)
        k, knl = params.get("k", leg), params.get("k_nl", leg)
        e = e + k * (1 - l) ** 2 / 2 + knl * (1 - l) ** 4 / 4
    return e


def vx_from_energy(E: float, y: float, k: float) -> float:
    """Apex speed at x - p = 0 (leg vertical, l = y) for energy E, by hand."""
    return math.sqrt(2 * (E - y - k * (1 - y) ** 2 / 2))


# ---------------------------------------------------------------------------------------------
# 1. fixed pivot conserves energy
# ---------------------------------------------------------------------------------------------
@pytest.mark.parametrize("k_nl", [0.0, 40.0])
def test_fixed_pivot_energy_conserved_10_steps(k_nl):
    cfg = ModelConfig()
    par = Params.from_dict({"k": GEYER_K, "k_nl": k_nl, "td_angle": GEYER_TH}, cfg.legs, True)
    y = 0.9708
    gait = simulate(cfg, par, ApexState("R", 0.0, y, vx_from_energy(GEYER_E, y, GEYER_K)), 10)
    assert gait.ok, gait.status
    assert len(gait.apexes) == 11
    e = np.concatenate([numpy_energy(ph, par) for ph in gait.phases])
    assert np.ptp(e) < 1e-9
    e_ap = [a.vx**2 / 2 + a.y + GEYER_K * (1 - math.hypot(a.dx, a.y)) ** 2 / 2
            + k_nl * (1 - math.hypot(a.dx, a.y)) ** 4 / 4 for a in gait.apexes]
    assert np.ptp(e_ap) < 1e-9


# ---------------------------------------------------------------------------------------------
# 2. Geyer 2006 golden figures
# ---------------------------------------------------------------------------------------------
@pytest.fixture(scope="module")
def geyer():
    cfg = ModelConfig()
    par = Params.from_dict({"k": GEYER_K, "td_angle": GEYER_TH}, cfg.legs, True)

    def apex(y: float) -> ApexState:
        return ApexState("R", 0.0, y, vx_from_energy(GEYER_E, y, GEYER_K))

    def dx_next(y: float) -> float:
        g = simulate(cfg, par, apex(y), 1)
        assert g.ok, g.status
        return g.apexes[1].dx

    y = brentq(dx_next, 0.965, 0.975, xtol=1e-13)
    return cfg, par, y, simulate(cfg, par, apex(y), 2)


def test_geyer_fixed_point_and_gait_figures(geyer):
    cfg, par, y, gait = geyer
    assert abs(y - 0.970835) < 1e-5
    assert gait.ok
    # the symmetric root of x - p is a full fixed point: y and vx repeat too
    a0, a1, a2 = gait.apexes
    assert abs(a1.y - a0.y) < 1e-9 and abs(a1.vx - a0.vx) < 1e-9 and abs(a2.dx) < 1e-9
    out = gait.outputs()
    v_si = math.sqrt(G * 1.0)
    assert out["apex_speed"] * v_si == pytest.approx(1.097, rel=5e-3)
    assert out["speed"] * v_si == pytest.approx(1.157, rel=5e-3)
    for leg in cfg.legs:
        assert out["step_length"][leg] * 1.0 == pytest.approx(0.514, rel=5e-3)
        assert out["peak_fy"][leg] == pytest.approx(1.047, rel=5e-3)
    # vertical GRF: double hump with a mid-stance minimum of 0.520 body weights
    for leg in cfg.legs:
        df = gait.grf(leg)
        t, fy = df["t"].to_numpy(), df["fy"].to_numpy()
        assert fy[0] == pytest.approx(0.0, abs=1e-9) and fy[-1] == pytest.approx(0.0, abs=1e-9)
        mid = (t > 0.25 * t[-1]) & (t < 0.75 * t[-1])
        assert fy[mid].min() == pytest.approx(0.520, rel=5e-3)
        inner = np.flatnonzero((fy[1:-1] > fy[:-2]) & (fy[1:-1] > fy[2:])) + 1
        assert len(inner) == 2 and np.all(fy[inner] == pytest.approx(1.047, rel=5e-3))
    # walking speed differs from apex speed (SPEC section 3)
    assert out["speed"] > out["apex_speed"] * 1.03


# ---------------------------------------------------------------------------------------------
# 3. COP laws
# ---------------------------------------------------------------------------------------------
@pytest.fixture(scope="module")
def tan_gait():
    cfg = ModelConfig(cop="tan")
    par = Params.from_dict({"k": 25.5, "td_angle": GEYER_TH, "d": 0.15, "n_gamma": 4.0},
                           cfg.legs, True)

    def dx_next(y: float) -> float:
        g = simulate(cfg, par, ApexState("R", 0.0, y, 0.30), 1)
        assert g.ok, g.status
        return g.apexes[1].dx

    y = brentq(dx_next, 0.972, 0.9755, xtol=1e-13)
    return cfg, par, y, simulate(cfg, par, ApexState("R", 0.0, y, 0.30), 2)


def test_tan_symmetric_gait(tan_gait):
    cfg, par, y, gait = tan_gait
    assert abs(y - 0.975235) < 1e-5
    out = gait.outputs()
    for leg in cfg.legs:
        assert abs(out["cop_displacement"][leg] - 0.15) < 1e-6
    assert gait.periodicity_residual() < 1e-8


def test_tan_law_holds_at_every_sample(tan_gait):
    cfg, par, _, gait = tan_gait
    d, n = 0.15, 4.0
    gamma = 2 * math.pi / (n * d)
    worst = 0.0
    for ph in gait.phases:
        x, y = ph.com[0], ph.com[1]
        for leg in ph.legs:
            th_td = ph.theta_td[leg]
            alpha = th_td / math.tan(gamma * d / 2)
            p = ph.cop[leg]
            g = np.arctan2(x - p, y) - alpha * np.tan(gamma * (p - ph.p_td[leg] - d / 2))
            worst = max(worst, np.abs(g).max())
    assert worst < 1e-10


def test_omega2_law_holds_at_every_sample():
    cfg = ModelConfig(cop="omega2")
    mu = 0.1
    par = Params.from_dict({"k": GEYER_K, "td_angle": GEYER_TH, "mu": mu}, cfg.legs, True)
    gait = simulate(cfg, par, ApexState("R", 0.0, 0.9708, 0.35), 2)
    assert gait.ok, gait.status
    worst = 0.0
    for ph in gait.phases:
        x, y = ph.com[0], ph.com[1]
        for leg in ph.legs:
            p = ph.cop[leg]
            g = (p - ph.p_td[leg]) - mu * (np.arctan2(x - p, y) + ph.theta_td[leg])
            worst = max(worst, np.abs(g).max())
    assert worst < 1e-10
    # the COP moves forward over each complete stance (mu > 0, theta increases)
    assert all(v > 0 for v in gait.outputs()["cop_displacement"].values())


def test_omega1_cop_acceleration_equals_com_acceleration():
    cfg = ModelConfig(cop="omega1")
    u = 0.05
    par = Params.from_dict({"k": GEYER_K, "td_angle": GEYER_TH, "u_td": u}, cfg.legs, True)
    gait = simulate(cfg, par, ApexState("R", 0.0, 0.9708, 0.35, 0.02, 0.05), 2)
    assert gait.ok, gait.status
    # d2p/dt2 = d2x/dt2  <=>  dp/dt - vx is constant over a stance
    # per stance: group phases by (leg, p_td)
    stances: dict[tuple, list] = {}
    for ph in gait.phases:
        for leg in ph.legs:
            stances.setdefault((leg, ph.p_td[leg]), []).append(ph.cop_speed[leg] - ph.com[2])
    assert len(stances) >= 3
    for (leg, p_td), parts in stances.items():
        v = np.concatenate(parts)
        assert np.ptp(v) < 1e-8
    # and the COP speed at each touchdown is u_td; check COP position by finite differences too
    for ph in gait.phases:
        for leg in ph.legs:
            t, p, sp = ph.t, ph.cop[leg], ph.cop_speed[leg]
            if t.size > 10:
                fd = np.gradient(p, t)
                assert np.max(np.abs(fd - sp)[2:-2]) < 1e-3 * max(1.0, np.abs(sp).max())
    for e in gait.events:
        if e["kind"] == "TD":
            ph = next(ph for ph in gait.phases if ph.kind == "DS" and ph.t[0] == e["t"])
            assert ph.cop_speed[e["leg"]][0] == pytest.approx(u, abs=1e-12)


# ---------------------------------------------------------------------------------------------
# 4. outputs from the raw event list; SI scaling
# ---------------------------------------------------------------------------------------------
def test_outputs_agree_with_event_list_asymmetric():
    cfg = ModelConfig(legs=("MP", "LP"), symmetric=False)
    par = Params.from_dict({"k": {"MP": GEYER_K, "LP": 19.0},
                            "td_angle": {"MP": GEYER_TH, "LP": 0.35}}, cfg.legs)
    gait = simulate(cfg, par, ApexState("MP", 0.01, 0.9708, 0.35), 2)
    assert gait.ok, gait.status
    res = gait.to_dict()
    ev = res["events"]
    assert [(e["kind"], e["leg"]) for e in ev] == [
        ("APEX", "MP"), ("TD", "LP"), ("LO", "MP"), ("APEX", "LP"), ("TD", "MP"), ("LO", "LP"),
        ("APEX", "MP")]
    assert ev[0]["t"] == 0.0 and gait.events[0]["x"] == 0.0
    t = [e["t"] for e in ev]
    p = [e["p"] for e in ev]
    T = t[6]
    p_td_mp0 = p[0] - res["apex"]["cop_progress"]
    out = res["outputs"]
    want = {
        "stance_time": {"LP": t[5] - t[1], "MP": t[2] + T - t[4]},
        "double_support": {"LP": t[2] - t[1], "MP": t[5] - t[4]},
        "single_support": {"LP": t[4] - t[2], "MP": (t[1] - 0) + (T - t[5])},
        "step_time": {"LP": t[1] + T - t[4], "MP": t[4] - t[1]},
        "step_length": {"LP": p[1] - p_td_mp0, "MP": p[4] - p[1]},
        "cop_displacement": {"LP": p[5] - p[1], "MP": p[2] - p_td_mp0},
    }
    for name, per in want.items():
        for leg, v in per.items():
            assert out[name][leg] == pytest.approx(v, abs=1e-12), (name, leg)
    assert out["stride_time"] == pytest.approx(T, abs=1e-12)
    L = sum(want["step_length"].values())
    assert out["stride_length"] == pytest.approx(L, abs=1e-12)
    assert out["speed"] == pytest.approx(L / T, abs=1e-12)
    for leg in cfg.legs:
        assert out["step_frequency"][leg] == pytest.approx(1 / want["step_time"][leg], rel=1e-12)
        assert out["single_support_pct"][leg] == pytest.approx(100 * want["single_support"][leg] / T)
    # shares of the stride add up: 100 = sum(single) + sum(double)
    total = sum(out["single_support_pct"].values()) + sum(out["double_support_pct"].values())
    assert total == pytest.approx(100.0, abs=1e-9)
    # fixed pivot: no COP travel; energy from the apex state by hand
    assert all(abs(v) < 1e-14 for v in out["cop_displacement"].values())
    a = gait.apexes[0]
    e0 = a.vx**2 / 2 + a.y + GEYER_K * (1 - math.hypot(a.dx, a.y)) ** 2 / 2
    assert out["energy"] == pytest.approx(e0, abs=1e-12)
    # touchdown angles are the parameters; COM excursion from the sampled trajectory
    assert out["theta_td"]["LP"] == pytest.approx(0.35, abs=1e-9)
    assert out["theta_td"]["MP"] == pytest.approx(GEYER_TH, abs=1e-9)
    traj = gait.trajectory()
    win = traj[traj.t <= T]
    assert out["com_excursion"] == pytest.approx(win.y.max() - win.y.min(), abs=1e-6)
    assert out["com_excursion"] >= win.y.max() - win.y.min() - 1e-15


def test_si_outputs_round_trip(geyer):
    _, _, _, gait = geyer
    scale = Scale(72.0, 0.93)
    nd, si = gait.outputs(), gait.outputs_si(scale)
    for name, (kind, per_leg) in OUTPUT_KINDS.items():
        back = scale.from_si(si[name], kind)
        if per_leg:
            for leg in nd[name]:
                assert back[leg] == pytest.approx(nd[name][leg], rel=1e-12)
        else:
            assert back == pytest.approx(nd[name], rel=1e-12)
    t_unit = math.sqrt(0.93 / G)
    for leg, st in nd["step_time"].items():
        assert si["step_time"][leg] == pytest.approx(st * t_unit, rel=1e-12)
        assert si["cadence"][leg] == pytest.approx(60 / (st * t_unit), rel=1e-12)
    assert si["speed"] == pytest.approx(nd["speed"] * math.sqrt(G * 0.93), rel=1e-12)
    assert si["double_support_pct"] == nd["double_support_pct"]


# ---------------------------------------------------------------------------------------------
# 5. VBLA
# ---------------------------------------------------------------------------------------------
def vbla_by_hand(vx: float, vy: float, rho: float, normalised: bool = True) -> float:
    v = np.array([vx, vy])
    if normalised:
        v = v / np.linalg.norm(v)
    o = rho * v + (1 - rho) * np.array([0.0, -1.0])
    return math.atan2(o[0], -o[1])


@pytest.mark.parametrize("vx,vy,rho", [(0.35, -0.1, 0.3), (1.0, -0.5, 0.2), (0.2, -0.01, 0.7),
                                       (0.5, 0.0, 0.5)])
def test_vbla_angle_formula(vx, vy, rho):
    assert vbla_td_angle(vx, vy, rho) == pytest.approx(vbla_by_hand(vx, vy, rho), abs=1e-14)
    assert vbla_td_angle(vx, vy, rho, False) == pytest.approx(vbla_by_hand(vx, vy, rho, False),
                                                              abs=1e-14)


@pytest.mark.parametrize("normalised", [True, False])
def test_vbla_simulation_touches_down_at_formula_angle(normalised):
    cfg = ModelConfig(touchdown="vbla", vbla_normalised=normalised)
    rho = 0.3 if normalised else 0.55
    par = Params.from_dict({"k": GEYER_K, "rho": rho}, cfg.legs, True)
    gait = simulate(cfg, par, ApexState("R", 0.0, 0.9708, 0.35), 1)
    assert gait.ok, gait.status
    td = [e for e in gait.events if e["kind"] == "TD"]
    assert td
    for e in td:
        want = vbla_by_hand(e["vx"], e["vy"], rho, normalised)
        assert -e["theta"] == pytest.approx(want, abs=1e-9)
        assert e["y"] == pytest.approx(math.cos(want), abs=1e-10)
        assert e["vy"] < 0
        assert e["p"] - e["x"] == pytest.approx(math.sin(want), abs=1e-12)


# ---------------------------------------------------------------------------------------------
# 6. the fast integrator (method="rk") against scipy's DOP853 (method="dop853")
# ---------------------------------------------------------------------------------------------
CROSS_GAITS = simulation_starts()


@pytest.mark.parametrize("name", list(CROSS_GAITS))
def test_rk_and_dop853_agree(name):
    cfg, p, apex = CROSS_GAITS[name]
    par = Params.from_dict(p, cfg.legs, True)
    fast = simulate(cfg, par, apex, 2, method="rk")
    ref = simulate(cfg, par, apex, 2, method="dop853")
    assert fast.ok and ref.ok, (fast.status, ref.status)
    assert fast.method == "rk" and ref.method == "dop853"
    assert [(e["kind"], e["leg"]) for e in fast.events] == [(e["kind"], e["leg"]) for e in ref.events]
    for a, b in zip(fast.events, ref.events):
        for key in ("t", "p", "x", "y", "vx", "vy"):
            assert a[key] == pytest.approx(b[key], abs=1e-9), (name, a["kind"], key)
    assert len(fast.apexes) == len(ref.apexes) == 3
    for a, b in zip(fast.apexes, ref.apexes):
        for key in ("dx", "y", "vx", "cop_progress", "cop_speed"):
            assert getattr(a, key) == pytest.approx(getattr(b, key), abs=1e-9), (name, key)
    assert fast.periodicity_residual() == pytest.approx(ref.periodicity_residual(), abs=1e-9)
    # the recorded trajectories agree too (dense output of each integrator)
    for pf, pr in zip(fast.phases, ref.phases):
        assert (pf.kind, pf.legs) == (pr.kind, pr.legs)
        for t in np.linspace(pf.t[0], pf.t[-1], 7):
            af, ar = pf.at(t), pr.at(t)
            assert np.max(np.abs(af["xd"] - ar["xd"])) < 1e-8
            assert np.max(np.abs(af["grf"] - ar["grf"])) < 1e-7
        # the vectorised dense output (one call per phase) is the pointwise one, on either path
        ts = np.linspace(pf.t[0], pf.t[-1], 5)
        for ph in (pf, pr):
            many = ph.at_many(ts)
            for i, t in enumerate(ts):
                one = ph.at(t)
                for key in ("xd", "grf", "cop", "cop_speed"):
                    assert np.max(np.abs(many[key][:, i] - one[key])) < 1e-12, (name, key)
    of, orf = fast.outputs(), ref.outputs()
    for key in ("stride_time", "stride_length", "speed", "energy"):
        assert of[key] == pytest.approx(orf[key], abs=1e-9)


def test_rk_dense_output_matches_samples_and_steps(tan_gait):
    _, _, _, gait = tan_gait
    assert gait.method == "rk"
    for ph in gait.phases:
        idx = np.linspace(0, ph.t.size - 1, 9).astype(int)
        for k in idx:
            a = ph.at(ph.t[k])
            assert np.max(np.abs(a["xd"][:4] - ph.com[:, k])) < 1e-13
            for j, leg in enumerate(ph.legs):
                assert a["cop"][j] == pytest.approx(ph.cop[leg][k], abs=1e-13)
                assert a["grf"][2 * j + 1] == pytest.approx(ph.fy[leg][k], abs=1e-11)
                assert abs(a["alg"][j]) < 1e-12
    # a phase is continuous in time: the dense output is smooth inside a phase
    ph = gait.phases[1]
    t = np.linspace(ph.t[0], ph.t[-1], 400)
    y = np.array([ph.at(s)["xd"][1] for s in t])
    assert np.max(np.abs(np.diff(y, 2))) < 1e-4


def test_rk_events_are_exact_roots():
    cfg, p, apex = CROSS_GAITS["tan"]
    par = Params.from_dict(p, cfg.legs, True)
    gait = simulate(cfg, par, apex, 2)
    for e in gait.events:
        if e["kind"] == "TD":
            assert e["y"] == pytest.approx(math.cos(par.get("td_angle", e["leg"])), abs=1e-14)
        elif e["kind"] == "LO":
            assert math.hypot(e["x"] - e["p"], e["y"]) == pytest.approx(1.0, abs=1e-14)
        else:
            assert abs(e["vy"]) < 1e-14


def test_unknown_method_is_invalid():
    cfg = ModelConfig()
    par = Params.from_dict({"k": GEYER_K, "td_angle": GEYER_TH}, cfg.legs, True)
    with pytest.raises(ValueError, match="method"):
        simulate(cfg, par, ApexState("R", 0.0, 0.9708, 0.35), 2, method="euler")


def test_rk_samples_are_recorded_on_first_use_and_end_at_the_final_apex(geyer):
    cfg, par, y, _ = geyer
    apex = ApexState("R", 0.0, y, vx_from_energy(GEYER_E, y, GEYER_K))
    lazy = simulate(cfg, par, apex, 2)
    assert lazy.ok and not any(ph.recorded for ph in lazy.phases)  # a check needs no samples
    assert lazy.periodicity_residual() < 1e-6 and not any(ph.recorded for ph in lazy.phases)
    last = lazy.phases[-1]
    t_apex = [e["t"] for e in lazy.events if e["kind"] == "APEX"][-1]
    assert last.span[1] == t_apex
    # recorded on use: the truncated last phase ends exactly at the final apex, at its state
    assert last.t[-1] == t_apex and last.recorded
    assert last.com[1, -1] == pytest.approx(lazy.apexes[-1].y, abs=1e-12)
    # and the samples are those of the scipy reference path at the same times
    ref = simulate(cfg, par, apex, 2, method="dop853")
    for pf, pr in zip(lazy.phases, ref.phases):
        for i in (0, len(pf.t) // 2, -1):
            assert pr.at(pf.t[i])["xd"][1] == pytest.approx(pf.com[1, i], abs=1e-8)


def test_a_guess_simulation_defers_the_recording_check_and_walks_the_same_gait(tan_gait):
    cfg, par, y, checked = tan_gait
    assert all(ph.recorded for ph in checked.phases)  # an algebraic law: recorded and checked now
    guess = simulate(cfg, par, ApexState("R", 0.0, y, 0.30), 2, check_recording=False)
    assert guess.ok and not any(ph.recorded for ph in guess.phases)
    assert guess.apexes == checked.apexes
    assert [e["t"] for e in guess.events] == [e["t"] for e in checked.events]
    # recorded on first use, to the same samples, on which the tan law holds as before
    for pg, pc in zip(guess.phases, checked.phases):
        np.testing.assert_array_equal(pg.t, pc.t)
        np.testing.assert_array_equal(pg.com, pc.com)
        assert pg.recorded
        for leg in pg.legs:
            np.testing.assert_array_equal(pg.cop[leg], pc.cop[leg])
            assert np.abs(pg.residual[leg]).max() < 1e-10
