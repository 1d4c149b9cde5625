"""Benchmark: the 40 x 40 fixed-pivot solution map (k~ 10..60 x td_angle 15..25 deg, builtin
geyer_2006: fixed energy), row-parallel on 2 workers, against the serial outward march
(``solution_map`` without ``workers``) in the same process, and 20 map points against
independent single cold solves.

Run: ``nice -n 19 python benchmarks/bench_map.py [--n 40] [--workers 2] [--no-serial]``

Measured 2026-12-22 (branch map2), 2 shared cores, niced, 40 x 40 = 1600 points, 2 workers;
before/after runs of ``slipfit map builtin:geyer_2006 --over k=10:60:40 td_angle=15:25:40
--workers 2`` alternated on the same machine (this machine is ~1.6x slower than the one of the
figures further down: there the same command took 26.8 s / 46.7 CPU s before):

- before (b9718cc): 44.0 s wall, 72.1 CPU s (load 2.6 -> 2.2, i.e. only this run); idle
  earlier: 42.7-43.4 s, 72.0-73.1 CPU s.
- after: 24.0 s wall, 37.1 CPU s in the same conditions (load 2.2 -> 2.3); 834 of 1600
  periodic, 66 stable, the same points as before, |lambda| within 1.1e-3 of the old central
  differences (which are off by up to 9e-4 at |lambda| ~ 10, see
  tests/test_models_stability_variational.py), no stable/unstable verdict changed.
  ``--no-serial`` (load 3.3-4.1): 834 solved, 66 stable, 97 re-seeding tasks; CPU 36.6 s; 20
  random points vs independent cold single solves: 20/20 same status, 10 on the same branch
  agree to 7.4e-8, 2 on another fixed point of the same parameters.
- Where the CPU went (cProfile, 1 process): return-map eigenvalues 23.5 -> 3.2 s (variational
  Jacobian of the verification re-simulation instead of 4 simulations), the map's outputs 13.3 s
  -> ~0 (only ``speed``, no recorded trajectory), 3.7 s of Phase comparisons in simguess -> 0,
  re-seeds re-simulated and interpolated (5 s) -> the neighbour's NLP vector, IPOPT's adaptive
  barrier rule -> monotone in warm solves (-7 %), re-seeding without round barriers (the same
  1193 solves; workers busy ~90 % of the map instead of idling between rounds).  What remains:
  IPOPT ~55 %, verification re-simulations ~25 %, eigenvalues ~8 %.

Earlier (before map2), with load average 3.5-7 from other jobs (wall times inflated, the CPU
seconds are not):

After merging main (lazy rk recording) and with re-seeding until no round solves more:

- ``--no-serial``: wall 87.5 s, CPU 88.1 s (~44 s on 2 free cores), 835 periodic, 68 stable;
  19 re-seeding rounds.  20 random points vs independent cold single solves: 20/20 same status,
  10 solved by both on the same branch agree to 6.4e-8 (apex dx, y, vx and speed), 2 solved on
  another fixed point of the same parameters (apex y differs by > 1e-3; fixed energy admits
  more than one periodic gait).  ``slipfit map builtin:geyer_2006 --over k=10:60:40
  td_angle=15:25:40 --workers 2``: 835 of 1600 periodic, 74 stable, 110.7 s wall (loaded).
- ``--no-serial --probe 8``: wall 113.2 s, CPU 114.0 s (~57 s on 2 free cores), 872 periodic,
  68 stable; the same 20-point agreement (20/20 status, 6.4e-8, 2 on another branch).

Before (3 re-seeding rounds at most):

- ``--no-serial`` (probe off): wall 81.8 s, CPU 88.7 s (this process + workers; ~44 s of wall on 2
  free cores), 711 periodic, 71 stable; re-seeded per round [33, 26, 22].  20 random points vs
  independent cold single solves: 18/20 same status (the 2 others: ``not_reached`` at k~ 43.3,
  15 deg and 40.8, 15.3 deg, where a cold solve finds a gait of an island the continuation does
  not reach), 9 points solved by both on the same branch agree to 1.2e-7 (apex dx, y, vx and
  speed), 1 point solved on another fixed point of the same parameters (apex y differs).
- ``--no-serial --probe 8``: wall 93.6 s, CPU 134.4 s (~67 s on 2 free cores), 871 periodic, 74
  stable; 20/20 same status, 11 on the same branch agree to 1.2e-7, 1 on another branch.
- Serial outward march (``solution_map`` without ``workers``) on the same 40 x 40: killed
  unfinished after 19.5 min of wall (the row-parallel run just before it: 159 s at a similar
  load), so the ratio serial / row-parallel is > 7 here; on 12 x 12 (``--n 12``): serial 47.3 s,
  row-parallel 25.6 s, ratio 1.85 (serial: 75 periodic, row-parallel 69; 20/20 same status,
  max difference 3.8e-10).
- The issue's target (<= 20 s on 2 cores) is NOT met: ~44 s of CPU per core.  Where the time
  goes (cProfile, one process): simulations ~38 % (each verification re-simulation and the 4
  of each return-map Jacobian record the whole trajectory: ~70 ms of eigenvalues per periodic
  point), IPOPT ~40 %, the SPEC outputs of each point ~8 %.
"""
from __future__ import annotations

