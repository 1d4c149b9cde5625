"""Independent bipedal SLIP walker (fixed pivot or omega2 moving COP) for the ingest tests.

Written from SPEC sec. 2-4 with scipy only (no slipfit code), non-dimensional (m = l0 = g = 1).
"""
from __future__ import annotations

import math

import numpy as np
from scipy.integrate import solve_ivp
from scipy.optimize import fsolve


def cop_of(x, y, p_td, th_td, mu):
    """omega2: p - p_td = mu (atan2(x - p, y) + th_td), by Newton."""
    if mu == 0:
        return p_td
    p = p_td + mu * (math.atan2(x - p_td, y) + th_td)
    for _ in range(30):
        dx = x - p
        g = p - p_td - mu * (math.atan2(dx, y) + th_td)
        dg = 1 + mu * y / (dx * dx + y * y)
        step = g / dg
        p -= step
        if abs(step) < 1e-15:
            break
    return p


LEGS = ("R", "L")


def _per_leg(value) -> dict:
    """A scalar (both legs) or a {"R": ..., "L": ...} dict as a per-leg dict."""
    if isinstance(value, dict):
        return {leg: float(value[leg]) for leg in LEGS}
    return {leg: float(value) for leg in LEGS}


class Walker:
    """Bipedal SLIP with per-leg stiffness ``k``, touchdown angle ``th_td`` and omega2 slope ``mu``
    (each a scalar for both legs or a {"R", "L"} dict)."""

    def __init__(self, k=17.839, th_td=math.radians(21), mu=0.0):
        self.k, self.th, self.mu = _per_leg(k), _per_leg(th_td), _per_leg(mu)

    @property
    def symmetric(self) -> bool:
        return all(len({d["R"], d["L"]}) == 1 for d in (self.k, self.th, self.mu))

    def forces(self, z, legs):
        """``legs`` = [(leg, p_td)]: (fx, fy, p, l) per stance leg."""
        x, y = z[0], z[1]
        out = []
        for leg, p_td in legs:
            p = cop_of(x, y, p_td, self.th[leg], self.mu[leg])
            l = math.hypot(x - p, y)
            F = max(0.0, self.k[leg] * (1 - l))
            out.append((F * (x - p) / l, F * y / l, p, l))
        return out

    def rhs(self, legs):
        def f(t, z):
            fs = self.forces(z, legs)
            return [z[2], z[3], sum(a[0] for a in fs), sum(a[1] for a in fs) - 1]
        return f

    def step(self, t0, z0, p_a, a="R", b="L", dense=False):
        """From apex on leg ``a`` (COP law anchored at p_a) to the next apex on leg ``b``."""
        th_b = self.th[b]
        segs = []
        opts = dict(rtol=1e-11, atol=1e-12, dense_output=dense, max_step=0.05)

        def td(t, z):
            return z[1] - math.cos(th_b)
        td.terminal, td.direction = True, -1
        r1 = solve_ivp(self.rhs([(a, p_a)]), (t0, t0 + 10), z0, events=td, **opts)
        if r1.status != 1:
            raise RuntimeError("no touchdown")
        t1, z1 = r1.t_events[0][0], r1.y_events[0][0]
        p_b = z1[0] + math.sin(th_b)
        segs.append((t0, t1, r1.sol, [("A", p_a)]))

        def lo(t, z):
            return self.forces(z, [(a, p_a)])[0][3] - 1
        lo.terminal, lo.direction = True, 1
        r2 = solve_ivp(self.rhs([(a, p_a), (b, p_b)]), (t1, t1 + 10), z1, events=lo, **opts)
        t2, z2 = r2.t_events[0][0], r2.y_events[0][0]
        segs.append((t1, t2, r2.sol, [("A", p_a), ("B", p_b)]))

        def apex(t, z):
            return z[3]
        apex.terminal, apex.direction = True, -1
        r3 = solve_ivp(self.rhs([(b, p_b)]), (t2, t2 + 10), z2, events=apex, **opts)
        t3, z3 = r3.t_events[0][0], r3.y_events[0][0]
        segs.append((t2, t3, r3.sol, [("B", p_b)]))
        return {"t_td": t1, "t_lo": t2, "t_apex": t3, "z_apex": z3, "p_b": p_b, "segs": segs}

    def apex_p_td(self, dx, y, leg="R"):
        """p_td - p of the stance leg at an apex with x - p = dx (omega2 law inverted)."""
        th = math.atan2(dx, y)
        return -self.mu[leg] * (th + self.th[leg])

    def _cycle(self, dx, y, vx):
        """Apex on R -> apex on L (-> apex on R when asymmetric): the end apex's (x - p, y, vx)."""
        p = -dx
        p_td = p + self.apex_p_td(dx, y, "R")
        z, t = [0.0, y, vx, 0.0], 0.0
        order = [("R", "L")] if self.symmetric else [("R", "L"), ("L", "R")]
        for a, b in order:
            s = self.step(t, z, p_td, a, b)
            t, z, p_td = s["t_apex"], list(s["z_apex"]), s["p_b"]
        pb = cop_of(z[0], z[1], p_td, self.th[order[-1][1]], self.mu[order[-1][1]])
        return z[0] - pb, z[1], z[2]

    def _periodic(self, vx, guess):
        free_th = not self.symmetric and any(m != 0 for m in self.mu.values())

        # fsolve's finite differences step relative to |u| (MINPACK: sqrt(epsfcn) |u_j|): an
        # apex dx of ~1e-11 (a symmetric gait's) gave steps of 1e-19 and a Jacobian of noise,
        # so the unknowns are solved as v = u + SHIFT (every component O(1))
        shift = np.array([1.0, 0.0, 0.0][:2 + free_th])

        def res(v):
            u = np.asarray(v) - shift
            if free_th:
                self.th["L"] = u[2]
            try:
                e = self._cycle(u[0], u[1], vx)
            except (RuntimeError, IndexError):  # no touchdown / lift-off event: far from a gait
                return [1.0] * len(u)
            out = [e[0] - u[0], e[1] - u[1]]
            return out + [e[2] - vx] if free_th else out
        u0 = np.array(list(guess[:2]) + ([self.th["L"]] if free_th else [])) + shift
        sol, info, ier, msg = fsolve(res, u0, full_output=True, xtol=1e-13)
        sol = sol - shift
        if max(abs(v) for v in info["fvec"]) > 1e-8:
            raise RuntimeError(f"no periodic gait: {msg} {info['fvec']}")
        if free_th:
            self.th["L"] = float(sol[2])
        return sol[0], sol[1], vx

    def periodic(self, vx, guess=(0.0, 0.97), n_continuation=6):
        """Apex state (dx, y, vx) of a periodic gait: one step for a symmetric walker, two for an
        asymmetric one.  Fixed pivots conserve energy, so (dx, y) at the given ``vx`` suffice;
        an asymmetric walker with a moving COP has vx as a third condition (SPEC sec. 3) and
        needs one more free quantity: the L touchdown angle (started at its given value; the
        solved value is kept in ``self.th``).  Asymmetric gaits are found by continuation from
        the symmetric walker with the legs' mean parameters."""
        if self.symmetric:
            return self._periodic(vx, guess)
        target = {n: dict(getattr(self, n)) for n in ("k", "th", "mu")}
        mean = {n: {leg: 0.5 * (d["R"] + d["L"]) for leg in LEGS} for n, d in target.items()}
        u, th_l = guess, None
        for s in np.linspace(0.0, 1.0, n_continuation):
            for n in ("k", "th", "mu"):
                setattr(self, n, {leg: mean[n][leg] + s * (target[n][leg] - mean[n][leg])
                                  for leg in LEGS})
            if th_l is not None and any(m != 0 for m in self.mu.values()):
                self.th["L"] = th_l  # the free angle continues from its last solved value
            u = self._periodic(vx, u)
            th_l = self.th["L"]
        return u


