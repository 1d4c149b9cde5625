"""Independent bipedal SLIP walker: fixed / omega2 / tan COP, angle / VBLA touchdown, per-leg
parameters.  Written from SPEC sections 2-6 with numpy/scipy only (no slipfit code), for the
recovery tests of issue #12 (tests/test_fits_recovery.py).  Non-dimensional (m = l0 = g = 1).
"""
from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np
from scipy.integrate import solve_ivp
from scipy.optimize import brentq, fsolve


@dataclass
class Leg:
    k: float
    td_angle: float = 0.35          # used with touchdown "angle"
    cop: str = "fixed"              # fixed | omega2 | tan
    mu: float = 0.0                 # omega2
    d: float = 0.1                  # tan
    n_gamma: float = 3.0            # tan
    touchdown: str = "angle"        # angle | vbla
    rho: float = 0.3                # vbla (normalised velocity)

    def td_theta(self, vx: float, vy: float) -> float:
        if self.touchdown == "angle":
            return self.td_angle
        n = math.hypot(vx, vy)
        ox = self.rho * vx / n
        oy = self.rho * vy / n - (1 - self.rho)
        return math.atan2(ox, -oy)

    def progress(self, theta: float, th_td: float) -> float:
        """p - p_td of this leg's COP law at leg angle theta (used at the apex)."""
        if self.cop == "fixed":
            return 0.0
        if self.cop == "omega2":
            return self.mu * (theta + th_td)
        g = 2 * math.pi / (self.n_gamma * self.d)
        alpha = th_td / math.tan(g * self.d / 2)
        return self.d / 2 + math.atan(theta / alpha) / g

    def cop_at(self, x: float, y: float, p_td: float, th_td: float) -> float:
        """COP p solving the law's algebraic equation for the COM at (x, y)."""
        if self.cop == "fixed":
            return p_td
        if self.cop == "omega2":
            f = lambda p: p - p_td - self.mu * (math.atan2(x - p, y) + th_td)
            p = p_td + self.mu * (math.atan2(x - p_td, y) + th_td)
            for _ in range(50):
                dg = 1 + self.mu * y / ((x - p) ** 2 + y * y)
                step = f(p) / dg
                p -= step
                if abs(step) < 1e-15:
                    break
            return p
        g = 2 * math.pi / (self.n_gamma * self.d)
        alpha = th_td / math.tan(g * self.d / 2)
        half = self.n_gamma * self.d / 4
        f = lambda p: math.atan2(x - p, y) - alpha * math.tan(g * (p - p_td - self.d / 2))
        lo = p_td + self.d / 2 - half * (1 - 1e-12)
        hi = p_td + self.d / 2 + half * (1 - 1e-12)
        return brentq(f, lo, hi, xtol=1e-15, rtol=1e-15, maxiter=200)


@dataclass
class Stance:
    name: str
    leg: Leg
    p_td: float
    th_td: float


