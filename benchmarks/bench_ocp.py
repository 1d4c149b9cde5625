"""NLP (multi-phase collocation, IPOPT) versus a scipy shooting baseline on the same cases.

The baseline is what the thesis did, done well: the event-driven simulator (same models, same
tolerances) inside scipy.optimize.least_squares on the apex return map.  Both start from the
same apex guess; both results are checked against each other.  Prints per-case times and the
median ratio, and the median re-solve time of a built problem.  Run:
``python benchmarks/bench_ocp.py``.
"""
from __future__ import annotations

import statistics
import time

import numpy as np
from scipy.optimize import least_squares

from slipfit.models.case import ApexState
from slipfit.models.simulate import apex_energy_vx, simulate
from slipfit.ocp import cases
from slipfit.ocp.solve import GaitProblem
from slipfit.ocp.simguess import find_walking_start

CASES = ["geyer_2006", "tan_4", "tan_3", "tan_2.1", "omega2", "vbla", "asymmetric_fixed"]


def shooting(problem: GaitProblem, start: ApexState) -> tuple[ApexState, float]:
    """least_squares on the periodicity of (dx, y) [+ vx for asymmetric moving COP]."""
    c = problem.case
    steps = 1 if c.config.symmetric else 2
    energy = c.gait_value if c.gait_quantity == "energy" else None

    def apex_of(z):
        dx, y = z
        vx = apex_energy_vx(c.config, c.params, start.leg, dx, y, energy) if energy else c.gait_value
        return ApexState(start.leg, float(dx), float(y), vx, start.cop_progress, start.cop_speed, start.theta_td)

    def res(z):
        try:
            a = apex_of(z)
        except ValueError:
            return np.array([1.0, 1.0])
        g = simulate(c.config, c.params, a, steps)
        if not g.ok:
            return np.array([1.0, 1.0])
        b = g.apexes[steps]
        return np.array([b.dx - a.dx, b.y - a.y])

    sol = least_squares(res, [start.dx, start.y], xtol=1e-12, ftol=1e-12, gtol=1e-12, diff_step=1e-7)
    a = apex_of(sol.x)
    return a, float(np.max(np.abs(sol.fun)))


def main() -> None:
    ratios, ratios_ipopt, resolves = [], [], []
    print("NLP s: whole solve incl. initial-guess sampling and re-simulation check; IPOPT s: the NLP alone")
    print(f"{'case':18s} {'NLP s':>8s} {'IPOPT s':>8s} {'shoot s':>8s} {'ratio':>7s} {'ratio*':>7s} {'|dy|':>9s} {'resolve ms':>10s}")
    for name in CASES:
        case = cases.ALL_CASES[name]()
        prob = GaitProblem(case)
        leg = prob.case.config.legs[0]
        kw = {prob.case.gait_quantity: prob.case.gait_value}
        gait, _ = find_walking_start(prob.case.config, prob.case.params, 1 if prob.case.config.symmetric else 2,
                                     leg=leg, apex_speed=kw.get("apex_speed"), energy=kw.get("energy"))
        start = gait.apexes[0]
        if prob.case.config.cop != "fixed" and not prob.case.config.symmetric:
            continue  # the 2-unknown shooting baseline cannot free the extra quantity
        prob.solve(guess_gait=gait)  # build + first solve (CasADi/IPOPT set-up excluded below)
        t = time.perf_counter()
        res = prob.solve(guess_gait=gait)
        t_nlp = time.perf_counter() - t
        t = time.perf_counter()
        a, _ = shooting(prob, start)
        t_sh = time.perf_counter() - t
        rs = []
        for _ in range(7):
            t = time.perf_counter()
            prob.solve(warm=res)
            rs.append(time.perf_counter() - t)
        r = t_sh / t_nlp
        ri = t_sh / res.ipopt_wall_s
        ratios.append(r)
        ratios_ipopt.append(ri)
        resolves.append(statistics.median(rs))
        print(f"{name:18s} {t_nlp:8.3f} {res.ipopt_wall_s:8.3f} {t_sh:8.3f} {r:7.1f} {ri:7.1f} "
              f"{abs(a.y - res.apex.y):9.1e} {1e3 * statistics.median(rs):10.1f}")
    print(f"median speed-up over shooting, whole verified solve: {statistics.median(ratios):.1f}x; "
          f"IPOPT alone: {statistics.median(ratios_ipopt):.1f}x")
    print(f"median re-solve of a built problem (warm, incl. verification): {1e3 * statistics.median(resolves):.1f} ms")


if __name__ == "__main__":
    main()