def recording(mu=0.15, k=17.839, th_td=math.radians(21), vx=0.3503658032731293, n_steps=9,
              mass=72.0, l0=0.95, rate=1000.0, force_noise=1.0, cop_noise=0.0003, seed=1,
              t_offset=0.1):
    """A synthetic force-plate recording in SI of a periodic SLIP gait.

    ``k``, ``th_td`` and ``mu`` are scalars (both legs) or {"R", "L"} dicts (an asymmetric
    walker, periodic over two steps; ``vx`` is then the start of its apex-speed search when a
    COP moves).  Returns ``(time, feet, truth)``: ``feet[foot]`` = dict fx, fy, fz, cop_x, cop_z
    (N, m; COP junk = 1e3 m while unloaded), ``truth`` = dict td/lo times per foot, x, y, vx, vy
    COM samples (m, m/s), per-leg ``k``/``mu``/``theta_td`` dicts, ``cop_td`` (touchdown COP per
    foot, m) and the apex speed ``apex_vx`` (non-dimensional)."""
    g = 9.81
    w = Walker(k=k, th_td=th_td, mu=mu)
    dx, y0, vx = w.periodic(vx, guess=(0.0, 0.96))
    p_td = -dx + w.apex_p_td(dx, y0, "R")
    z = [0.0, y0, vx, 0.0]
    t = 0.0
    legs = ["R", "L"]
    segs, events = [], {"R": {"TD": [], "LO": [], "P": []}, "L": {"TD": [], "LO": [], "P": []}}
    p_a = p_td
    for n in range(n_steps):
        a, b = legs[n % 2], legs[(n + 1) % 2]
        s = w.step(t, z, p_a, a, b, dense=True)
        for (t0, t1, sol, lg) in s["segs"]:
            segs.append((t0, t1, sol, [(a if tag == "A" else b, p) for tag, p in lg]))
        events[b]["TD"].append(s["t_td"])
        events[b]["P"].append(s["p_b"])
        events[a]["LO"].append(s["t_lo"])
        t, z, p_a = s["t_apex"], list(s["z_apex"]), s["p_b"]
    T = math.sqrt(l0 / g)
    t_end = t
    ts = np.arange(0.0, t_end * T - 1e-9, 1.0 / rate)
    rng = np.random.default_rng(seed)
    nd = ts / T
    out = {f: {c: np.zeros_like(ts) for c in ("fx", "fy", "fz", "cop_x", "cop_z")} for f in legs}
    com = np.zeros((ts.size, 4))
    for f in legs:
        out[f]["cop_x"][:] = 1e3
        out[f]["cop_z"][:] = -1e3
    k_seg = 0
    for i, tt in enumerate(nd):
        while segs[k_seg][1] < tt:
            k_seg += 1
        t0, t1, sol, lg = segs[k_seg]
        zz = sol(tt)
        com[i] = zz
        fs = w.forces(zz, lg)
        for (foot, _), (fx, fy, p, l) in zip(lg, fs):
            out[foot]["fx"][i] = fx * mass * g
            out[foot]["fy"][i] = fy * mass * g
            out[foot]["cop_x"][i] = p * l0
            out[foot]["cop_z"][i] = 0.1 if foot == "R" else -0.1
    for f in legs:
        loaded = out[f]["fy"] > 0
        for c in ("fx", "fy", "fz"):
            out[f][c] += force_noise * rng.standard_normal(ts.size)
        out[f]["cop_x"][loaded] += cop_noise * rng.standard_normal(loaded.sum())
    truth = {"td": {f: [e * T + t_offset for e in events[f]["TD"]] for f in legs},
             "lo": {f: [e * T + t_offset for e in events[f]["LO"]] for f in legs},
             "x": com[:, 0] * l0, "y": com[:, 1] * l0, "vx": com[:, 2] * math.sqrt(g * l0),
             "vy": com[:, 3] * math.sqrt(g * l0), "k": w.k, "mu": w.mu, "theta_td": w.th,
             "cop_td": {f: [p * l0 for p in events[f]["P"]] for f in legs}, "apex_vx": vx,
             "mass": mass, "l0": l0, "rate": rate}
    return ts + t_offset, out, truth
