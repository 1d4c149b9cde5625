"""NLP (multi-phase collocation, IPOPT) versus a scipy shooting baseline on the same cases.

The baseline is what the thesis did, done well: the event-driven simulator (same models, same
tolerances) inside scipy.optimize.least_squares on the apex return map.  Both start from the
same apex guess; both results are checked against each other.  Prints per-case times and the
median ratio, and the median re-solve time of a built problem.  Run:
``python benchmarks/bench_ocp.py``.
"""
from __future__ import annotations

import math
import statistics
import time

import numpy as np
from scipy.optimize import least_squares

from slipfit.models.case import ApexState
from slipfit.models.simulate import apex_energy_vx, simulate
from slipfit.ocp import cases
from slipfit.ocp.solve import GaitProblem, solve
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


def _median_time(fn, n: int = 5) -> tuple[float, object]:
    out, ts = None, []
    for _ in range(n):
        t = time.perf_counter()
        out = fn()
        ts.append(time.perf_counter() - t)
    return statistics.median(ts), out


def main() -> None:
    """Per case: ``slipfit.solve(case)`` as a user calls it (process warm: the NLP is built,
    the initial guess from the atlas, verification included), the same from the apex-height
    scan (the path before the atlas), the IPOPT part, the scipy shooting baseline, and the
    re-solve of a built problem from a warm start."""
    ratios, ratios_scan, resolves, user = [], [], [], []
    print("solve: slipfit.solve(case) (atlas start, NLP built, verified); scan: the same started "
          "from the apex-height scan; shoot: scipy least_squares on the apex map")
    print(f"{'case':18s} {'solve ms':>9s} {'scan ms':>8s} {'IPOPT ms':>9s} {'shoot s':>8s} "
          f"{'x shoot':>8s} {'x scan':>7s} {'|dy|':>9s} {'warm ms':>8s} guess")
    for name in CASES:
        raw = cases.ALL_CASES[name]()
        prob = GaitProblem(raw)
        leg = prob.case.config.legs[0]
        kw = {prob.case.gait_quantity: prob.case.gait_value}
        gait, _, _ = find_walking_start(prob.case.config, prob.case.params, 1 if prob.case.config.symmetric else 2,
                                     leg=leg, apex_speed=kw.get("apex_speed"), energy=kw.get("energy"))
        start = gait.apexes[0]
        prob.solve()  # build + first solve (CasADi/IPOPT set-up excluded below)
        t_user, out = _median_time(lambda: solve(raw))
        assert out["status"] == "solved", (name, out["message"])
        t_nlp, res = _median_time(prob.solve)
        t_scan, res_scan = _median_time(lambda: prob.solve_once(use_atlas=False), 3)
        skip = prob.case.config.cop != "fixed" and not prob.case.config.symmetric
        t_sh, a = math.nan, None
        if not skip:  # the 2-unknown shooting baseline cannot free the extra quantity
            t = time.perf_counter()
            a, _ = shooting(prob, start)
            t_sh = time.perf_counter() - t
        t_warm, _ = _median_time(lambda: prob.solve(warm=res), 7)
        user.append(t_user)
        ratios_scan.append(t_scan / t_user)
        resolves.append(t_warm)
        if not skip:
            ratios.append(t_sh / t_user)
        dy = abs(a.y - res.apex.y) if a is not None else math.nan
        print(f"{name:18s} {1e3 * t_user:9.1f} {1e3 * t_scan:8.1f} {1e3 * res.ipopt_wall_s:9.1f} {t_sh:8.3f} "
              f"{t_sh / t_user:8.1f} {t_scan / t_user:7.1f} {dy:9.1e} {1e3 * t_warm:8.1f} {res.guess}")
    print(f"median slipfit.solve(case): {1e3 * statistics.median(user):.1f} ms; speed-up over shooting "
          f"{statistics.median(ratios):.1f}x; over the scan-started solve {statistics.median(ratios_scan):.1f}x")
    print(f"median re-solve of a built problem (warm, incl. verification): {1e3 * statistics.median(resolves):.1f} ms")


if __name__ == "__main__":
    main()