class Walker:
    """Two legs {name: Leg}; ``stride(apex)`` simulates apex -> apex two steps later."""

    def __init__(self, legs: dict[str, Leg]):
        self.legs = legs
        self.names = list(legs)

    def other(self, n):
        return self.names[1] if n == self.names[0] else self.names[0]

    def forces(self, z, stances):
        x, y = z[0], z[1]
        out = []
        for s in stances:
            p = s.leg.cop_at(x, y, s.p_td, s.th_td)
            l = math.hypot(x - p, y)
            F = s.leg.k * (1 - l)
            out.append((F * (x - p) / l, F * y / l, p, l))
        return out

    def _rhs(self, stances):
        def f(t, z):
            fs = self.forces(z, stances)
            return [z[2], z[3], sum(a[0] for a in fs), sum(a[1] for a in fs) - 1]
        return f

    def step(self, t0, z0, st_a: Stance, record=None):
        """Apex on stance A -> TD of the other leg -> LO of A -> apex on B."""
        opts = dict(rtol=1e-12, atol=1e-13, max_step=0.02, method="DOP853", dense_output=record is not None)
        b = self.other(st_a.name)
        lb = self.legs[b]

        def td(t, z):
            return z[1] - math.cos(lb.td_theta(z[2], z[3]))
        td.terminal, td.direction = True, -1
        r1 = solve_ivp(self._rhs([st_a]), (t0, t0 + 20), z0, events=td, **opts)
        if r1.status != 1:
            raise RuntimeError("no touchdown")
        t1, z1 = r1.t_events[0][0], r1.y_events[0][0]
        th_b = lb.td_theta(z1[2], z1[3])
        st_b = Stance(b, lb, z1[0] + math.sin(th_b), th_b)

        def lo(t, z):
            return self.forces(z, [st_a])[0][3] - 1
        lo.terminal, lo.direction = True, 1
        r2 = solve_ivp(self._rhs([st_a, st_b]), (t1, t1 + 20), z1, events=lo, **opts)
        if r2.status != 1:
            raise RuntimeError("no lift-off")
        t2, z2 = r2.t_events[0][0], r2.y_events[0][0]
        p_lo_a = self.forces(z2, [st_a])[0][2]

        def apex(t, z):
            return z[3]
        apex.terminal, apex.direction = True, -1
        r3 = solve_ivp(self._rhs([st_b]), (t2, t2 + 20), z2, events=apex, **opts)
        if r3.status != 1:
            raise RuntimeError("no apex")
        t3, z3 = r3.t_events[0][0], r3.y_events[0][0]
        if record is not None:
            record.append({"td": (b, t1, st_b.p_td), "lo": (st_a.name, t2, p_lo_a),
                           "segs": [(t0, t1, r1.sol, [st_a]), (t1, t2, r2.sol, [st_a, st_b]),
                                    (t2, t3, r3.sol, [st_b])], "apex": (t3, z3)})
        return t3, z3, st_b

    def start_stance(self, leg_name, dx, y, vx):
        """The apex stance: COP p = -dx (x = 0); p_td from the law."""
        lg = self.legs[leg_name]
        if lg.touchdown == "angle":
            th_td = lg.td_angle
        else:
            th_td = None  # VBLA: the angle at the previous touchdown, found by the caller
        return lg, th_td

    def stride(self, leg_name, dx, y, vx, th_td0=None, record=None):
        """Two steps from an apex (x = 0, vy = 0) on ``leg_name``; returns end apex (dx, y, vx)
        relative to its stance COP, and the second stance's touchdown angle."""
        lg = self.legs[leg_name]
        th = lg.td_angle if lg.touchdown == "angle" else th_td0
        theta = math.atan2(dx, y)
        p = -dx
        st = Stance(leg_name, lg, p - lg.progress(theta, th), th)
        t, z = 0.0, [0.0, y, vx, 0.0]
        for _ in range(2):
            t, z, st = self.step(t, z, st, record)
        p_end = st.leg.cop_at(z[0], z[1], st.p_td, st.th_td)
        return np.array([z[0] - p_end, z[1], z[2]]), st.th_td

    def periodic(self, leg_name, vx=None, guess=(0.0, 0.97, 0.4), th_guess=0.35, free_param=None):
        """Periodic stride: unknowns (dx, y) at given vx (fixed pivot), or (dx, y, vx) (moving
        COP, asymmetric); VBLA adds the touchdown angle of the apex stance."""
        lg = self.legs[leg_name]
        vbla = lg.touchdown == "vbla"
        moving = lg.cop != "fixed"
        free_vx = vx is None or free_param is not None

        def unpack(u):
            i = 0
            dx, y = u[0], u[1]
            i = 2
            v = vx
            if free_vx:
                if free_param is not None:   # (leg, name): that parameter instead of vx
                    setattr(self.legs[free_param[0]], free_param[1], u[i])
                else:
                    v = u[i]
                i += 1
            th = u[i] if vbla else None
            return dx, y, v, th

        def res(u):
            dx, y, v, th = unpack(u)
            try:
                end, th_end = self.stride(leg_name, dx, y, v, th)
            except (RuntimeError, ValueError):
                return [1.0] * len(u)
            r = [end[0] - dx, end[1] - y]
            if free_vx:
                r.append(end[2] - v)
            if vbla:
                r.append(th_end - th)
            return r

        u0 = [guess[0], guess[1]] + ([guess[2]] if free_vx else []) + ([th_guess] if vbla else [])
        sol, info, ier, msg = fsolve(res, u0, full_output=True, xtol=1e-14)
        if max(abs(v) for v in info["fvec"]) > 1e-9:
            raise RuntimeError(f"no periodic gait: {msg} {info['fvec']}")
        dx, y, v, th = unpack(sol)
        return {"leg": leg_name, "dx": dx, "y": y, "vx": v, "th_td": th}

    def outputs(self, apex, n_grf=200):
        """SPEC section 6 outputs of the stride from a periodic apex (non-dimensional) and the GRF
        of each leg's stance that lies inside [TD, LO] of the stride (t from TD)."""
        rec = []
        self.stride(apex["leg"], apex["dx"], apex["y"], apex["vx"], apex["th_td"], rec)
        i = apex["leg"]
        j = self.other(i)
        # step 1: TD j, LO i; step 2: TD i, LO j
        td_j, lo_i = rec[0]["td"], rec[0]["lo"]
        td_i, lo_j = rec[1]["td"], rec[1]["lo"]
        T = rec[1]["apex"][0]
        lg = self.legs[i]
        th = lg.td_angle if lg.touchdown == "angle" else apex["th_td"]
        p_td_i0 = -apex["dx"] - lg.progress(math.atan2(apex["dx"], apex["y"]), th)
        out = {
            "stance_time": {j: lo_j[1] - td_j[1], i: lo_i[1] + T - td_i[1]},
            "single_support": {i: td_j[1] + T - lo_j[1], j: td_i[1] - lo_i[1]},
            "double_support": {j: lo_i[1] - td_j[1], i: lo_j[1] - td_i[1]},
            "step_time": {j: td_j[1] + T - td_i[1], i: td_i[1] - td_j[1]},
            "step_length": {j: td_j[2] - p_td_i0, i: td_i[2] - td_j[2]},
            "cop_displacement": {j: lo_j[2] - td_j[2], i: lo_i[2] - p_td_i0},
            "stride_time": T, "stride_length": td_i[2] - p_td_i0,
            "apex_speed": apex["vx"],
        }
        out["speed"] = out["stride_length"] / T
        # GRF of leg j (its stance lies inside the stride), and of leg i over the next stride
        grf = {}
        for leg, t0, t1 in ((j, td_j[1], lo_j[1]),):
            grf[leg] = self._grf(rec, leg, t0, t1, n_grf)
        rec2 = []
        # leg i's stance: TD at td_i (step 2) .. LO in step 3: simulate one more step
        t3, z3 = rec[1]["apex"]
        st = None
        # rebuild the stance of leg i after the stride (periodic: same as the start, shifted)
        lg_i = self.legs[i]
        th_i = td_i and (lg_i.td_angle if lg_i.touchdown == "angle" else apex["th_td"])
        st = Stance(i, lg_i, td_i[2], th_i)
        self.step(t3, z3, st, rec2)
        grf[i] = self._grf(rec + rec2, i, td_i[1], rec2[0]["lo"][1], n_grf)
        out["grf"] = grf
        return out

    def _grf(self, rec, leg, t0, t1, n):
        ts = np.linspace(t0, t1, n)
        fx, fy = [], []
        for t in ts:
            hit = None
            for r in rec:
                for (a, b, sol, sts) in r["segs"]:
                    if a - 1e-12 <= t <= b + 1e-12 and any(s.name == leg for s in sts):
                        hit = (sol, sts)
                        break
                if hit:
                    break
            sol, sts = hit
            z = sol(t)
            for s, f in zip(sts, self.forces(z, sts)):
                if s.name == leg:
                    fx.append(f[0]); fy.append(f[1])
        return {"t": ts - t0, "fx": np.array(fx), "fy": np.array(fy)}


