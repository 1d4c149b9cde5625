"""Benchmark: fit one stroke subject (Table 4.2, subject 1) with 8 seeded starts; print wall time.

Target < 5 s on a 2-core machine.  Run: python benchmarks/bench_fit.py [subject_number] [starts]
"""
from __future__ import annotations

import sys
import time

from slipfit.fits.datasets import stroke_cohort
from slipfit.fits.fit import fit


def main(n: int = 1, starts: int = 8) -> float:
    s = stroke_cohort()[n - 1]
    t0 = time.perf_counter()
    res = fit(s, model="omega2", free=["k.MP", "k.LP", "mu.MP", "mu.LP", "apex_speed"],
              targets=["step_length", "single_support", "double_support"],
              apex_speed_mps=s.provenance["apex_speed_mps_table_4_1"], params={"k": 20.0, "mu": 0.0},
              starts=starts, seed=0, start_box=3.0, solve_options={"n_intervals": 10},
              identifiability=False)
    wall = time.perf_counter() - t0
    st = res.solver_stats()
    print(f"{s.id}: status {res.status}, {st['n_solved']}/{st['n_starts']} starts solved, "
          f"{st['iterations']} IPOPT iterations, wall {wall:.2f} s")
    if res.solved:
        print("  errors %:", {k: {l: round(v, 1) for l, v in row.items()} for k, row in res.errors().items()})
    return wall


if __name__ == "__main__":
    args = [int(a) for a in sys.argv[1:3]]
    main(*args)