import argparse
import resource
import time

import numpy as np

from slipfit.ocp.cases import geyer_2006_case
from slipfit.ocp.solution_map import solution_map
from slipfit.ocp.solve import GaitProblem


def _cpu() -> float:
    """CPU seconds of this process and its finished child processes (the pool's workers)."""
    me, ch = resource.getrusage(resource.RUSAGE_SELF), resource.getrusage(resource.RUSAGE_CHILDREN)
    return me.ru_utime + me.ru_stime + ch.ru_utime + ch.ru_stime


def _point_case(k: float, th: float) -> dict:
    case = geyer_2006_case()
    case["params"] = {"k": float(k), "td_angle": float(th)}
    return case


def agreement(df, n: int = 20, seed: int = 0) -> dict:
    """``n`` random grid points (solved or not) against independent cold single solves: status
    agreement, and the largest apex/speed difference where both solved on the same branch."""
    rng = np.random.default_rng(seed)
    idx = rng.choice(len(df), size=min(n, len(df)), replace=False)
    same_status = 0
    diffs, other_branch, mismatch = [], 0, []
    for k in idx:
        r = df.iloc[int(k)]
        res = GaitProblem(_point_case(r.k, r.td_angle)).solve()
        same_status += int(bool(res.solved) == bool(r.solved))
        if bool(res.solved) != bool(r.solved):
            mismatch.append((round(float(r.k), 3), round(float(np.degrees(r.td_angle)), 3),
                             str(r.status), str(res.status),
                             round(float(res.apex.y), 4) if res.solved else None))
        if res.solved and r.solved:
            if abs(res.apex.y - r.apex_y) > 1e-3:
                other_branch += 1
                continue
            d = max(abs(res.apex.dx - r.apex_dx), abs(res.apex.y - r.apex_y),
                    abs(res.apex.vx - r.apex_vx), abs(res.gait.outputs()["speed"] - r.speed))
            diffs.append(d)
    return {"points": len(idx), "same_status": same_status, "other_branch": other_branch,
            "compared": len(diffs), "max_diff": max(diffs) if diffs else float("nan"),
            "status_mismatch (k, deg, map, cold, cold apex y)": mismatch}


def main() -> None:
    ap = argparse.ArgumentParser()
    ap.add_argument("--n", type=int, default=40)
    ap.add_argument("--workers", type=int, default=2)
    ap.add_argument("--no-serial", action="store_true")
    ap.add_argument("--probe", type=int, default=0)
    a = ap.parse_args()
    ks = np.linspace(10, 60, a.n)
    th = np.radians(np.linspace(15, 25, a.n))
    t = time.perf_counter()
    cpu0 = _cpu()
    df = solution_map(geyer_2006_case(), x=("k", ks), y=("td_angle", th), workers=a.workers,
                      stability=True, progress=True, probe=a.probe)
    wall = time.perf_counter() - t
    cpu = _cpu() - cpu0
    print(f"row-parallel {a.n}x{a.n}, {a.workers} workers, probe {a.probe}: {wall:.1f} s, "
          f"{int(df.solved.sum())} solved, {int((df.stable == True).sum())} stable, "  # noqa: E712
          f"{len(df.attrs['reseeded'])} re-seeding tasks solved {sum(df.attrs['reseeded'])}; "
          f"CPU {cpu:.1f} s (this process + workers: "
          f"on {a.workers} free cores the wall would be about {cpu / a.workers:.1f} s)")
    if not a.no_serial:
        t = time.perf_counter()
        ser = solution_map(geyer_2006_case(), x=("k", ks), y=("td_angle", th))
        ws = time.perf_counter() - t
        print(f"serial outward march: {ws:.1f} s, {int(ser.solved.sum())} solved; "
              f"ratio serial/row-parallel = {ws / wall:.2f}")
    print("agreement vs independent cold solves:", agreement(df))


if __name__ == "__main__":
    main()