G = 9.81


def subject(legs: dict, apex_leg: str, vx=None, guess=(0.0, 0.97, 0.4), mass=70.0, l0=1.0,
            targets=("step_length", "single_support", "double_support", "cadence"), grf=True,
            sid="indep", th_guess=0.35, free_param=None):
    """A subject dict (SI) of the periodic gait of ``legs`` (``{name: Leg}``) and its truth.

    ``vx``: the apex speed (fixed pivot; None: solved for, moving COP); ``free_param``:
    ``(leg, name)`` solved for periodicity instead of the apex speed.  Targets from the stride's
    events, GRF curves of each leg's stance, ``speed_mps`` = the WALKING speed (stride length /
    stride time, SPEC sec. 6), never the apex speed."""
    w = Walker(legs)
    ap = w.periodic(apex_leg, vx=vx, guess=guess, th_guess=th_guess, free_param=free_param)
    o = w.outputs(ap)
    tu, vu = math.sqrt(l0 / G), math.sqrt(G * l0)
    si = {"step_length": {k: v * l0 for k, v in o["step_length"].items()},
          "single_support": {k: v * tu for k, v in o["single_support"].items()},
          "double_support": {k: v * tu for k, v in o["double_support"].items()},
          "stance_time": {k: v * tu for k, v in o["stance_time"].items()},
          "cadence": {k: 60 / (v * tu) for k, v in o["step_time"].items()},
          "cop_displacement": {k: v * l0 for k, v in o["cop_displacement"].items()}}
    subj = {"id": sid, "mass_kg": mass, "leg_length_m": l0, "legs": list(legs),
            "targets": {n: si[n] for n in targets}, "speed_mps": o["speed"] * vu}
    if grf:
        subj["grf"] = {lg: {"t": list(c["t"] * tu), "fx": list(c["fx"]), "fy": list(c["fy"]), "unit": "BW"}
                       for lg, c in o["grf"].items()}
    truth = {"apex": ap, "apex_speed": ap["vx"], "outputs": o, "speed": o["speed"],
             "legs": {n: lg for n, lg in legs.items()}}
    return subj, truth
